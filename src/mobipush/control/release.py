"""The push's end as the pushing cost sees it: arrival, then the slide of the release.

An episode ends once the object is within the arrival radius of its goal (the shared stop rule, and the MPPI's own
``arrival_radius``); then the robot is commanded to stop and the object comes to rest. A rollout that scores every
step of its horizon as if the push went on prefers to creep up to the goal and stop there, so the push ends at the
arrival radius with the object nearly still, as far from the goal as the radius. What happens instead is a release:
the base brakes at its deceleration bound ``a`` from the speed ``v`` it has when the object crosses the radius, and
the object, held against the bumper (the floor decelerates the thesis box at ``mu g`` = 2.9 m/s^2, faster than
the base brakes), moves on with it by the braking distance ``v^2 / (2 a)``, the way it is moving. Measured over
the held-out free suite's arrivals: the slide is 0.46-0.53 v^2 under the sim profile's 1.0 m/s^2 and 0.94-1.04 v^2
under the real profile's 0.5 m/s^2 (``results/evaluation/free`` and ``real-profile``, trajectories of the first seed).

:class:`ReleaseStop` scores a rollout as that end: the running costs count up to the step at which the object first
crosses the radius, and at that step the predicted rest point costs ``weight * |rest - goal|``
(``rest = p + v^2 / (2 a) u``, with ``p`` the object's position, ``u`` the direction of its velocity and ``v`` the
robot's speed there); the terminal costs count only for rollouts that never cross. So among the plans that arrive,
the one whose release places the object best wins, and a brisk straight arrival is no longer the costlier one.
The slide goes the way the object moves, not the way the robot faces: scored along the robot's heading, plans
swung the robot round at the crossing to aim a slide the box would not make (tuning seed 3005 at (3, -1): the
robot turned 45 deg against the box, lost it 0.092 m out).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from mobipush.errors import InputError


@dataclass(frozen=True)
class ReleaseStop:
    """The arrival-and-release end of a push, for the cost (module docstring).

    Args:
        weight: cost per metre of the predicted rest point's distance from the goal.
        radius: the arrival radius [m] at which the push ends.
        decel: the base's deceleration bound [m/s^2] (the limit profile's ``accel_max``).
    """

    weight: float
    radius: float
    decel: float

    def __post_init__(self) -> None:
        for name in ("weight", "radius", "decel"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"release {name}={value} must be positive")

    def score(self, states: torch.Tensor, goal: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The release of rollouts ``states (..., T, 14)`` towards ``goal (2,)``.

        Returns:
            ``keep (..., T)``: 1.0 up to and including the step at which the object first comes within the
            radius, 0.0 after it (all ones for a rollout that never does); ``cost (..., T)``: the release cost at
            that step, zero elsewhere; ``arrives (...)``: whether the rollout crosses the radius at all.
        """
        inside = torch.linalg.vector_norm(states[..., 5:7] - goal, dim=-1) < self.radius
        crossings = torch.cumsum(inside, dim=-1)
        first = inside & (crossings == 1)
        keep = (crossings - inside.to(crossings.dtype) == 0).to(states.dtype)
        speed = states[..., 3].clamp(min=0.0)
        slide = speed * speed / (2.0 * self.decel)
        velocity = states[..., 8:10]
        way = velocity / torch.linalg.vector_norm(velocity, dim=-1, keepdim=True).clamp(min=1e-9)
        rest = states[..., 5:7] + slide.unsqueeze(-1) * way
        cost = self.weight * torch.linalg.vector_norm(rest - goal, dim=-1) * first.to(states.dtype)
        return keep, cost, inside.any(dim=-1)
