"""Training speed of the paper's Q-learning preset (episodes per second) on this machine.

Run: .venv/bin/python benchmarks/policy_training_speed.py [--runs 20]
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from hredm.catalogs import load_catalog
from hredm.decision.env import SimulatedUserEnv
from hredm.decision.qlearning import get_preset, train
from hredm.decision.users import get_user


def measure(preset: str, user_name: str, runs: int) -> tuple[float, float, float]:
    """Median episodes/s and steps/s over ``runs`` trainings (seeds 0 … runs-1), and the mean episode length."""
    user = get_user(user_name)
    catalog = load_catalog(user.catalog)
    config = get_preset(preset)
    episode_rates, step_rates, lengths = [], [], []
    for seed in range(runs):
        env = SimulatedUserEnv(catalog, user, max_steps=config.max_steps)
        start = time.perf_counter()
        result = train(env, config, seed)
        elapsed = time.perf_counter() - start
        steps = sum(result.episode_steps)
        episode_rates.append(config.episodes / elapsed)
        step_rates.append(steps / elapsed)
        lengths.append(steps / config.episodes)
    return float(np.median(episode_rates)), float(np.median(step_rates)), float(np.mean(lengths))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20, help="trainings per row (seeds 0 … runs-1)")
    args = parser.parse_args()
    print(f"python {platform.python_version()} on {platform.machine()}, {args.runs} runs per row (median)")
    print(f"{'preset':8} {'user':11} {'episodes/s':>11} {'steps/s':>9} {'steps/episode':>14}")
    for preset in ("paper", "long"):
        for user in ("paper-sim", "paper-real"):
            episodes, steps, length = measure(preset, user, args.runs)
            print(f"{preset:8} {user:11} {episodes:11.0f} {steps:9.0f} {length:14.2f}")


if __name__ == "__main__":
    main()
