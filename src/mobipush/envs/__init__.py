"""Gymnasium environments; ``mobipush/Push-v0`` is registered on ``import mobipush.envs``
(``gym.make("mobipush.envs:mobipush/Push-v0")`` imports it for you)."""

import gymnasium as gym

from mobipush.envs.push_env import MAX_EPISODE_STEPS, THESIS_GOALS, PushEnv, PushEnvConfig, observation

ENV_ID = "mobipush/Push-v0"


def register_envs() -> None:
    """Register the bundled environments with Gymnasium (idempotent)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="mobipush.envs.push_env:PushEnv", max_episode_steps=MAX_EPISODE_STEPS)


register_envs()

__all__ = ["ENV_ID", "MAX_EPISODE_STEPS", "THESIS_GOALS", "PushEnv", "PushEnvConfig", "observation", "register_envs"]
