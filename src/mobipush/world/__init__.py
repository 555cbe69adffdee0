"""The simulated world: MuJoCo scene, objects, friction variability, obstacles, pictures.

The state it returns is :class:`mobipush.core.PushState`; the objects it builds are :mod:`mobipush.spec.objects`'s specs.
"""

from mobipush.world.scenario import FrictionVariability, Obstacle, PoseNoise, Scenario, ScenarioError
from mobipush.world.world import CONTACT_GAP, LidarConfig, World, WorldInputError

__all__ = ["CONTACT_GAP", "FrictionVariability", "LidarConfig", "Obstacle", "PoseNoise", "Scenario", "ScenarioError",
           "World", "WorldInputError"]
