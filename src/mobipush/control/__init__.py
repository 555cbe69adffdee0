"""Controllers: the shared MPPI engine and its users."""

from mobipush.control.mppi import MPPI, MPPIConfig, MPPIConfigError, MPPIStep, RolloutModel, mppi_weights
from mobipush.control.navigation import NavigationWeights, RobotNavigation

__all__ = ["MPPI", "MPPIConfig", "MPPIConfigError", "MPPIStep", "NavigationWeights", "RobotNavigation",
           "RolloutModel", "mppi_weights"]
