"""Collisions scored from poses: what a lab with motion capture and a map of its obstacles can tell.

In simulation a push stops on a collision because MuJoCo's contacts say so. A lab has no such sensor, only the poses
its motion capture gives and the obstacles it knows. :class:`PoseCollisions` asks the same question of poses, seen
from above: the robot's chassis box and bumper (:meth:`~mobipush.spec.robot.RobotGeometry.chassis_outline`,
:meth:`~mobipush.spec.robot.RobotGeometry.bumper_outline`: the shapes the simulation collides) and the object's
footprint (a box's rectangle, a cylinder's circle) placed at the poses, against the scene's obstacles and walls
(rectangles), by the separating axis test of convex shapes. No simulator: it runs on the robot's computer (the
push controller node's collision stop), and a recorded push read back from a dataset is scored by it too. Heights
are not looked at (every shipped obstacle stands higher than the bumper).

Example::

    check = PoseCollisions("thesis-lab")
    robot_hit, object_hit = check((4.0, 1.0, 0.0), (4.7, 1.0, 0.0))
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from mobipush.core.state import PushState
from mobipush.errors import InputError
from mobipush.spec.objects import parse_object_spec
from mobipush.spec.robots import parse_robot_spec
from mobipush.spec.scenes import Scene, load_scene


def _axes(polygon: np.ndarray) -> np.ndarray:
    """Unit normals ``(N, 2)`` of a convex polygon's edges ``(N, 2)`` (either winding)."""
    edges = np.roll(polygon, -1, axis=0) - polygon
    normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1)
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    return normals[lengths[:, 0] > 1e-12] / lengths[lengths[:, 0] > 1e-12]


def convex_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two convex polygons ``(N, 2)``, ``(M, 2)`` overlap (touching counts): no edge normal of either
    separates their projections."""
    axes = np.concatenate([_axes(a), _axes(b)]).T
    pa, pb = a @ axes, b @ axes
    return not np.any((pa.max(axis=0) < pb.min(axis=0)) | (pb.max(axis=0) < pa.min(axis=0)))


def circle_overlaps_convex(center: np.ndarray, radius: float, polygon: np.ndarray) -> bool:
    """Whether a disc overlaps a convex polygon ``(N, 2)`` (touching counts): its centre inside, or an edge within
    ``radius`` of it."""
    start = polygon
    edge = np.roll(polygon, -1, axis=0) - start
    to_center = center - start
    cross = edge[:, 0] * to_center[:, 1] - edge[:, 1] * to_center[:, 0]
    if np.all(cross >= 0) or np.all(cross <= 0):
        return True  # the centre is on one side of every edge: inside
    t = np.clip(np.einsum("ij,ij->i", to_center, edge) / np.maximum(np.einsum("ij,ij->i", edge, edge), 1e-24), 0.0, 1.0)
    return bool(np.min(np.linalg.norm(start + t[:, None] * edge - center, axis=1)) <= radius)


def _placed(outline: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """An outline in its body's frame ``(N, 2)`` placed at ``pose = (x, y, theta)`` in W."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return outline @ np.array([[c, s], [-s, c]]) + pose[0:2]


class PoseCollisions:
    """Whether the robot or the object touches a scene's obstacles at given poses.

    Args:
        scene: a shipped scene's name, a scene file or a :class:`~mobipush.spec.scenes.Scene` (its obstacles, walls
            included).
        obj: the object spec (its footprint).
        robot: the robot spec (its chassis and bumper).
    """

    def __init__(self, scene: str | Path | Scene, obj: str = "box", robot: str = "husky"):
        self.scene = scene if isinstance(scene, Scene) else load_scene(scene)
        geometry = parse_robot_spec(robot).geometry
        self._robot_parts = (geometry.chassis_outline(), geometry.bumper_outline())
        spec = parse_object_spec(obj)
        self._radius = spec.radius if spec.kind == "cylinder" else None
        hx, hy = 0.5 * spec.width, 0.5 * spec.length  # a box's pushed faces are its long sides: length along O_y
        self._object_outline = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
        self._obstacles = [o.corners() for o in self.scene.obstacles]
        # bounding circles: an obstacle farther than the two radii cannot touch (most are, most of the time)
        self._obstacle_centres = np.array([np.asarray(o.center, dtype=float) for o in self.scene.obstacles]).reshape(-1, 2)
        self._obstacle_radii = np.array([0.5 * math.hypot(*o.size) for o in self.scene.obstacles])
        self._robot_radius = max(float(np.linalg.norm(part, axis=1).max()) for part in self._robot_parts)
        self._object_radius = self._radius if self._radius is not None else math.hypot(hx, hy)

    def _near(self, xy: np.ndarray, radius: float) -> list[np.ndarray]:
        """The obstacles whose bounding circle meets the disc of ``radius`` about ``xy``."""
        distance = np.linalg.norm(self._obstacle_centres - xy, axis=1)
        return [self._obstacles[i] for i in np.nonzero(distance <= self._obstacle_radii + radius)[0]]

    def __call__(self, robot_pose, object_pose) -> tuple[bool, bool]:
        """``(robot_hit, object_hit)`` for ``(x, y, theta)`` poses [m, m, rad] in W (InputError if not finite)."""
        robot, obj = (_pose(name, p) for name, p in (("robot pose", robot_pose), ("object pose", object_pose)))
        near_robot = self._near(robot[0:2], self._robot_radius)
        robot_hit = any(convex_overlap(_placed(part, robot), o) for part in self._robot_parts for o in near_robot)
        near_object = self._near(obj[0:2], self._object_radius)
        if self._radius is not None:
            object_hit = any(circle_overlaps_convex(obj[0:2], self._radius, o) for o in near_object)
        else:
            footprint = _placed(self._object_outline, obj)
            object_hit = any(convex_overlap(footprint, o) for o in near_object)
        return robot_hit, object_hit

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


def _pose(name: str, value) -> np.ndarray:
    pose = np.asarray(value, dtype=float).reshape(-1)
    if pose.shape != (3,) or not np.all(np.isfinite(pose)):
        raise InputError(f"{name} must be three finite numbers (x, y, theta), got {np.asarray(value).tolist()}")
    return pose
