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

from mobipush.core.state import CONTROL_PERIOD
from mobipush.errors import InputError
from mobipush.geometry import apply_object_delta
from mobipush.models.ensemble import ensemble_moments
from mobipush.models.interface import FusedEnsemble, LayerStack, StepDynamics, model_device, model_input
from mobipush.robot import unicycle_trajectory, unicycle_velocity_step

STATE_DIM = 14
ROBOT = slice(0, 5)
OBJECT = slice(5, 11)
VARIANCE = 11
PREVIOUS_XY = slice(12, 14)
BF16_MIN_BATCH = 512
PROPAGATIONS = ("mean", "members", "moments")
"""How a rollout propagates the ensemble (:class:`PushRollout`)."""
MOMENT_NOISE_SEED = 0
"""Seed of the standard normal draws of ``moments`` propagation (fixed: common random numbers)."""
MOMENT_NOISE_BLOCK = 256


def rollout_state(robot: np.ndarray, obj: np.ndarray) -> np.ndarray:
    """The ``(14,)`` rollout state of a robot ``(5,)`` and object ``(6,)`` state."""
    return np.concatenate([robot, obj, [0.0], obj[0:2]])


def resolve_matmul_dtype(device: torch.device) -> str:
    """``"bfloat16"`` on CPUs with fast bf16 matmuls (oneDNN reports support), else ``"float32"``."""
    if device.type == "cpu" and torch.ops.mkldnn._is_mkldnn_bf16_supported():
        return "bfloat16"
    return "float32"


class PushRollout:
    """Rolls out K command sequences with the unicycle robot and a learned object model.

    Args:
        model: any :class:`~mobipush.models.interface.StepDynamics`; a
            :class:`~mobipush.models.interface.FusedEnsemble` (the probabilistic ensemble) takes the fast
            path, whose ensemble-mean object and variance are those of eq 3.4-3.5. Weights are read once,
            at construction.
        dt: control period [s].
        per_member: run the ensemble as one matmul per member (faster on CPU) or one batched matmul
            (faster on GPU); ``None`` picks by the model's device.
        matmul_dtype: dtype of the fused path's matmuls: ``"float32"``, ``"bfloat16"`` (about 1.4x faster
            on CPUs with AMX or AVX512-BF16; the state itself stays in float32) or ``"auto"``: bfloat16 on
            such CPUs for batches of at least ``BF16_MIN_BATCH`` samples (below it the casts cost more than
            the faster matmuls save), float32 elsewhere.
        propagation: how an ensemble's prediction moves the object along a rollout: ``mean`` (the ensemble
            mean, eq 4.2, as the thesis does) or ``members`` (PETS's trajectory sampling: sample ``k`` of a
            rollout follows member ``k mod M`` all the way, so the samples spread as the members disagree) or
            ``moments`` (PETS's moment matching with one particle per sample: each step draws the object change
            from the Gaussian with the mixture's mean and variance, eq 3.4-3.5, all six dimensions, aleatoric and
            epistemic). The draws are common random numbers: standard normal ``(K, T, 6)`` drawn once from
            :data:`MOMENT_NOISE_SEED`, the same at every MPPI iteration, so plans differ only by their commands
            and a seeded episode stays reproducible. Every way, the state carries the ensemble's x-y variance
            for the cost (eq 4.10).

    Raises:
        InputError: the model is not a StepDynamics (it names the model's type), or ``members`` propagation
            for a model that is not an ensemble.
    """

    def __init__(self, model: StepDynamics, dt: float = CONTROL_PERIOD, per_member: bool | None = None,
                 matmul_dtype: str = "auto", propagation: str = "mean"):
        if matmul_dtype not in ("auto", "float32", "bfloat16"):
            raise InputError(f"matmul_dtype={matmul_dtype!r} must be 'auto', 'float32' or 'bfloat16'")
        if not isinstance(model, StepDynamics):
            raise InputError(f"a {type(model).__name__} cannot drive the MPPI rollout: it has no "
                             "rollout_step(inputs, hidden) / initial_hidden(batch) (mobipush.models.interface)")
        if propagation not in PROPAGATIONS:
            raise InputError(f"propagation={propagation!r}: choose one of {', '.join(PROPAGATIONS)}")
        if propagation != "mean" and not isinstance(model, FusedEnsemble):
            raise InputError(f"propagation={propagation!r} needs an ensemble; a {type(model).__name__} has no members")
        self.model = model
        self.propagation = propagation
        self.dt = dt
        self.device = model_device(model)
        self.fused = isinstance(model, FusedEnsemble)
        self._auto = matmul_dtype == "auto"
        if self._auto:
            matmul_dtype = resolve_matmul_dtype(self.device) if self.fused else "float32"
        self.matmul_dtype = matmul_dtype
        self.per_member = self.device.type == "cpu" if per_member is None else per_member
        self._layers: dict[str, LayerStack] = {}
        self._moment_noise: torch.Tensor | None = None
        if self.fused:
            self._input_low, self._input_high = (t.detach() for t in model.input_bounds())
            self._out_std, self._out_mean = model.output_std.detach(), model.output_mean.detach()
            self._layers["float32"] = model.folded_layers(None)
            if "bfloat16" in (matmul_dtype, resolve_matmul_dtype(self.device) if self._auto else None):
                self._layers["bfloat16"] = model.folded_layers(torch.bfloat16)

    # -------------------------------------------------------------- reference step
    def step(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """One step of the batch with the generic transforms: ``x (K, 14)``, ``u (K, 2)`` -> ``(K, 14)``
        (feed-forward models only)."""
        robot, obj = x[:, ROBOT], x[:, OBJECT]
        z = model_input(robot, obj, u)
        if self.fused:
            means, variances = self.model.shared_forward(z, per_member=self.per_member)
            delta, var = ensemble_moments(means, variances)
        else:
            delta, var, _ = self.model.rollout_step(z, None)
            var = torch.zeros_like(delta) if var is None else var
        next_obj = apply_object_delta(obj, delta)
        next_robot = unicycle_velocity_step(robot, u, self.dt)
        return torch.cat([next_robot, next_obj, (var[:, 0] + var[:, 1]).unsqueeze(-1), obj[:, 0:2]], dim=-1)

    # -------------------------------------------------------------- fast rollout
    def weights_for(self, batch: int) -> LayerStack:
        """The folded layers the rollout of ``batch`` samples uses (by ``matmul_dtype``)."""
        if self._auto and batch < BF16_MIN_BATCH:
            return self._layers["float32"]
        return self._layers[self.matmul_dtype]

    def moment_noise(self, samples: int, horizon: int, device: torch.device, dtype: torch.dtype) -> torch.Tensor:
        """The standard normal draws ``(samples, horizon, 6)`` of ``moments`` propagation, made once and kept.
        Drawn in blocks of :data:`MOMENT_NOISE_BLOCK` samples, block ``b`` from seed ``MOMENT_NOISE_SEED + b``,
        so sample ``i``'s draws depend only on ``i`` and the horizon, not on how many samples there are."""
        noise = self._moment_noise
        if noise is None or noise.shape[0] < samples or noise.shape[1] != horizon:
            blocks = -(-samples // MOMENT_NOISE_BLOCK)
            noise = torch.cat([torch.randn((MOMENT_NOISE_BLOCK, horizon, 6),
                                           generator=torch.Generator().manual_seed(MOMENT_NOISE_SEED + b))
                               for b in range(blocks)])
            self._moment_noise = noise
        return noise[:samples].to(device=device, dtype=dtype)

    def _object_step(self, z: torch.Tensor, layers: LayerStack | None, hidden,
                     members: tuple[torch.Tensor, torch.Tensor] | None = None, noise: torch.Tensor | None = None):
        """Eq 3.9 inputs ``(K, 12)`` -> object-frame change ``(K, 6)`` (the ensemble mean; with ``members``, the
        index pair ``(member (K,), sample (K,))``, each sample's member's mean; with ``noise (K, 6)`` the mean plus
        the mixture's standard deviation times it), summed x-y variance ``(K,)``, hidden."""
        model = self.model
        if layers is None:
            mean, var, hidden = model.rollout_step(z, hidden)
            xy_var = torch.zeros_like(mean[:, 0]) if var is None else var[:, 0] + var[:, 1]
            return mean, xy_var, hidden
        z = torch.maximum(torch.minimum(z, self._input_high), self._input_low)  # the model's input clip
        h = z if layers.dtype == z.dtype else z.to(layers.dtype)
        raw = model.forward_layers(h, layers, self.per_member).to(z.dtype)
        mean_n, logvar_n = model.split_output(raw)
        out_std, out_mean = self._out_std, self._out_mean
        means = mean_n * out_std + out_mean  # (M, K, 6) in O
        delta = means.mean(dim=0)
        xy_means = means[..., 0:2]
        xy_var = (torch.exp(logvar_n[..., 0:2]) * out_std[0:2] ** 2 + xy_means**2).mean(dim=0) - delta[:, 0:2] ** 2
        if members is not None:  # (members (K,), sample index (K,)) of "members" propagation
            delta = means[members]
        if noise is not None:  # eq 3.5 for all six dimensions
            variance = (torch.exp(logvar_n) * out_std**2 + means**2).mean(dim=0) - delta**2
            delta = delta + variance.clamp(min=0.0).sqrt() * noise
        return delta, xy_var.clamp(min=0.0).sum(dim=-1), hidden

    def rollout(self, x0: torch.Tensor, actions: torch.Tensor, precision_batch: int | None = None,
                episode_samples: int | None = None) -> torch.Tensor:
        """``x0 (14,)`` (or one start per sequence, ``(K, 14)``), ``actions (K, T, 2)`` -> states ``(K, T, 14)``
        after each command.

        ``precision_batch``: pick the matmul dtype as for a rollout of this many samples (a batch of several
        episodes' samples computes each as its own rollout of K would); ``episode_samples``: the samples of one
        episode in such a batch (consecutive blocks), so ``members`` propagation assigns members as alone."""
        k, horizon = actions.shape[0], actions.shape[1]
        layers = self.weights_for(precision_batch or k) if self.fused else None
        hidden = None if self.fused else self.model.initial_hidden(k)
        out = torch.empty((k, horizon, STATE_DIM), dtype=actions.dtype, device=actions.device)
        starts = x0.reshape(-1, STATE_DIM)
        robots = unicycle_trajectory(starts[0, ROBOT] if x0.dim() == 1 else starts[:, ROBOT], actions, self.dt)
        out[:, :, ROBOT] = robots
        # robot state at the start of each step: x0 for t = 0, then the previous step's result
        robot_before = torch.cat([starts[:, ROBOT].unsqueeze(1).expand(k, 1, 5), robots[:, :-1]], dim=1)
        obj = starts[:, OBJECT].expand(k, 6)
        members = noise = None
        if self.propagation != "mean":
            per_episode = torch.arange(k, device=actions.device) % (episode_samples or k)
            if self.propagation == "members":  # sample i of each episode's K follows member i mod M
                members = (per_episode % self.model.members, torch.arange(k, device=actions.device))
            else:  # moments: sample i of each episode's K takes draws i
                noise = self.moment_noise(episode_samples or k, horizon, actions.device, actions.dtype)[per_episode]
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
            delta, xy_var, hidden = self._object_step(z, layers, hidden, members,
                                                      None if noise is None else noise[:, t])
            wdx = delta[:, 0] * c - delta[:, 1] * s
            wdy = delta[:, 0] * s + delta[:, 1] * c
            wdvx = delta[:, 3] * c - delta[:, 4] * s
            wdvy = delta[:, 3] * s + delta[:, 4] * c
            theta = obj[:, 2] + delta[:, 2]
            theta = theta - (2.0 * math.pi) * torch.floor((theta + math.pi) / (2.0 * math.pi))
            nxt = torch.stack([obj[:, 0] + wdx, obj[:, 1] + wdy, theta, vx + wdvx, vy + wdvy, obj[:, 5] + delta[:, 5]],
                              dim=-1)
            out[:, t, 5:11] = nxt
            out[:, t, VARIANCE] = xy_var
            out[:, t, 12:14] = obj[:, 0:2]
            obj = nxt
        return out
