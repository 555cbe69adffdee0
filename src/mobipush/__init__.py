"""mobipush: learning-based pushing with non-holonomic mobile robots."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering unless the user chose a backend

from mobipush import geometry, robot
from mobipush.envs import register_envs
from mobipush.world import PushState, Scenario, World

register_envs()

__version__ = "0.1.0"

__all__ = ["PushState", "Scenario", "World", "__version__", "geometry", "robot"]
