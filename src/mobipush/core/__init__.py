"""The simulator-free core: states, the Controller and Plant contracts, the episode loop, atomic I/O.

Nothing under ``mobipush.core`` imports MuJoCo, Gymnasium or torch: a ROS node on a robot builds on it.
"""

from mobipush.core.assets import asset_path
from mobipush.core.episode import (
    CLEAN_STOPS,
    DEFAULT_ARRIVAL_RADIUS,
    OBSTACLE_PROTOCOL,
    OWN_STOP,
    THESIS_GOALS,
    ContactLossTimer,
    EpisodeProtocol,
    EpisodeResult,
    ProgressWatch,
    StopRule,
    arrival_stop,
    check_goal_reach,
    checked_arrival_radius,
    checked_goal,
    goal_reach,
    path_length,
    pushing_time,
    run_plant_episode,
)
from mobipush.core.io import atomic_write_bytes
from mobipush.core.parallel import parallel_map
from mobipush.core.protocols import Controller, Diagnostics, Plant
from mobipush.core.state import CONTROL_PERIOD, InitialCondition, PushState, sample_initial_condition

__all__ = [
    "CLEAN_STOPS", "CONTROL_PERIOD", "DEFAULT_ARRIVAL_RADIUS", "OBSTACLE_PROTOCOL", "OWN_STOP", "THESIS_GOALS",
    "ContactLossTimer",
    "Controller", "Diagnostics", "EpisodeProtocol", "EpisodeResult", "InitialCondition", "Plant", "ProgressWatch",
    "PushState", "StopRule", "asset_path", "atomic_write_bytes", "check_goal_reach", "checked_goal", "goal_reach",
    "arrival_stop", "checked_arrival_radius", "parallel_map", "path_length", "pushing_time", "run_plant_episode",
    "sample_initial_condition",
]
