"""What every controller sees: the :class:`PushState`, and the Table 4.2 initial condition.

Nothing here knows about the simulator: a state estimator on a real robot builds the same
:class:`PushState` (:meth:`PushState.from_poses`) as :class:`mobipush.world.World` does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

CONTROL_PERIOD = 0.1
"""Control period of every controller, plant and dataset [s] (design.md section 1). The one definition."""


@dataclass(frozen=True)
class PushState:
    """What a controller sees after a control period.

    Attributes:
        robot: ``(5,)`` ``[x, y, theta, v, omega]`` in W.
        object: ``(6,)`` ``[x, y, theta, vx, vy, omega]`` in W.
        time: seconds since reset.
        in_contact: bumper within the contact gap of the object and the contact point on the usable arc.
        contact_gap: bumper-object distance [m] (negative when penetrating).
        contact_angle: angle of the bumper point nearest the object, in R [rad].
        touching: an actual bumper/chassis-object contact.
        robot_collision: the robot touches an obstacle.
        object_collision: the object touches an obstacle.
        friction: current object-floor friction coefficient (nan when unknown, as on a real robot).
        goal: ``(2,)`` goal of the episode in W.
        age: how old the poses in this state are when it is handed over [s]: 0 for a fresh measurement, the
            latency of the sensing chain, or the time since the last pose during a motion-capture dropout
            (:mod:`mobipush.faults`; a real robot's state estimator sets it the same way).
    """

    robot: np.ndarray
    object: np.ndarray
    time: float
    in_contact: bool
    contact_gap: float
    contact_angle: float
    touching: bool
    robot_collision: bool
    object_collision: bool
    friction: float
    goal: np.ndarray = field(default_factory=lambda: np.zeros(2))
    age: float = 0.0

    @classmethod
    def from_poses(cls, robot, obj, time: float = 0.0, goal=(0.0, 0.0)) -> PushState:
        """A state from estimated robot ``(5,)`` and object ``(6,)`` states alone, as a real robot's state
        estimator gives them: contact is assumed, no collisions, the friction unknown (nan)."""
        return cls(robot=np.asarray(robot, dtype=float), object=np.asarray(obj, dtype=float), time=float(time),
                   in_contact=True, contact_gap=0.0, contact_angle=0.0, touching=True, robot_collision=False,
                   object_collision=False, friction=float("nan"), goal=np.asarray(goal, dtype=float))

    def goal_distance(self, goal) -> float:
        """Distance from the object centre to ``goal`` ``(x, y)`` [m]."""
        return float(np.hypot(self.object[0] - goal[0], self.object[1] - goal[1]))


@dataclass(frozen=True)
class InitialCondition:
    """Table 4.2 variables: robot and object angles [rad] and O_y_r, the robot's offset along the pushed face [m]."""

    robot_angle: float
    object_angle: float
    contact_offset: float


def sample_initial_condition(seed: int | np.random.Generator, face_length: float) -> InitialCondition:
    """Draw the Table 4.2 initial condition from a seed (or generator).

    ``theta_r ~ U(-5, 5) deg``, ``theta_o ~ U(-30, 30) deg``, ``O_y_r ~ U(-L/2, L/2)``.
    """
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    return InitialCondition(
        robot_angle=float(rng.uniform(-math.radians(5.0), math.radians(5.0))),
        object_angle=float(rng.uniform(-math.radians(30.0), math.radians(30.0))),
        contact_offset=float(rng.uniform(-0.5 * face_length, 0.5 * face_length)),
    )
