"""A stream of interactions into a memory file, printing each committed id: killed by test_crash.py."""

import sys

import numpy as np

from hredm.catalogs import load_catalog
from hredm.decision.users import get_user
from hredm.execution.house import load_house
from hredm.execution.speech import LogSpeaker
from hredm.interaction.channels import SimulatedUser
from hredm.interaction.engine import InteractionEngine
from hredm.interaction.robots import HouseRobot
from hredm.memory.store import Memory


def main(path: str) -> None:
    catalog, memory = load_catalog("simulation"), Memory(path)
    user = memory.create_user("stream")
    rng = np.random.default_rng(0)
    speaker = LogSpeaker()
    engine = InteractionEngine(
        memory,
        user.id,
        catalog,
        SimulatedUser(get_user("paper-sim"), catalog, rng),
        HouseRobot(load_house(), catalog, speaker),
        speaker,
        rng=rng,
    )
    while True:
        for record in engine.run(50):
            print(f"committed {record.id} {record.model_version}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1])
