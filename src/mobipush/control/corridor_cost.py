"""The corridor terms of the pushing cost (thesis eq 4.16-4.18), looked up for whole batches of rollouts.

Beside eq 4.8-4.15, pushing between obstacles adds C9 ``M(robot)`` and C10 ``M(object)`` (the normalised
corridor: 0 on the path, 1 at its edge) and C11 ``|theta_o - theta_path|`` (the object's heading against
the direction to a target a lookahead along the path). Here, also:

* the goal distance of eq 4.8 and 4.15 becomes the distance *along free space* (a geodesic field from the
  goal, so a rollout is never drawn into a wall by a straight line through it), and C11 takes the place of
  C4's angle to the goal, which points through the obstacle in a detour;
* a collision term for a robot centre within the inscribed radius of an obstacle (its footprint touches
  it) and an object centre within the object's own radius of one.

All fields are precomputed on the planning grid and sampled bilinearly with one ``grid_sample`` call per
point set, on the rollout's device: no Python loop over samples or steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from scipy import ndimage
from skimage.graph import MCP_Geometric

from mobipush.control.push_cost import PushCost, PushCostWeights
from mobipush.control.push_dynamics import OBJECT, ROBOT
from mobipush.errors import InputError
from mobipush.geometry import wrap_angle
from mobipush.planning.corridor import Corridor
from mobipush.planning.costmap import INSCRIBED, Costmap

FIELDS = ("normalized", "robot_collision", "object_collision", "cost_to_go", "cos_path", "sin_path")


@dataclass(frozen=True)
class CorridorWeights:
    """C9-C11 and the collision weight (thesis eq 4.16-4.18; the thesis publishes no values).

    Args:
        c9_robot_corridor: C9 on ``M`` at the robot centre.
        c10_object_corridor: C10 on ``M`` at the object centre.
        c11_path_angle: C11 on ``|theta_o - theta_path|`` [1/rad].
        collision: per step with the robot's footprint or the object in an obstacle.
        lookahead: distance along the path of the intermediate target of ``theta_path`` [m].
        object_radius: the object's collision radius [m] (half the box's shorter side by default).
    """

    c9_robot_corridor: float = 5.0
    c10_object_corridor: float = 10.0
    c11_path_angle: float = 20.0
    collision: float = 1000.0
    lookahead: float = 1.0
    object_radius: float = 0.16

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"corridor weight {name}={value} must be finite and >= 0")


def corridor_fields(costmap: Costmap, corridor: Corridor, goal, weights: CorridorWeights) -> np.ndarray:
    """The fields ``(6, rows, cols)`` float32 of :data:`FIELDS` on the corridor's grid.

    ``cost_to_go`` is the geodesic distance [m] to the goal through cells the robot's centre may occupy
    (cost below inscribed); blocked cells get the largest finite value plus their straight distance, so the
    field still slopes towards the goal. ``theta_path`` is stored as its cosine and sine, which interpolate.
    """
    grid = costmap.grid
    robot_hit = (costmap.costs >= INSCRIBED).astype(np.float32)
    object_distance = ndimage.distance_transform_edt(~costmap.occupied) * grid.resolution
    object_hit = (object_distance <= weights.object_radius).astype(np.float32)
    goal_cell = grid.to_cell(goal)
    if not grid.contains(goal_cell):
        raise InputError(f"goal {tuple(goal)} is off the map {grid.extent}")
    passable = np.where(costmap.costs < INSCRIBED, 1.0, np.inf)
    passable[goal_cell[0], goal_cell[1]] = 1.0
    geodesic, _ = MCP_Geometric(passable).find_costs([tuple(int(v) for v in goal_cell)])
    geodesic = geodesic * grid.resolution
    x, y = grid.centres()
    straight = np.hypot(x - goal[0], y - goal[1])
    finite = np.isfinite(geodesic)
    top = float(geodesic[finite].max()) if finite.any() else 0.0
    cost_to_go = np.where(finite, geodesic, top + straight)
    # theta_path at every cell: the direction from the cell to the lookahead target of its nearest path point
    path = corridor.path
    steps = np.hypot(*np.diff(path, axis=0).T)
    along = np.concatenate([[0.0], np.cumsum(steps)])
    target_index = np.searchsorted(along, along + weights.lookahead).clip(max=len(path) - 1)
    _, nearest = _nearest_path_point(x, y, path)
    target = path[target_index[nearest]]
    theta = np.arctan2(target[..., 1] - y, target[..., 0] - x)
    at_goal = np.hypot(target[..., 0] - x, target[..., 1] - y) < 1e-6
    theta = np.where(at_goal, 0.0, theta)
    return np.stack([corridor.normalized, robot_hit, object_hit, cost_to_go, np.cos(theta), np.sin(theta)]
                    ).astype(np.float32)


def _nearest_path_point(x: np.ndarray, y: np.ndarray, path: np.ndarray, chunk: int = 64):
    best = np.full(x.shape, np.inf)
    index = np.zeros(x.shape, dtype=int)
    for start in range(0, len(path), chunk):
        c = path[start:start + chunk]
        d = np.hypot(x[..., None] - c[:, 0], y[..., None] - c[:, 1])
        i = d.argmin(axis=-1)
        dmin = np.take_along_axis(d, i[..., None], axis=-1)[..., 0]
        better = dmin < best
        best[better], index[better] = dmin[better], start + i[better]
    return best, index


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


class CorridorCost(PushCost):
    """The pushing cost with the corridor terms (module docstring), for one goal and corridor.

    Args:
        goal: ``(x, y)`` of the object goal in W.
        costmap: the inflated costmap the corridor was planned on.
        corridor: the pushing corridor.
        weights: eq 4.8-4.15's weights (C4 is replaced by C11, see the module docstring).
        corridor_weights: C9-C11 and the collision weight.
        device: where the fields live (the rollout's device).
    """

    def __init__(self, goal, costmap: Costmap, corridor: Corridor, weights: PushCostWeights | None = None,
                 corridor_weights: CorridorWeights | None = None, device: str | torch.device = "cpu"):
        super().__init__(goal, weights)
        self.corridor_weights = corridor_weights or CorridorWeights()
        self.costmap, self.corridor = costmap, corridor
        fields = corridor_fields(costmap, corridor, self.goal, self.corridor_weights)
        self.sampler = FieldSampler(fields, costmap.grid.origin, costmap.grid.resolution, device)

    def set_goal(self, goal) -> None:
        goal = np.asarray(goal, dtype=float)
        if hasattr(self, "sampler") and not np.array_equal(goal, self.goal):
            raise InputError("a CorridorCost is built for one goal; plan a new corridor for another")
        super().set_goal(goal)

    def terms(self, states: torch.Tensor, actions: torch.Tensor) -> dict[str, torch.Tensor]:
        """Each term separately, shaped like ``states[..., 0]``."""
        w, cw = self.weights, self.corridor_weights
        terms = super().terms(states, actions)
        robot, obj = states[..., ROBOT], states[..., OBJECT]
        at_object = self.sampler(obj[..., 0:2])
        at_robot = self.sampler(robot[..., 0:2])
        m_obj, _, object_hit, to_go, cos_p, sin_p = at_object
        m_robot, robot_hit = at_robot[0], at_robot[1]
        theta_path = torch.atan2(sin_p, cos_p)
        dist = torch.linalg.vector_norm(self._goal(states) - obj[..., 0:2], dim=-1)
        terms["distance"] = w.c_distance * to_go
        terms["angle"] = cw.c11_path_angle * wrap_angle(obj[..., 2] - theta_path).abs() * self._angle_fade(dist)
        terms["robot_corridor"] = cw.c9_robot_corridor * m_robot
        terms["object_corridor"] = cw.c10_object_corridor * m_obj
        terms["collision"] = cw.collision * ((robot_hit > 0.5) | (object_hit > 0.5)).to(states.dtype)
        return terms

    def terminal_cost(self, final_states: torch.Tensor) -> torch.Tensor:
        """Eq 4.15 with the distance along free space."""
        return self.weights.c8_terminal * self.sampler(final_states[..., OBJECT][..., 0:2])[3]
