"""The corridor terms of the pushing cost (thesis eq 4.16-4.18), looked up for whole batches of rollouts.

Beside eq 4.8-4.15, pushing between obstacles adds C9 ``M(robot)`` and C10 ``M(object)`` (the normalised
corridor: 0 on the path, 1 at its edge) and C11 ``|theta_o - theta_path|`` (the object's heading against
the direction to a target a lookahead along the path). Here, also:

* the goal distance of eq 4.8 and 4.15 becomes the distance *along free space* (a geodesic field from the
  goal, so a rollout is never drawn into a wall by a straight line through it), and C11 takes the place of
  C4's angle to the goal, which points through the obstacle in a detour;
* a collision term: any of five points of the robot's footprint (the bumper's front, the chassis' corners)
  or of the object's (its centre and corners) within ``collision_margin`` of an obstacle cell.

All fields are precomputed on the planning grid and sampled bilinearly with one ``grid_sample`` call per
point set, on the rollout's device: no Python loop over samples or steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np
import torch
from scipy import ndimage
from scipy.spatial import cKDTree
from skimage.graph import MCP_Geometric

from mobipush.control.critics import Critic, RolloutView, angle_fade, replaced
from mobipush.control.push_cost import PushCost, PushCostWeights, free_critics, switched
from mobipush.errors import InputError
from mobipush.geometry import wrap_angle
from mobipush.planning.corridor import Corridor
from mobipush.planning.costmap import INSCRIBED, Costmap

FIELDS = ("normalized", "lethal", "cost_to_go", "cos_path", "sin_path", "inflation", "c11")
ROBOT_FOOTPRINT = ((0.0, 0.0), (0.5, 0.0), (0.371, 0.335), (0.371, -0.335), (-0.619, 0.335), (-0.619, -0.335))
"""Points of the Husky's footprint in R [m]: its centre, the bumper's front and the chassis' corners (the 0.99 x 0.67 m
chassis sits 0.124 m behind the robot centre, its front corners on the 0.5 m bumper circle); other robots:
:meth:`~mobipush.spec.robot.RobotGeometry.footprint_points` (these are its Husky values to the millimetre, kept as
they were tuned)."""


@dataclass(frozen=True)
class CorridorWeights:
    """C9-C11, the collision weight and the corridor's shape (thesis eq 4.16-4.18; the thesis publishes no values).

    The defaults were chosen on tuning seeds 20000-20047 of both clutter scenes, never on the suite's
    (README, "Pushing between obstacles"): with the corridor as wide as the clearance and the cost-to-go as
    plain path length, 12 / 16 detour episodes kept the box; with the guide, rerouting, the costmap weighting
    and the 0.15 m margin, 15 / 16; on 32 fresh tuning seeds 28 / 32, and with the guide keeping 0.7 m from
    obstacles 29 / 32; after making the planning deterministic 28 / 32, and with C11 = 30 instead of 20
    30 / 32 (C11 = 10: 19 / 32). Capping the circles at 1 m did no better and, where the Voronoi path swings wide of an
    obstacle in open space, made the corridor follow the swing. With the heading-aware way round (32 / 32),
    C11 = 10 in the open (3 m or more from obstacles) cut clutter-turn's time from 24.6 to 22.9 s and kept the
    detour at 32 / 32, but lost the box in open space beside a lone post (the CI scene of tests/test_scenes.py,
    two seeds of two), so ``c11_open_space`` stays at C11 by default; a weaker C11 near obstacles (20, 15) or
    an open space from 2 m cost the detour accuracy or boxes. Paying more for progress along the corridor
    (``path_distance`` 20 and ``path_terminal`` 40 in place of the free cost's ``c_distance`` 10 and C8 20) cut
    clutter-turn's time from 24.4 to 22.4 s and the detour's from 18.4 to 17.0 s at 32 / 32 (0.074 and 0.091 m);
    30 and 20 lost the detour 3 boxes, 25 and 40 or 20 and 60 one.

    Args:
        c9_robot_corridor: C9 on ``M`` at the robot centre.
        c10_object_corridor: C10 on ``M`` at the object centre.
        path_distance: per step, on the distance to the goal along the corridor (in place of the free cost's
            ``c_distance``).
        path_terminal: C8 of eq 4.15 on that distance at the horizon's end (in place of the free cost's).
        c11_path_angle: C11 on ``|theta_o - theta_path|`` [1/rad] near obstacles ...
        c11_open_space: ... and where the object is at least ``open_clearance`` from every obstacle; linear in
            between, from ``open_clearance / 2`` (ours: in the open a box turned away from the way costs only
            time, and a strong C11 there holds the robot still rather than pushing the box round).
        open_clearance: [m], see ``c11_open_space``.
        collision: per step with the robot's footprint or the object in an obstacle.
        lookahead: distance along the path of the intermediate target of ``theta_path`` [m].
        object_half_size: the object's half extents ``(along O-x, along O-y)`` [m] (the thesis box: 0.16, 0.24).
        collision_margin: footprint points closer than this to an obstacle cell collide [m].
        costmap_factor: the cost-to-go is a path length weighted, per cell, by ``1 + costmap_factor *
            cost / 252`` (as ROS's navfn and global_planner weigh the costmap): the way it prefers keeps clear
            of obstacles, and a rollout that hugs one is worth less than one on the corridor's middle.
        inflation: per step, on the costmap's inflation cost (over 252) at the object's and the robot's centres:
            a soft push away from obstacles before the collision term's wall (as nav2's MPPI weighs the costmap).
        guide_clearance: the guide cuts corners only where it keeps this far from obstacles [m] (0: wherever
            ``M <= 0.5``); see :func:`~mobipush.planning.corridor.build_corridor`.
        max_radius: the corridor's circles are at most this wide [m] (0: as wide as the clearance, as in the
            thesis); see :func:`~mobipush.planning.corridor.build_corridor`.
    """

    path_distance: float = 20.0
    path_terminal: float = 40.0
    c9_robot_corridor: float = 5.0
    c10_object_corridor: float = 10.0
    c11_path_angle: float = 30.0
    c11_open_space: float = 30.0
    open_clearance: float = 3.0
    collision: float = 1000.0
    lookahead: float = 1.0
    object_half_size: tuple[float, float] = (0.16, 0.24)
    collision_margin: float = 0.15
    costmap_factor: float = 3.0
    inflation: float = 0.0
    max_radius: float = 0.0
    guide_clearance: float = 0.7

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            values = value if isinstance(value, tuple) else (value,)
            if not all(math.isfinite(v) and v >= 0 for v in values):
                raise InputError(f"corridor weight {name}={value} must be finite and >= 0")


def corridor_fields(costmap: Costmap, corridor: Corridor, goal, weights: CorridorWeights) -> np.ndarray:
    """The fields ``(7, rows, cols)`` float32 of :data:`FIELDS` on the corridor's grid (``inflation``: the
    costmap's cost over 252, 1 from the inscribed radius in; ``c11``: C11 at the cell, see
    :class:`CorridorWeights`).

    ``cost_to_go`` is the geodesic distance [m] to the goal through the corridor's cells that the robot's
    centre may occupy (cost below inscribed), see :func:`_corridor_geodesic`. ``theta_path`` (towards the
    lookahead target on the corridor's guide) is stored as its cosine and sine, which interpolate.
    """
    grid = costmap.grid
    obstacle_distance = ndimage.distance_transform_edt(~costmap.occupied) * grid.resolution
    lethal = (obstacle_distance <= weights.collision_margin).astype(np.float32)
    goal_cell = grid.to_cell(goal)
    if not grid.contains(goal_cell):
        raise InputError(f"goal {tuple(goal)} is off the map {grid.extent}")
    cost_to_go = _corridor_geodesic(costmap, corridor, goal_cell, weights.costmap_factor)
    x, y = grid.centres()
    # theta_path at every cell: the direction from the cell to the lookahead target of its nearest guide point
    guide = corridor.guide
    _, nearest = _nearest_path_point(x, y, guide)
    target = guide[corridor.guide_targets(weights.lookahead)[nearest]]
    theta = np.arctan2(target[..., 1] - y, target[..., 0] - x)
    at_goal = np.hypot(target[..., 0] - x, target[..., 1] - y) < 1e-6
    theta = np.where(at_goal, 0.0, theta)
    inflation = np.minimum(costmap.costs, INSCRIBED - 1) / (INSCRIBED - 1.0)
    half = weights.open_clearance / 2
    openness = np.clip((obstacle_distance - half) / half, 0.0, 1.0) if half > 0 else np.zeros_like(obstacle_distance)
    c11 = weights.c11_path_angle + (weights.c11_open_space - weights.c11_path_angle) * openness
    return np.stack([corridor.normalized, lethal, cost_to_go, np.cos(theta), np.sin(theta),
                     inflation, c11]).astype(np.float32)


def _corridor_geodesic(costmap: Costmap, corridor: Corridor, goal_cell, costmap_factor: float = 0.0) -> np.ndarray:
    """The distance [m] to the goal cell along free space *inside the corridor* ``(rows, cols)``, each cell's
    length weighted by ``1 + costmap_factor * cost / 252``.

    Restricting it to the corridor keeps it in step with C9, C10 and C11: a shorter way round the other side
    of an obstacle would otherwise pull the object out of the corridor the other terms hold it in, and the
    two stall against each other. Cells outside the corridor (or where the robot's centre may not be) take
    the value of the nearest cell inside plus the straight distance to it, so the field still slopes back.
    """
    resolution = costmap.grid.resolution
    inside = (corridor.normalized <= 1.0) & (costmap.costs < INSCRIBED)
    inside[goal_cell[0], goal_cell[1]] = True
    step = 1.0 + costmap_factor * np.minimum(costmap.costs, INSCRIBED - 1) / (INSCRIBED - 1.0)
    geodesic, _ = MCP_Geometric(np.where(inside, step, np.inf)).find_costs([tuple(int(v) for v in goal_cell)])
    reached = np.isfinite(geodesic)
    gap, (rows, cols) = ndimage.distance_transform_edt(~reached, return_indices=True)
    return (geodesic[rows, cols] + gap) * resolution


def _nearest_path_point(x: np.ndarray, y: np.ndarray, path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance to and index of the nearest point of ``path (N, 2)`` for every ``(x, y)`` (a k-d tree query)."""
    distance, index = cKDTree(path).query(np.stack([x.ravel(), y.ravel()], axis=-1))
    return distance.reshape(x.shape), index.reshape(x.shape)


class FieldSampler:
    """Bilinear lookups of stacked fields ``(C, rows, cols)`` at points ``(..., 2)`` in W, on a torch device."""

    def __init__(self, fields: np.ndarray, origin: tuple[float, float], resolution: float,
                 device: str | torch.device = "cpu", dtype: torch.dtype = torch.float32):
        self.fields = torch.as_tensor(fields, dtype=dtype, device=device).unsqueeze(0)  # (1, C, H, W)
        rows, cols = fields.shape[1:]
        self._scale = torch.tensor([2.0 / (cols * resolution), 2.0 / (rows * resolution)], dtype=dtype, device=device)
        self._origin = torch.tensor(origin, dtype=dtype, device=device)

    def __call__(self, xy: torch.Tensor) -> torch.Tensor:
        """Fields at ``xy (..., 2)`` -> ``(C, ...)``; points off the map take the border's values."""
        lead = xy.shape[:-1]
        norm = ((xy.reshape(1, -1, 1, 2).to(self.fields.dtype) - self._origin) * self._scale) - 1.0
        out = torch.nn.functional.grid_sample(self.fields, norm, mode="bilinear", padding_mode="border",
                                              align_corners=False)  # (1, C, N, 1)
        return out[0, :, :, 0].reshape(-1, *lead).to(xy.dtype)


class CorridorFields:
    """The corridor's fields (:func:`corridor_fields`) on the rollout's device, and the lookups its critics share
    (one ``grid_sample`` per point set and :class:`~mobipush.control.critics.RolloutView`).

    Args:
        goal: ``(x, y)`` of the object goal in W (the fields are made for it).
        costmap: the inflated costmap the corridor was planned on.
        corridor: the pushing corridor.
        weights: C9-C11 and the collision weight.
        device: where the fields live (the rollout's device).
        footprint: points of the robot's footprint in R [m] that must keep off obstacles.
    """

    def __init__(self, goal, costmap: Costmap, corridor: Corridor, weights: CorridorWeights,
                 device: str | torch.device = "cpu",
                 footprint: tuple[tuple[float, float], ...] = ROBOT_FOOTPRINT):
        self.costmap, self.corridor, self.weights = costmap, corridor, weights
        fields = corridor_fields(costmap, corridor, np.asarray(goal, dtype=float), weights)
        self.sampler = FieldSampler(fields, costmap.grid.origin, costmap.grid.resolution, device)
        self.lethal = FieldSampler(fields[1:2], costmap.grid.origin, costmap.grid.resolution, device)
        hx, hy = weights.object_half_size
        self._robot_points = torch.tensor(footprint, device=device)
        self._object_points = torch.tensor(((0.0, 0.0), (hx, hy), (hx, -hy), (-hx, hy), (-hx, -hy)), device=device)

    def at_object(self, view: RolloutView) -> torch.Tensor:
        """The fields ``(7, ...)`` at the object centres."""
        return view.memo("corridor_at_object", lambda: self.sampler(view.obj[..., 0:2]))

    def at_robot(self, view: RolloutView) -> torch.Tensor:
        """The fields ``(7, ...)`` at the robot centres."""
        return view.memo("corridor_at_robot", lambda: self.sampler(view.robot[..., 0:2]))

    def collides(self, view: RolloutView) -> torch.Tensor:
        """Whether the robot's footprint or the object's corners touch a lethal cell: ``(...)`` bool."""
        return view.memo("corridor_collides", lambda: self._hits(view.robot[..., 0:3], self._robot_points)
                         | self._hits(view.obj[..., 0:3], self._object_points))

    def _hits(self, pose: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        """Whether any of ``points (P, 2)`` (in the frame of ``pose (..., 3)``) lies on a lethal cell: ``(...)``."""
        c, s = torch.cos(pose[..., 2:3]), torch.sin(pose[..., 2:3])
        px, py = points[:, 0].to(pose.dtype), points[:, 1].to(pose.dtype)
        xy = torch.stack([pose[..., 0:1] + c * px - s * py, pose[..., 1:2] + s * px + c * py], dim=-1)  # (..., P, 2)
        return self.lethal(xy)[0].amax(dim=-1) > 0.5


@dataclass(frozen=True)
class PathDistance(Critic):
    """In place of the straight goal distance: the distance to the goal along the corridor, per step."""

    name: ClassVar[str] = "distance"
    fields: CorridorFields | None = None

    def __call__(self, view: RolloutView) -> torch.Tensor:
        return self.weight * self.fields.at_object(view)[2]


@dataclass(frozen=True)
class PathAngle(Critic):
    """C11 |theta_o - theta_path| (eq 4.18) in place of C4, faded as C4 is; its weight scales the C11 field
    (``c11_path_angle`` near obstacles, ``c11_open_space`` in the open), 1 as tuned."""

    name: ClassVar[str] = "angle"
    fields: CorridorFields | None = None
    fade_radius: float = 1.0

    def __call__(self, view: RolloutView) -> torch.Tensor:
        _, _, _, cos_p, sin_p, _, c11 = self.fields.at_object(view)
        theta_path = torch.atan2(sin_p, cos_p)
        return self.weight * c11 * wrap_angle(view.heading - theta_path).abs() * angle_fade(view.distance,
                                                                                            self.fade_radius)


@dataclass(frozen=True)
class RobotCorridor(Critic):
    """C9 M(robot) (eq 4.16)."""

    name: ClassVar[str] = "robot_corridor"
    fields: CorridorFields | None = None

    def __call__(self, view: RolloutView) -> torch.Tensor:
        return self.weight * self.fields.at_robot(view)[0]


@dataclass(frozen=True)
class ObjectCorridor(Critic):
    """C10 M(object) (eq 4.17)."""

    name: ClassVar[str] = "object_corridor"
    fields: CorridorFields | None = None

    def __call__(self, view: RolloutView) -> torch.Tensor:
        return self.weight * self.fields.at_object(view)[0]


@dataclass(frozen=True)
class Collision(Critic):
    """Per step with the robot's footprint or the object within the collision margin of an obstacle (ours)."""

    name: ClassVar[str] = "collision"
    fields: CorridorFields | None = None

    def __call__(self, view: RolloutView) -> torch.Tensor:
        return self.weight * self.fields.collides(view).to(view.states.dtype)


@dataclass(frozen=True)
class Inflation(Critic):
    """Per step on the costmap's inflation cost (over 252) at the object's and the robot's centres (ours)."""

    name: ClassVar[str] = "inflation"
    fields: CorridorFields | None = None

    def __call__(self, view: RolloutView) -> torch.Tensor:
        return self.weight * (self.fields.at_object(view)[5] + self.fields.at_robot(view)[5])


@dataclass(frozen=True)
class PathTerminal(Critic):
    """Eq 4.15 with the distance along the corridor, in place of the straight one."""

    name: ClassVar[str] = "terminal"
    fields: CorridorFields | None = None

    def __call__(self, view: RolloutView) -> torch.Tensor:
        return self.weight * self.fields.at_object(view)[2]


def corridor_critics(fields: CorridorFields, weights: PushCostWeights | None = None
                     ) -> tuple[tuple[Critic, ...], tuple[Critic, ...]]:
    """The running and terminal critics between obstacles: eq 4.8-4.15's (:func:`free_critics`) with the distance
    along the corridor and C11 swapped in for the straight distance and C4, then C9, C10, the collision term and
    the inflation term added (those named in ``weights.disabled`` off)."""
    weights = weights or PushCostWeights()
    cw = fields.weights
    running, terminal = free_critics(replace(weights, disabled=()))
    running = replaced(running, (
        PathDistance(cw.path_distance, fields=fields),
        PathAngle(1.0, fields=fields, fade_radius=weights.angle_fade_radius),
        RobotCorridor(cw.c9_robot_corridor, fields=fields),
        ObjectCorridor(cw.c10_object_corridor, fields=fields),
        Collision(cw.collision, fields=fields),
        Inflation(cw.inflation, fields=fields),
    ))
    terminal = tuple(c for c in replaced(terminal, (PathTerminal(cw.path_terminal, fields=fields),))
                     if c.name != "heading")  # corridors take point goals
    return switched(running, weights.disabled), switched(terminal, weights.disabled)


def corridor_cost(goal, costmap: Costmap, corridor: Corridor, weights: PushCostWeights | None = None,
                  corridor_weights: CorridorWeights | None = None, device: str | torch.device = "cpu",
                  footprint: tuple[tuple[float, float], ...] = ROBOT_FOOTPRINT) -> PushCost:
    """The pushing cost between obstacles (module docstring) for one goal and corridor: a
    :class:`~mobipush.control.push_cost.PushCost` of :func:`corridor_critics`, its goal fixed (another goal needs
    another corridor)."""
    fields = CorridorFields(goal, costmap, corridor, corridor_weights or CorridorWeights(), device, footprint)
    return PushCost(goal, weights, critics=corridor_critics(fields, weights), fixed_goal=True)
