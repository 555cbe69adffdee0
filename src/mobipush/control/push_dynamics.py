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
from types import SimpleNamespace

import numpy as np
import torch

from mobipush.control.precision import FLOAT32_BUDGET_SHARE, PrecisionChooser, cache_path, chooser_key, forward_timer
from mobipush.core.state import CONTROL_PERIOD
from mobipush.errors import InputError
from mobipush.geometry import apply_object_delta
from mobipush.models.ensemble import ensemble_moments
from mobipush.models.interface import FusedEnsemble, LayerStack, StepDynamics, model_device, model_input
from mobipush.spec.robot import unicycle_trajectory, unicycle_velocity_step

STATE_DIM = 14
ROBOT = slice(0, 5)
OBJECT = slice(5, 11)
VARIANCE = 11
PREVIOUS_XY = slice(12, 14)
PROPAGATIONS = ("mean", "members", "moments", "each-member")
"""How a rollout propagates the ensemble (:class:`PushRollout`)."""
ANGLE_COLUMNS = (2, 7)
"""Columns of the rollout state that are headings (the robot's, the object's): averaged on the circle."""


def member_mean(states: torch.Tensor, scenarios: int) -> torch.Tensor:
    """The mean over an ``each-member`` rollout's members: ``states (S K, T, 14)`` (rows ``s K + k``) ->
    ``(K, T, 14)``, headings averaged as angles (the direction of the mean of their unit vectors); ``states``
    itself when ``scenarios`` is 1."""
    if scenarios == 1:
        return states
    per = states.reshape(scenarios, -1, *states.shape[1:])
    mean = per.mean(dim=0)
    for column in ANGLE_COLUMNS:
        angle = per[..., column]
        mean[..., column] = torch.atan2(torch.sin(angle).mean(dim=0), torch.cos(angle).mean(dim=0))
    return mean
MOMENT_NOISE_SEED = 0
"""Seed of the standard normal draws of ``moments`` propagation (fixed: common random numbers)."""
MOMENT_NOISE_BLOCK = 256


def rollout_state(robot: np.ndarray, obj: np.ndarray) -> np.ndarray:
    """The ``(14,)`` rollout state of a robot ``(5,)`` and object ``(6,)`` state."""
    return np.concatenate([robot, obj, [0.0], obj[0:2]])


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
        matmul_dtype: dtype of the fused path's matmuls: ``"float32"``, ``"bfloat16"`` (about 1.5x faster
            on CPUs with AMX or AVX512-BF16 for large batches, 20x slower where it is emulated; the state itself
            stays in float32; warns with both times where it is slower) or ``"auto"``: bfloat16 only where it is
            native, a timing of this forward pass at the rollout's batch size shows it faster, and a float32
            rollout of that batch and horizon would not fit :data:`~mobipush.control.precision.FLOAT32_BUDGET_SHARE`
            of the period ``dt``; float32 elsewhere (:mod:`mobipush.control.precision`; timed once per machine and
            kept).
        propagation: how an ensemble's prediction moves the object along a rollout: ``mean`` (the ensemble
            mean, eq 4.2, as the thesis does) or ``members`` (PETS's trajectory sampling: sample ``k`` of a
            rollout follows member ``k mod M`` all the way, so the samples spread as the members disagree) or
            ``moments`` (PETS's moment matching with one particle per sample: each step draws the object change
            from the Gaussian with the mixture's mean and variance, eq 3.4-3.5, all six dimensions, aleatoric and
            epistemic). The draws are common random numbers: standard normal ``(K, T, 6)`` drawn once from
            :data:`MOMENT_NOISE_SEED`, the same at every MPPI iteration, so plans differ only by their commands
            and a seeded episode stays reproducible. Or ``each-member``: every sample is rolled out under each
            of the M members on its own, each member from its own states (``M K`` trajectories, rows ``m K + k``:
            sample ``k`` under member ``m``; :attr:`scenarios` is M), for a cost over the members (the MPPI's
            ``scenario_cost``: the worst member's, which does not reward a sample that one member overrates).
            Every way, the state carries the ensemble's x-y variance for the cost (eq 4.10); with ``each-member``
            it is the mixture variance (eq 3.5) of the members' own predictions of the step, the same in a
            sample's M rows.
        fused_loop: roll the ``mean`` propagation of an ensemble out with :meth:`_rollout_mean`, the hand-fused
            loop (kept buffers, several columns per kernel, fewer kernels and allocations); False runs the plain
            loop, which gives the same states bit for bit (tested) and serves the other propagations.

    Raises:
        InputError: the model is not a StepDynamics (it names the model's type), or ``members`` propagation
            for a model that is not an ensemble.
    """

    def __init__(self, model: StepDynamics, dt: float = CONTROL_PERIOD, per_member: bool | None = None,
                 matmul_dtype: str = "auto", propagation: str = "mean", fused_loop: bool = True):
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
        self.scenarios = model.members if propagation == "each-member" else 1
        """Trajectories per sample a :meth:`rollout` returns (M for ``each-member``, else 1)."""
        self.fused_loop = fused_loop
        self.dt = dt
        self.device = model_device(model)
        self.fused = isinstance(model, FusedEnsemble)
        self._auto = matmul_dtype == "auto" and self.fused
        self.matmul_dtype = "float32" if matmul_dtype == "auto" and not self.fused else matmul_dtype
        self.per_member = self.device.type == "cpu" if per_member is None else per_member
        self._layers: dict[str, LayerStack] = {}
        self._dtype_for: dict[tuple[int, int, int, bool], str] = {}
        self.last_dtype: str | None = None
        """The matmul dtype of the last :meth:`rollout` (None before the first, and for models without matmuls)."""
        self._moment_noise: torch.Tensor | None = None
        if self.fused:
            self._input_low, self._input_high = (t.detach() for t in model.input_bounds())
            self._out_std, self._out_mean = model.output_std.detach(), model.output_mean.detach()
            self._layers["float32"] = model.folded_layers(None)
            self._out_std_xy_squared = self._out_std[0:2] ** 2
            self.precision = PrecisionChooser(
                forward_timer(model, self.weights_for_dtype, self.per_member, self.device),
                lambda: chooser_key(self._layers["float32"], self.device), self.device, cache_path())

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
    def dtype_for(self, batch: int, horizon: int, within_period: bool = True) -> str:
        """The matmul dtype of a rollout of ``batch`` samples over ``horizon`` steps: ``matmul_dtype``, or with
        ``auto`` the measured choice (:meth:`PrecisionChooser.auto`, on the budget of
        :data:`~mobipush.control.precision.FLOAT32_BUDGET_SHARE` of the period, or with ``within_period`` False on
        speed alone); a forced bfloat16 slower than float32 warns once per size."""
        key = (batch, horizon, torch.get_num_threads(), within_period)  # a timing holds for one thread count
        dtype = self._dtype_for.get(key)
        if dtype is None:
            if self._auto:
                budget = FLOAT32_BUDGET_SHARE * 1e3 * self.dt if within_period else None
                dtype = self.precision.auto(batch, horizon, budget)
            else:
                dtype = self.matmul_dtype
                if dtype == "bfloat16":
                    self.precision.check_forced(batch)
            self._dtype_for[key] = dtype
        return dtype

    def weights_for(self, batch: int, horizon: int) -> LayerStack:
        """The folded layers the rollout of ``batch`` samples over ``horizon`` steps uses (:meth:`dtype_for`)."""
        return self.weights_for_dtype(self.dtype_for(batch, horizon))

    def weights_for_dtype(self, dtype: str) -> LayerStack:
        """The folded layers in ``dtype`` (``"float32"`` or ``"bfloat16"``), made on first use and kept."""
        if dtype not in self._layers:
            self._layers[dtype] = self.model.folded_layers(torch.bfloat16 if dtype == "bfloat16" else None)
        return self._layers[dtype]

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
        means, logvar_n = self._member_means(z, layers)
        out_std = self._out_std
        delta = means.mean(dim=0)
        xy_means = means[..., 0:2]
        xy_var = (torch.exp(logvar_n[..., 0:2]) * out_std[0:2] ** 2 + xy_means**2).mean(dim=0) - delta[:, 0:2] ** 2
        if members is not None:  # (members (K,), sample index (K,)) of "members" propagation
            delta = means[members]
        if noise is not None:  # eq 3.5 for all six dimensions
            variance = (torch.exp(logvar_n) * out_std**2 + means**2).mean(dim=0) - delta**2
            delta = delta + variance.clamp(min=0.0).sqrt() * noise
        return delta, xy_var.clamp(min=0.0).sum(dim=-1), hidden

    def _member_means(self, z: torch.Tensor, layers: LayerStack, own_rows: bool = False
                      ) -> tuple[torch.Tensor, torch.Tensor]:
        """Every member's object-frame change ``(M, N, 6)`` in physical units and its normalised log-variance, from
        inputs ``(N, 12)`` (clipped to the model's range) shared by the members, or with ``own_rows`` from
        ``(M N, 12)``, rows ``m N + n`` through member ``m`` alone."""
        z = torch.maximum(torch.minimum(z, self._input_high), self._input_low)  # the model's input clip
        h = layers.take(z)
        if own_rows:
            h = h.reshape(self.model.members, -1, z.shape[-1])
        raw = self.model.forward_layers(h, layers, self.per_member).to(z.dtype)
        mean_n, logvar_n = self.model.split_output(raw)
        return mean_n * self._out_std + self._out_mean, logvar_n

    def _member_steps(self, z: torch.Tensor, layers: LayerStack) -> tuple[torch.Tensor, torch.Tensor]:
        """``each-member``'s object step: inputs ``(M K, 12)``, rows ``m K + k`` through member ``m`` alone ->
        each row's object-frame change ``(M K, 6)`` and the summed x-y mixture variance (eq 3.5) of the M
        predictions for sample ``k``, ``(M K,)`` (repeated per member)."""
        m = self.scenarios
        means, logvar_n = self._member_means(z, layers, own_rows=True)  # each member at its own state
        xy_means = means[..., 0:2]
        xy_var = ((torch.exp(logvar_n[..., 0:2]) * self._out_std_xy_squared + xy_means**2).mean(dim=0)
                  - xy_means.mean(dim=0) ** 2)
        return means.reshape(-1, 6), xy_var.clamp(min=0.0).sum(dim=-1).repeat(m)

    def _robot_part(self, x0: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """What both rollout loops start from: the output ``(K, T, 14)`` with the robot's closed-form trajectory
        filled in, the starts ``(1 or K, 14)`` and the robot state before each step ``(K, T, 5)`` (x0's at t = 0)."""
        k, horizon = actions.shape[0], actions.shape[1]
        out = torch.empty((k, horizon, STATE_DIM), dtype=actions.dtype, device=actions.device)
        starts = x0.reshape(-1, STATE_DIM)
        robots = unicycle_trajectory(starts[0, ROBOT] if x0.dim() == 1 else starts[:, ROBOT], actions, self.dt)
        out[:, :, ROBOT] = robots
        before = torch.cat([starts[:, ROBOT].unsqueeze(1).expand(k, 1, 5), robots[:, :-1]], dim=1)
        return out, starts, before

    def rollout(self, x0: torch.Tensor, actions: torch.Tensor, precision_batch: int | None = None,
                episode_samples: int | None = None, fastest: bool = False) -> torch.Tensor:
        """``x0 (14,)`` (or one start per sequence, ``(K, 14)``), ``actions (K, T, 2)`` -> states ``(K, T, 14)``
        after each command (``(M K, T, 14)``, rows ``m K + k``, with ``each-member`` propagation).

        ``precision_batch``: pick the matmul dtype as for a rollout of this many samples (a batch of several
        episodes' samples computes each as its own rollout of K would); ``episode_samples``: the samples of one
        episode in such a batch (consecutive blocks), so ``members`` propagation assigns members as alone;
        ``fastest``: with ``auto``, the faster dtype whether or not float32 fits the period (a batch run's
        throughput, :class:`~mobipush.control.batched.BatchedPlanner`'s ``batch`` precision)."""
        k, horizon = actions.shape[0], actions.shape[1]
        layers = None
        if self.fused:
            self.last_dtype = self.dtype_for(precision_batch or k, horizon, within_period=not fastest)
            layers = self.weights_for_dtype(self.last_dtype)
        if self.fused and self.propagation == "mean" and self.fused_loop:
            return self._rollout_mean(x0, actions, layers)
        hidden = None if self.fused else self.model.initial_hidden(k)
        out, starts, robot_before = self._robot_part(x0, actions)
        obj = starts[:, OBJECT].expand(k, 6)
        members = noise = None
        if self.propagation == "each-member":  # the robot's rows once per member, each member's object its own
            m = self.scenarios
            out, robot_before, actions = out.repeat(m, 1, 1), robot_before.repeat(m, 1, 1), actions.repeat(m, 1, 1)
            obj = obj.repeat(m, 1)
        elif self.propagation != "mean":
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
            if self.scenarios > 1:
                delta, xy_var = self._member_steps(z, layers)
            else:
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

    def _scratch(self, k: int, dtype: torch.dtype, device: torch.device) -> SimpleNamespace:
        """The fused loop's scratch tensors for ``k`` samples and the views into them it uses, made once per size
        and kept (creating a view costs about as much as a small kernel)."""
        key = (k, dtype, device)
        kept = self.__dict__.setdefault("_scratch_by_size", {})
        if key not in kept:
            kept[key] = self._make_scratch(k, dtype, device)
        return kept[key]

    @torch.inference_mode(False)  # normal tensors: usable in and outside inference mode alike
    def _make_scratch(self, k: int, dtype: torch.dtype, device: torch.device) -> SimpleNamespace:
        empty = lambda *shape: torch.empty(shape, dtype=dtype, device=device)  # noqa: E731
        m = self.model.members
        b = SimpleNamespace(angles=empty(2, k), cos=empty(2, k), sin=empty(2, k), atan=empty(k), z=empty(k, 12),
                            offsets=empty(k, 2, 2), a=empty(k, 2), b=empty(k, 2), rotated=empty(k, 2, 2),
                            means=empty(m, k, 6), delta=empty(k, 6), exp=empty(m, k, 2), square=empty(m, k, 2),
                            xy_var=empty(k, 2), delta_xy2=empty(k, 2), theta=empty(k), wrap=empty(k))
        b.c, b.s = b.cos[0].unsqueeze(1), b.sin[0].unsqueeze(1)  # (K, 1) of the object's heading
        b.cos_rel, b.sin_rel = b.cos[1], b.sin[1]
        b.offset_xy, b.offset_v = b.offsets[:, 0], b.offsets[:, 1]  # (dx, dy), (vx, vy)
        b.firsts, b.seconds = b.offsets[:, :, 0], b.offsets[:, :, 1]  # (dx, vx), (dy, vy)
        b.z_cols = {i: b.z[:, i] for i in (2, 3, 4, 5, 8, 9, 10, 11)}
        b.z_06, b.z_17 = b.z[:, 0::6], b.z[:, 1::6]
        b.delta_03, b.delta_14 = b.delta[:, 0::3], b.delta[:, 1::3]
        b.delta_theta, b.delta_omega, b.delta_xy = b.delta[:, 2], b.delta[:, 5], b.delta[:, 0:2]
        b.means_xy = b.means[..., 0:2]
        b.exp_x, b.exp_y = b.exp[..., 0], b.exp[..., 1]
        b.rotated_x, b.rotated_y = b.rotated[:, 0], b.rotated[:, 1]
        return b

    @torch.no_grad()
    def _rollout_mean(self, x0: torch.Tensor, actions: torch.Tensor, layers: LayerStack) -> torch.Tensor:
        """:meth:`rollout` of an ensemble's mean (eq 4.2), hand-fused: the plain loop's arithmetic, value for value,
        in fewer kernels, on views made before the loop, into preallocated buffers (no gradients: planning only).

        What keeps it bit for bit: every product, sum and difference is the plain loop's (IEEE arithmetic does
        not depend on memory layout); sine, cosine and exp run through torch's vector-math path, which gathers
        strided inputs into a buffer and so gives the same values for any layout; ``atan2`` and ``softplus``,
        whose vector loops finish the last elements of a tensor with a scalar formula, get tensors of the plain
        loop's shape and layout; the reductions are the plain loop's, over the same shapes."""
        k, horizon = actions.shape[0], actions.shape[1]
        b = self._scratch(k, actions.dtype, actions.device)
        workspace = layers.workspace(k) if self.per_member else None  # the CPU's per-member form
        out, starts, before = self._robot_part(x0, actions)
        # per-step views, made in one call each: the robot before step t, the command, the object before and after
        r_xy, r_theta, r_v, r_omega = (before[:, :, 0:2].unbind(1), before[:, :, 2].unbind(1),
                                       before[:, :, 3].unbind(1), before[:, :, 4].unbind(1))
        u_v, u_omega = actions[:, :, 0].unbind(1), actions[:, :, 1].unbind(1)
        start = starts[:, OBJECT].expand(k, 6)
        o_xy, o_theta, o_v, o_omega = (out[:, :, 5:7].unbind(1), out[:, :, 7].unbind(1), out[:, :, 8:10].unbind(1),
                                       out[:, :, 10].unbind(1))
        o_03, o_14, variance = out[:, :, 5:9:3].unbind(1), out[:, :, 6:10:3].unbind(1), out[:, :, VARIANCE].unbind(1)
        obj_xy, obj_theta, obj_v, obj_omega = ((start[:, 0:2],) + o_xy[:-1], (start[:, 2],) + o_theta[:-1],
                                               (start[:, 3:5],) + o_v[:-1], (start[:, 5],) + o_omega[:-1])
        obj_03, obj_14 = (start[:, 0::3],) + o_03[:-1], (start[:, 1::3],) + o_14[:-1]  # (x, vx), (y, vy)
        low, high = self._input_low, self._input_high
        out_std, out_mean, std_xy2 = self._out_std, self._out_mean, self._out_std_xy_squared
        zc, c, s, a, b_ = b.z_cols, b.c, b.s, b.a, b.b
        two_pi = 2.0 * math.pi
        for t in range(horizon):
            # sine and cosine of the object's heading and of the robot's heading relative to it, two kernels
            b.angles[0].copy_(obj_theta[t])
            torch.sub(r_theta[t], obj_theta[t], out=b.angles[1])
            torch.cos(b.angles, out=b.cos)
            torch.sin(b.angles, out=b.sin)
            # eq 3.9 into z: the robot's offset and the object's velocity rotated into O, two columns a kernel
            torch.sub(r_xy[t], obj_xy[t], out=b.offset_xy)
            b.offset_v.copy_(obj_v[t])
            torch.mul(b.firsts, c, out=a)
            torch.mul(b.seconds, s, out=b_)
            torch.add(a, b_, out=b.z_06)  # dx c + dy s, vx c + vy s
            torch.mul(b.seconds, c, out=a)
            torch.mul(b.firsts, s, out=b_)
            torch.sub(a, b_, out=b.z_17)  # dy c - dx s, vy c - vx s
            torch.atan2(b.sin_rel, b.cos_rel, out=b.atan)
            zc[2].copy_(b.atan)
            torch.mul(r_v[t], b.cos_rel, out=zc[3])
            torch.mul(r_v[t], b.sin_rel, out=zc[4])
            torch.sub(r_omega[t], obj_omega[t], out=zc[5])
            zc[8].copy_(obj_omega[t])
            torch.mul(u_v[t], b.cos_rel, out=zc[9])
            torch.mul(u_v[t], b.sin_rel, out=zc[10])
            zc[11].copy_(u_omega[t])
            torch.clamp(b.z, low, high, out=b.z)  # the model's input clip
            h = layers.take(b.z)
            raw = self.model.forward_layers(h, layers, self.per_member, workspace).to(b.z.dtype)
            mean_n, logvar_n = self.model.split_output(raw)
            torch.mul(mean_n, out_std, out=b.means).add_(out_mean)  # (M, K, 6) in O
            torch.mean(b.means, dim=0, out=b.delta)
            # the ensemble's x-y variance (eq 3.5): E[var + mean^2] - E[mean]^2 over the members
            torch.exp(logvar_n[..., 0], out=b.exp_x)
            torch.exp(logvar_n[..., 1], out=b.exp_y)
            b.exp.mul_(std_xy2).add_(torch.pow(b.means_xy, 2, out=b.square))
            torch.mean(b.exp, dim=0, out=b.xy_var).sub_(torch.pow(b.delta_xy, 2, out=b.delta_xy2))
            torch.sum(b.xy_var.clamp_(min=0.0), dim=-1, out=variance[t])
            # the change back into W, two columns a kernel: (dx, dvx) and (dy, dvy)
            torch.mul(b.delta_03, c, out=a)
            torch.mul(b.delta_14, s, out=b_)
            torch.sub(a, b_, out=b.rotated_x)
            torch.mul(b.delta_03, s, out=a)
            torch.mul(b.delta_14, c, out=b_)
            torch.add(a, b_, out=b.rotated_y)
            torch.add(obj_03[t], b.rotated_x, out=o_03[t])  # x + dx, vx + dvx
            torch.add(obj_14[t], b.rotated_y, out=o_14[t])  # y + dy, vy + dvy
            theta = torch.add(obj_theta[t], b.delta_theta, out=b.theta)
            torch.add(theta, math.pi, out=b.wrap).div_(two_pi).floor_().mul_(two_pi)
            torch.sub(theta, b.wrap, out=o_theta[t])
            torch.add(obj_omega[t], b.delta_omega, out=o_omega[t])
        out[:, 0, PREVIOUS_XY] = starts[:, 5:7].expand(k, 2)
        out[:, 1:, PREVIOUS_XY] = out[:, :-1, 5:7]
        return out
