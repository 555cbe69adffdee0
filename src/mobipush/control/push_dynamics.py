"""Batched rollouts of robot and object for pushing MPPI (thesis section 4.1.2, eq 4.1-4.3).

The robot follows the unicycle of eq 3.1 (RK4); the object follows the ensemble mean (eq 4.2),
composed through the object frame as in eq 3.9-3.15. The ensemble variance along the way is carried
in the state so the cost can use it.

Rollout state layout, ``(..., 14)``:
``[0:5]`` robot ``[x, y, theta, v, omega]``, ``[5:11]`` object ``[x, y, theta, vx, vy, omega]``,
``[11]`` predicted position variance (sum over x and y of eq 3.5), ``[12:14]`` the object position one
step earlier (for the overshoot penalty, eq 4.12).

Speed: this is the MPPI hot path. The robot's trajectory does not depend on the object, so it is
computed for all T steps at once (RK4 of a unicycle with a constant command has a closed form per
step). Per object step, the transforms of eq 3.10-3.14 share one sine and cosine, and the ensemble's
input normalisation is folded into its first layer. ``step`` is the plain per-step form of the same
model, written with the generic :mod:`mobipush.geometry` functions; tests check the two agree.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from mobipush.geometry import (
    apply_object_delta,
    command_in_object_frame,
    object_velocity_in_object_frame,
    robot_in_object_frame,
)
from mobipush.models.ensemble import GaussianEnsemble, ensemble_moments
from mobipush.robot import CONTROL_PERIOD, unicycle_trajectory, unicycle_velocity_step

STATE_DIM = 14
ROBOT = slice(0, 5)
OBJECT = slice(5, 11)
VARIANCE = 11
PREVIOUS_XY = slice(12, 14)
BF16_MIN_BATCH = 512


def model_input(robot: torch.Tensor, obj: torch.Tensor, command: torch.Tensor) -> torch.Tensor:
    """Eq 3.9: ``[O x_r (6), O x_o (3), O u (3)]``, shape ``(..., 12)``."""
    return torch.cat([
        robot_in_object_frame(robot, obj),
        object_velocity_in_object_frame(obj),
        command_in_object_frame(command, robot[..., 2], obj[..., 2]),
    ], dim=-1)


def rollout_state(robot: np.ndarray, obj: np.ndarray) -> np.ndarray:
    """The ``(14,)`` rollout state of a robot ``(5,)`` and object ``(6,)`` state."""
    return np.concatenate([robot, obj, [0.0], obj[0:2]])


class _FoldedWeights:
    """Per-layer weights ``(M, in, out)`` and biases ``(M, 1, out)`` cast to a matmul dtype, with per-member views."""

    def __init__(self, weights: list[torch.Tensor], biases: list[torch.Tensor], dtype: torch.dtype | None):
        cast = (lambda t: t.to(dtype)) if dtype is not None else (lambda t: t)
        self.dtype = dtype
        self.weights = [cast(w).contiguous() for w in weights]
        self.biases = [cast(b).contiguous() for b in biases]
        self.member_weights = [[w[m] for m in range(w.shape[0])] for w in self.weights]
        self.member_biases = [[b[m, 0] for m in range(b.shape[0])] for b in self.biases]


def resolve_matmul_dtype(device: torch.device) -> str:
    """``"bfloat16"`` on CPUs with fast bf16 matmuls (oneDNN reports support), else ``"float32"``."""
    if device.type == "cpu" and torch.ops.mkldnn._is_mkldnn_bf16_supported():
        return "bfloat16"
    return "float32"


class PushRollout:
    """Rolls out K command sequences with the unicycle robot and an ensemble-mean object.

    Args:
        model: the learned object dynamics (its weights are read once, at construction).
        dt: control period [s].
        per_member: run the ensemble as one matmul per member (faster on CPU) or one batched matmul
            (faster on GPU); ``None`` picks by the model's device.
        matmul_dtype: dtype of the network's matmuls in :meth:`rollout`: ``"float32"``, ``"bfloat16"``
            (about 1.4x faster on CPUs with AMX or AVX512-BF16; the state itself stays in float32) or
            ``"auto"``: bfloat16 on such CPUs for batches of at least ``BF16_MIN_BATCH`` samples (below it
            the casts cost more than the faster matmuls save), float32 elsewhere.
    """

    def __init__(self, model: GaussianEnsemble, dt: float = CONTROL_PERIOD, per_member: bool | None = None,
                 matmul_dtype: str = "auto"):
        if matmul_dtype not in ("auto", "float32", "bfloat16"):
            raise ValueError(f"matmul_dtype={matmul_dtype!r} must be 'auto', 'float32' or 'bfloat16'")
        self._auto = matmul_dtype == "auto"
        if self._auto:
            matmul_dtype = resolve_matmul_dtype(model.input_mean.device)
        self.matmul_dtype = matmul_dtype
        self.model = model
        self.dt = dt
        device = model.input_mean.device
        self.per_member = device.type == "cpu" if per_member is None else per_member
        with torch.no_grad():
            w0, b0 = model.weights[0], model.biases[0]  # (M, in, h), (M, 1, h)
            inv_std = 1.0 / model.input_std
            weights = [w0 * inv_std[None, :, None]] + [w.detach() for w in model.weights[1:]]
            biases = [b0 - ((model.input_mean * inv_std) @ w0).unsqueeze(1)] + [b.detach() for b in model.biases[1:]]
            clip = model.config.input_clip
            self._input_low = model.input_mean - clip * model.input_std
            self._input_high = model.input_mean + clip * model.input_std
        self._folded = {"float32": _FoldedWeights(weights, biases, None)}
        if "bfloat16" in (matmul_dtype, resolve_matmul_dtype(device) if self._auto else None):
            self._folded["bfloat16"] = _FoldedWeights(weights, biases, torch.bfloat16)
        self._act = model._act

    # -------------------------------------------------------------- reference step
    def step(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """One step of the batch with the generic transforms: ``x (K, 14)``, ``u (K, 2)`` -> ``(K, 14)``."""
        robot, obj = x[:, ROBOT], x[:, OBJECT]
        means, variances = self.model.shared_forward(model_input(robot, obj, u), per_member=self.per_member)
        delta, var = ensemble_moments(means, variances)
        next_obj = apply_object_delta(obj, delta)
        next_robot = unicycle_velocity_step(robot, u, self.dt)
        return torch.cat([next_robot, next_obj, (var[:, 0] + var[:, 1]).unsqueeze(-1), obj[:, 0:2]], dim=-1)

    # -------------------------------------------------------------- fast rollout
    def weights_for(self, batch: int) -> _FoldedWeights:
        """The folded weights the rollout of ``batch`` samples uses (by ``matmul_dtype``)."""
        if self._auto and batch < BF16_MIN_BATCH:
            return self._folded["float32"]
        return self._folded[self.matmul_dtype]

    def _raw_forward(self, z: torch.Tensor, folded: _FoldedWeights) -> torch.Tensor:
        """Input ``(K, 12)`` in physical units -> raw network output ``(M, K, 12)`` in ``z``'s dtype."""
        z = torch.maximum(torch.minimum(z, self._input_high), self._input_low)  # the model's input clip
        h = z if folded.dtype is None else z.to(folded.dtype)
        last = len(folded.weights) - 1
        if self.per_member:
            outs = []
            for m in range(self.model.members):
                hm = h
                for i in range(last + 1):
                    hm = torch.addmm(folded.member_biases[i][m], hm, folded.member_weights[i][m])
                    if i < last:
                        hm = self._act(hm)
                outs.append(hm)
            h = torch.stack(outs)
        else:
            h = h.unsqueeze(0).expand(self.model.members, -1, -1)
            for i in range(last + 1):
                h = torch.baddbmm(folded.biases[i], h, folded.weights[i])
                if i < last:
                    h = self._act(h)
        return h.to(z.dtype)

    def rollout(self, x0: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """``x0 (14,)``, ``actions (K, T, 2)`` -> states ``(K, T, 14)`` after each command."""
        k, horizon = actions.shape[0], actions.shape[1]
        model = self.model
        folded = self.weights_for(k)
        out = torch.empty((k, horizon, STATE_DIM), dtype=actions.dtype, device=actions.device)
        robots = unicycle_trajectory(x0[ROBOT], actions, self.dt)
        out[:, :, ROBOT] = robots
        # robot state at the start of each step: x0 for t = 0, then the previous step's result
        robot_before = torch.cat([x0[ROBOT].expand(k, 1, 5), robots[:, :-1]], dim=1)
        obj = x0[OBJECT].expand(k, 6)
        out_std, out_mean = model.output_std, model.output_mean
        for t in range(horizon):
            r = robot_before[:, t]
            u = actions[:, t]
            c, s = torch.cos(obj[:, 2]), torch.sin(obj[:, 2])
            rel = r[:, 2] - obj[:, 2]
            cr, sr = torch.cos(rel), torch.sin(rel)
            dx, dy = r[:, 0] - obj[:, 0], r[:, 1] - obj[:, 1]
            vx, vy = obj[:, 3], obj[:, 4]
            z = torch.stack([
                dx * c + dy * s, dy * c - dx * s, torch.atan2(sr, cr), r[:, 3] * cr, r[:, 3] * sr,
                r[:, 4] - obj[:, 5], vx * c + vy * s, vy * c - vx * s, obj[:, 5], u[:, 0] * cr, u[:, 0] * sr, u[:, 1],
            ], dim=-1)
            raw = self._raw_forward(z, folded)
            mean_n, logvar_n = model._split_bounded(raw)
            means = mean_n * out_std + out_mean  # (M, K, 6) in O
            delta = means.mean(dim=0)
            xy_means = means[..., 0:2]
            xy_var = (torch.exp(logvar_n[..., 0:2]) * out_std[0:2] ** 2 + xy_means**2).mean(dim=0) - delta[:, 0:2] ** 2
            wdx = delta[:, 0] * c - delta[:, 1] * s
            wdy = delta[:, 0] * s + delta[:, 1] * c
            wdvx = delta[:, 3] * c - delta[:, 4] * s
            wdvy = delta[:, 3] * s + delta[:, 4] * c
            theta = obj[:, 2] + delta[:, 2]
            theta = theta - (2.0 * math.pi) * torch.floor((theta + math.pi) / (2.0 * math.pi))
            nxt = torch.stack([obj[:, 0] + wdx, obj[:, 1] + wdy, theta, vx + wdvx, vy + wdvy, obj[:, 5] + delta[:, 5]],
                              dim=-1)
            out[:, t, 5:11] = nxt
            out[:, t, VARIANCE] = xy_var.clamp(min=0.0).sum(dim=-1)
            out[:, t, 12:14] = obj[:, 0:2]
            obj = nxt
        return out
