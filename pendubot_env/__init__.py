"""Pendubot output-tracking environment and its model.

Importing this package registers ``PendubotTrack-v0`` with Gymnasium, so that
``gymnasium.make("PendubotTrack-v0")`` works after ``import pendubot_env``.
"""

import gymnasium as gym

from pendubot_env.env import PendubotTrackEnv
from pendubot_env.params import ExosystemParams, PendubotParams

__all__ = ["ENV_ID", "ExosystemParams", "PendubotParams", "PendubotTrackEnv"]
__version__ = "0.1.0"

#: The registered id of the tracking task.
ENV_ID = "PendubotTrack-v0"

if ENV_ID not in gym.registry:
    gym.register(
        id=ENV_ID,
        entry_point="pendubot_env.env:PendubotTrackEnv",
        vector_entry_point="pendubot_env.vector:PendubotTrackVectorEnv",
        # Truncation after 30 s of simulated time is done by the env itself, for any dt.
        max_episode_steps=None,
    )
