"""The tiny training runs that the training tests share (a helper module, not a test file):
a few hundred env-steps on 8x8 networks, for the plumbing, never learning."""

from __future__ import annotations

TINY = {
    "ppo": {
        "n_steps": 64,
        "batch_size": 64,
        "n_epochs": 1,
        "n_envs": 2,
        "learning_rate": "lin_0.001",
        "policy_kwargs": {"net_arch": [8, 8]},
        "env_kwargs": {"episode_duration": 0.5},
    },
    "td3": {  # one env and train_freq 8, as the resume tests count transitions and steps
        "n_envs": 1,
        "train_freq": 8,
        "learning_starts": 50,
        "buffer_size": 1000,
        "batch_size": 32,
        "gradient_steps": 1,
        "learning_rate": "lin_0.001",
        "policy_kwargs": {"net_arch": [8, 8]},
        "env_kwargs": {"episode_duration": 0.5},
    },
}
RUN = {
    "timesteps": 512,
    "eval_episodes": 1,
    "eval_freq": 128,
    "eval_duration": 0.5,
    "progress_bar": False,
}
