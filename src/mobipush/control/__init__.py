"""Controllers: the shared MPPI engine and its users.

The engine and robot navigation sit below the dataset layer (data collection drives the robot with them);
the pushing controller sits above the models, so it is imported on first use to keep the layers acyclic.
"""

from mobipush.control.mppi import MPPI, MPPIConfig, MPPIConfigError, MPPIStep, RolloutModel, mppi_weights
from mobipush.control.navigation import NavigationWeights, RobotNavigation

_PUSHING = {"PushingConfig": "pushing", "PushingMPPI": "pushing", "default_mppi_config": "pushing",
            "PushCost": "push_cost", "PushCostWeights": "push_cost",
            "AdaptivePushing": "adaptive", "AdaptiveConfig": "adaptive", "SACPushing": "sac"}


def __getattr__(name: str):
    if name in _PUSHING:
        import importlib

        return getattr(importlib.import_module(f"mobipush.control.{_PUSHING[name]}"), name)
    raise AttributeError(f"module 'mobipush.control' has no attribute {name!r}")


__all__ = ["MPPI", "MPPIConfig", "MPPIConfigError", "MPPIStep", "NavigationWeights", "RobotNavigation",
           "RolloutModel", "mppi_weights", *_PUSHING]
