"""Collisions scored from poses: what a lab with motion capture and a map of its obstacles can tell.

In simulation a push stops on a collision because MuJoCo's contacts say so (:meth:`World._contacts`). A lab has no
such sensor, only the poses its motion capture gives and the obstacles it knows. :class:`PoseCollisions` asks the
same question of poses: it places a world of the scene's obstacles, the robot and the object at them and runs
MuJoCo's collision detection on that world's geometry (no physics), so a push over ROS, or a recorded push read
back from a dataset, stops and is scored on a collision by the rule the in-process episodes use.

Example::

    check = PoseCollisions("thesis-lab")
    robot_hit, object_hit = check((4.0, 1.0, 0.0), (4.7, 1.0, 0.0))
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from mobipush.core.state import PushState
from mobipush.errors import InputError
from mobipush.spec.scenes import Scene, load_scene
from mobipush.world.scenario import Scenario
from mobipush.world.world import World


class PoseCollisions:
    """Whether the robot or the object touches a scene's obstacles at given poses.

    Args:
        scene: a shipped scene's name, a scene file or a :class:`~mobipush.spec.scenes.Scene` (its obstacles and
            walls are the world's).
        obj: the object spec (its footprint).
        robot: the robot spec (its chassis and bumper).
    """

    def __init__(self, scene: str | Path | Scene, obj: str = "box", robot: str = "husky"):
        self.scene = scene if isinstance(scene, Scene) else load_scene(scene)
        self._world = World(Scenario(obj=obj, robot=robot, obstacles=self.scene.obstacles))

    def __call__(self, robot_pose, object_pose) -> tuple[bool, bool]:
        """``(robot_hit, object_hit)`` for ``(x, y, theta)`` poses [m, m, rad] in W (InputError if not finite)."""
        return self._world.collisions_at(robot_pose, object_pose)

    def flag(self, state: PushState) -> PushState:
        """``state`` with its collision flags set where its poses touch an obstacle (flags already set stay)."""
        robot_hit, object_hit = self(state.robot[0:3], state.object[0:3])
        flags = (state.robot_collision or robot_hit, state.object_collision or object_hit)
        if flags == (state.robot_collision, state.object_collision):
            return state
        return replace(state, robot_collision=flags[0], object_collision=flags[1])

    def first_collision(self, robot: np.ndarray, obj: np.ndarray) -> int | None:
        """The index of the first row of a path, robot ``(N, >=3)`` and object ``(N, >=3)`` poses, where either
        touches an obstacle; None when none does."""
        robot, obj = np.asarray(robot, dtype=float), np.asarray(obj, dtype=float)
        if robot.ndim != 2 or obj.ndim != 2 or len(robot) != len(obj) or robot.shape[1] < 3 or obj.shape[1] < 3:
            raise InputError(f"paths of robot {robot.shape} and object {obj.shape} poses must be (N, >=3) alike")
        for i in range(len(robot)):
            if any(self(robot[i, 0:3], obj[i, 0:3])):
                return i
        return None
