"""The simulated world: MuJoCo scene, objects, friction variability, obstacles, pictures."""

from mobipush.objects import (
    CYLINDER,
    EXTRA_BOX,
    PRESETS,
    THESIS_BOX,
    ObjectSpec,
    ObjectSpecError,
    parse_object_spec,
)
from mobipush.world.scenario import FrictionVariability, Obstacle, PoseNoise, Scenario, ScenarioError
from mobipush.world.world import (
    CONTACT_GAP,
    InitialCondition,
    LidarConfig,
    PushState,
    World,
    WorldInputError,
    sample_initial_condition,
)

__all__ = [
    "CONTACT_GAP", "CYLINDER", "EXTRA_BOX", "PRESETS", "THESIS_BOX", "FrictionVariability", "InitialCondition",
    "LidarConfig",
    "ObjectSpec", "ObjectSpecError", "Obstacle", "PoseNoise", "PushState", "Scenario", "ScenarioError", "World",
    "WorldInputError", "parse_object_spec", "sample_initial_condition",
]
