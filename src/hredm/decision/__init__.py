"""The decision layer: rewards (eq. 5), simulated users, the paper's Q-learning and Q-table files."""

import gymnasium

from hredm.decision.env import ENV_ID, SimulatedUserEnv

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="hredm.decision.env:SimulatedUserEnv")

__all__ = ["ENV_ID", "SimulatedUserEnv"]
