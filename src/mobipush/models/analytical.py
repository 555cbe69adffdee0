"""The analytical comparison model: quasi-static pushing with an ellipsoidal limit surface.

Lynch, Maekawa and Tanie (1992), "Manipulation and active sensing by pushing using tactile feedback":
with uniform support pressure, the object's limit surface is approximated by the ellipsoid
``(fx^2 + fy^2) / f_max^2 + m^2 / m_max^2 = 1``, so a contact force ``F`` at point ``p`` moves the object
with the twist ``V ~ (fx, fy, m / c^2)`` where ``c = m_max / f_max`` is the mean distance of the support
area from the centre. The friction cone at the contact maps to a *motion cone* of contact-point
velocities:

* pusher velocity inside the motion cone: the contact **sticks** and the object moves so that the contact
  point follows the pusher (eq. of Lynch et al.: ``vx = ((c^2 + px^2) vpx + px py vpy) / (c^2 + px^2 + py^2)``,
  ``vy = (px py vpx + (c^2 + py^2) vpy) / (c^2 + px^2 + py^2)``, ``omega = (px vy - py vx) / c^2``);
* outside it the contact **slides** and the object moves with the twist of the nearer cone edge, scaled so
  the normal velocities of pusher and contact point agree;
* a pusher moving away from the object, or not touching it, leaves it at rest.

It reads the same 12 object-frame inputs as the learned models and predicts the same 6 changes.
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
import torch

from mobipush.spec.objects import ObjectSpec
from mobipush.spec.robot import CONTROL_PERIOD, RobotGeometry


def mean_support_distance(spec: ObjectSpec, grid: int = 200) -> float:
    """``c = m_max / f_max``: mean distance of the footprint from its centre under uniform pressure [m]."""
    if spec.kind == "cylinder":
        return 2.0 * spec.radius / 3.0
    xs = (np.arange(grid) + 0.5) / grid - 0.5
    x, y = np.meshgrid(xs * spec.width, xs * spec.length)
    return float(np.hypot(x, y).mean())


def _cross(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


class QuasiStaticPushModel:
    """Quasi-static point pushing (module docstring) behind the step protocol of the learned models.

    Args:
        spec: the pushed object.
        robot: robot geometry (bumper radius).
        pusher_friction: bumper-object friction coefficient (the motion cone's width).
        contact_tolerance: bumper-object gaps up to this count as contact [m].
        dt: control period [s].
    """

    kind = "analytical"
    probabilistic = False
    members = 1

    def __init__(self, spec: ObjectSpec, robot: RobotGeometry | None = None, pusher_friction: float = 0.2,
                 contact_tolerance: float = 0.02, dt: float = CONTROL_PERIOD):
        self.spec = spec
        self.robot = robot or RobotGeometry()
        self.pusher_friction = pusher_friction
        self.contact_tolerance = contact_tolerance
        self.dt = dt
        self.c = mean_support_distance(spec)

    def initial_hidden(self, batch: int) -> None:
        return None

    def contact(self, centre: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Contact point ``p (B, 2)``, inward normal ``n (B, 2)`` and gap ``(B,)`` for bumper centres ``(B, 2)`` in O."""
        if self.spec.kind == "box":
            half = torch.tensor([self.spec.width / 2, self.spec.length / 2], dtype=centre.dtype)
            nearest = torch.maximum(torch.minimum(centre, half), -half)
        else:
            direction = centre / torch.linalg.vector_norm(centre, dim=-1, keepdim=True).clamp(min=1e-9)
            nearest = self.spec.radius * direction
        offset = nearest - centre
        dist = torch.linalg.vector_norm(offset, dim=-1)
        normal = offset / dist.clamp(min=1e-9).unsqueeze(-1)
        return nearest, normal, dist - self.robot.bumper_radius

    def object_twist(self, p: torch.Tensor, n: torch.Tensor, v_p: torch.Tensor) -> torch.Tensor:
        """Object twist ``(B, 3)`` ``[vx, vy, omega]`` in O for contact ``p, n (B, 2)`` and pusher velocity ``(B, 2)``."""
        c2 = self.c**2
        px, py = p[..., 0], p[..., 1]
        # sticking solution
        den = c2 + px**2 + py**2
        vx = ((c2 + px**2) * v_p[..., 0] + px * py * v_p[..., 1]) / den
        vy = (px * py * v_p[..., 0] + (c2 + py**2) * v_p[..., 1]) / den
        stick = torch.stack([vx, vy, (px * vy - py * vx) / c2], dim=-1)
        # motion cone edges from the friction cone edges n +- mu t
        t = torch.stack([-n[..., 1], n[..., 0]], dim=-1)
        edges = []
        for sign in (1.0, -1.0):
            f = n + sign * self.pusher_friction * t
            twist = torch.stack([f[..., 0], f[..., 1], (px * f[..., 1] - py * f[..., 0]) / c2], dim=-1)
            v_contact = torch.stack([twist[..., 0] - twist[..., 2] * py, twist[..., 1] + twist[..., 2] * px], dim=-1)
            edges.append((twist, v_contact))
        (tw_l, v_l), (tw_r, v_r) = edges
        span = _cross(v_l, v_r)
        side = torch.sign(span)
        inside = (torch.sign(_cross(v_l, v_p)) * side >= 0) & (torch.sign(_cross(v_p, v_r)) * side >= 0)
        # sliding: the edge on v_p's side, scaled so normal velocities agree
        use_l = _cross(v_r, v_p) * _cross(v_r, v_l) > 0  # v_p lies beyond v_l
        tw_b = torch.where(use_l.unsqueeze(-1), tw_l, tw_r)
        v_b = torch.where(use_l.unsqueeze(-1), v_l, v_r)
        kappa = (v_p * n).sum(-1) / (v_b * n).sum(-1).clamp(min=1e-9)
        slide = kappa.unsqueeze(-1) * tw_b
        twist = torch.where(inside.unsqueeze(-1), stick, slide)
        pushing = (v_p * n).sum(-1) > 0
        return torch.where(pushing.unsqueeze(-1), twist, torch.zeros_like(twist))

    @torch.no_grad()
    def rollout_step(self, inputs: torch.Tensor, hidden=None):
        """Object-frame changes ``(B, 6)`` from the 12 inputs of eq 3.9 (no variance)."""
        centre = inputs[:, 0:2]
        v_centre, omega = inputs[:, 9:11], inputs[:, 11]
        p, n, gap = self.contact(centre)
        rel = p - centre
        v_p = v_centre + omega.unsqueeze(-1) * torch.stack([-rel[:, 1], rel[:, 0]], dim=-1)
        twist = self.object_twist(p, n, v_p)
        twist = torch.where((gap <= self.contact_tolerance).unsqueeze(-1), twist, torch.zeros_like(twist))
        dt = self.dt
        # quasi-static: the object moves with the twist for the whole period; velocities jump to it
        wz = twist[:, 2]
        dtheta = wz * dt
        # exact displacement of a constant twist (expressed in O at the start of the step)
        small = dtheta.abs() < 1e-6
        sinc = torch.where(small, 1.0 - dtheta**2 / 6, torch.sin(dtheta) / torch.where(small, 1.0, dtheta))
        cosc = torch.where(small, dtheta / 2, (1 - torch.cos(dtheta)) / torch.where(small, 1.0, dtheta))
        dx = (twist[:, 0] * sinc - twist[:, 1] * cosc) * dt
        dy = (twist[:, 0] * cosc + twist[:, 1] * sinc) * dt
        vel_now = inputs[:, 6:9]
        delta = torch.stack([dx, dy, dtheta, twist[:, 0] - vel_now[:, 0], twist[:, 1] - vel_now[:, 1],
                             wz - vel_now[:, 2]], dim=-1)
        return delta, None, None

    def to_dict(self) -> dict:
        return {"spec": asdict(self.spec), "robot": asdict(self.robot), "pusher_friction": self.pusher_friction,
                "contact_tolerance": self.contact_tolerance, "dt": self.dt, "c": self.c}
