"""mobipush: learning-based pushing with non-holonomic mobile robots."""

import importlib
import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering unless the user chose a backend

from mobipush import geometry, robot  # noqa: E402
from mobipush.envs import register_envs  # noqa: E402
from mobipush.world import PushState, Scenario, World  # noqa: E402

register_envs()

__version__ = "0.1.0"

_SUBPACKAGES = ("control", "data", "experiments", "models")


def __getattr__(name: str):
    """``mobipush.models``, ``mobipush.control``, ... are imported on first use (they pull in torch)."""
    if name in _SUBPACKAGES:
        return importlib.import_module(f"mobipush.{name}")
    raise AttributeError(f"module 'mobipush' has no attribute {name!r}")


__all__ = ["PushState", "Scenario", "World", "__version__", "geometry", "robot", *_SUBPACKAGES]
