"""mobipush: learning-based pushing with non-holonomic mobile robots.

``import mobipush`` is light: the simulator (``mobipush.World``, ``mobipush.Scenario``) and the torch-based
subpackages load on first use, so a robot that only runs a controller never imports MuJoCo or Gymnasium.
``mobipush/Push-v0`` is registered with Gymnasium by ``import mobipush.envs`` (any use of ``mobipush.envs``).
"""

import importlib
import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering unless the user chose a backend

from mobipush import core  # noqa: E402
from mobipush.core.state import PushState  # noqa: E402

__version__ = "0.1.0"

_SUBPACKAGES = ("collection", "control", "data", "envs", "experiments", "geometry", "models", "planning", "registry",
                "spec", "world")
_SIMULATOR = {"World": "mobipush.world", "Scenario": "mobipush.world"}


def __getattr__(name: str):
    """``mobipush.World``, ``mobipush.models``, ... load on first use (MuJoCo, torch)."""
    if name in _SIMULATOR:
        return getattr(importlib.import_module(_SIMULATOR[name]), name)
    if name in _SUBPACKAGES:
        return importlib.import_module(f"mobipush.{name}")
    raise AttributeError(f"module 'mobipush' has no attribute {name!r}")


__all__ = ["PushState", "Scenario", "World", "__version__", "core", *_SUBPACKAGES]
