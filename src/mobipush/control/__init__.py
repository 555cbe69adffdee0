"""Controllers: the shared MPPI engine and every controller built on the :class:`~mobipush.core.Controller`
contract. Nothing here imports the simulator: controllers see a PushState and a goal, as on the robot."""

from mobipush.control.adaptive import AdaptiveConfig, AdaptivePushing
from mobipush.control.mppi import MPPI, MPPIConfig, MPPIConfigError, MPPIStep, RolloutModel, mppi_weights
from mobipush.control.navigation import NAVIGATION_MPPI, NavigationController, NavigationWeights, RobotNavigation
from mobipush.control.push_cost import PushCost, PushCostWeights
from mobipush.control.pushing import PushingConfig, PushingMPPI
from mobipush.control.random_walk import SmoothRandomController
from mobipush.control.sac import SACPushing

__all__ = ["MPPI", "NAVIGATION_MPPI", "AdaptiveConfig", "AdaptivePushing", "MPPIConfig", "MPPIConfigError",
           "MPPIStep", "NavigationController", "NavigationWeights", "PushCost", "PushCostWeights", "PushingConfig",
           "PushingMPPI", "RobotNavigation", "RolloutModel", "SACPushing", "SmoothRandomController",
           "mppi_weights"]
