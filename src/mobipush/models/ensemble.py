"""A vectorised ensemble of probabilistic MLPs (thesis section 3.2.1, Figure 3.2).

Weights are stored as ``(members, in, out)`` tensors, so all M members run as one batched matmul per
layer; no Python loop over members. Each member outputs the mean and log-variance of a Gaussian over
the (normalised) state change; eq 3.4-3.5 combine them.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import NamedTuple

import numpy as np
import torch
from torch import nn

from mobipush.errors import InputError
from mobipush.geometry import apply_object_delta, object_delta_to_world
from mobipush.models.interface import LayerStack, LayerWorkspace, model_input

_ACTIVATIONS = {"relu": nn.functional.relu, "tanh": torch.tanh, "sigmoid": torch.sigmoid, "silu": nn.functional.silu}
_IN_PLACE_ACTIVATIONS = {"relu": torch.relu_, "tanh": torch.tanh_, "sigmoid": torch.sigmoid_,
                         "silu": lambda t: nn.functional.silu(t, inplace=True)}
"""The same activations, overwriting their input (the same values bit for bit: one kernel, another output)."""
LOGVAR_BOUND_PENALTY = 0.01
"""Weight of the soft log-variance bound term (PETS uses 0.01)."""
DETERMINISTIC_LOGVAR = -30.0
"""Log-variance reported by deterministic members (variance ~1e-13: only their spread counts)."""


@dataclass(frozen=True)
class EnsembleConfig:
    """Architecture of a :class:`GaussianEnsemble` (Table 5.1 defaults).

    Args:
        in_dim: input size (12 for the object-frame pushing input of eq 3.9).
        out_dim: size of the predicted state change (6).
        members: M.
        layers: hidden layers.
        width: neurons per hidden layer.
        activation: ``relu``, ``tanh``, ``sigmoid`` or ``silu``.
        probabilistic: predict mean and variance (trained by NLL) or only the mean (trained by MSE).
        input_clip: normalised inputs are clamped to +-this many training standard deviations. Open-loop
            rollouts otherwise drift out of the data, where the network extrapolates wildly: without it
            1% of the 20-step test rollouts of the shipped model end kilometres away; with it the worst
            1% end within 2 cm.
    """

    in_dim: int = 12
    out_dim: int = 6
    members: int = 3
    layers: int = 4
    width: int = 128
    activation: str = "relu"
    probabilistic: bool = True
    input_clip: float = 5.0

    def __post_init__(self) -> None:
        for name in ("in_dim", "out_dim", "members", "layers", "width"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise InputError(f"ensemble {name}={value!r} must be a positive integer")
        if not (math.isfinite(self.input_clip) and self.input_clip > 0):
            raise InputError(f"ensemble input_clip={self.input_clip} must be positive")
        if self.activation not in _ACTIVATIONS:
            raise InputError(f"ensemble activation={self.activation!r}; choose one of {sorted(_ACTIVATIONS)}")

    def to_dict(self) -> dict:
        return asdict(self)


def flush_subnormals(t: torch.Tensor) -> torch.Tensor:
    """``t`` with its subnormal entries (nonzero, below the dtype's smallest normal magnitude) set to zero."""
    tiny = torch.finfo(t.dtype).tiny
    return torch.where(t.abs() < tiny, torch.zeros_like(t), t)


class GaussianEnsemble(nn.Module):
    """M probabilistic MLPs evaluated together.

    Inputs and outputs are normalised inside the module with stored statistics, so callers work in
    physical units. ``forward`` takes ``x (M, N, in)`` (each member its own batch) or ``x (N, in)``
    (one batch shared by all members) and returns mean and variance of shape ``(M, N, out)``.
    """

    def __init__(self, config: EnsembleConfig | None = None):
        super().__init__()
        self.config = cfg = config or EnsembleConfig()
        dims = [cfg.in_dim] + [cfg.width] * cfg.layers + [(2 if cfg.probabilistic else 1) * cfg.out_dim]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for d_in, d_out in zip(dims[:-1], dims[1:]):
            w = torch.empty(cfg.members, d_in, d_out)
            for m in range(cfg.members):  # independent initialisation per member
                nn.init.kaiming_uniform_(w[m].T, a=math.sqrt(5))
            bound = 1.0 / math.sqrt(d_in)
            self.weights.append(nn.Parameter(w))
            self.biases.append(nn.Parameter(torch.empty(cfg.members, 1, d_out).uniform_(-bound, bound)))
        # soft log-variance bounds, learned (PETS)
        self.max_logvar = nn.Parameter(torch.full((cfg.members, 1, cfg.out_dim), 0.5))
        self.min_logvar = nn.Parameter(torch.full((cfg.members, 1, cfg.out_dim), -10.0))
        self.register_buffer("input_mean", torch.zeros(cfg.in_dim))
        self.register_buffer("input_std", torch.ones(cfg.in_dim))
        self.register_buffer("output_mean", torch.zeros(cfg.out_dim))
        self.register_buffer("output_std", torch.ones(cfg.out_dim))
        self.activation = _ACTIVATIONS[cfg.activation]
        self._activation_ = _IN_PLACE_ACTIVATIONS[cfg.activation]

    @property
    def members(self) -> int:
        return self.config.members

    def set_normalisation(self, input_mean, input_std, output_mean, output_std) -> None:
        """Store the normalisation statistics (physical units)."""
        eps = 1e-8
        self.input_mean.copy_(torch.as_tensor(input_mean))
        self.input_std.copy_(torch.as_tensor(input_std).clamp(min=eps))
        self.output_mean.copy_(torch.as_tensor(output_mean))
        self.output_std.copy_(torch.as_tensor(output_std).clamp(min=eps))

    def normalised_forward(self, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Normalised input ``(M, N, in)`` or ``(N, in)`` -> normalised mean and log-variance ``(M, N, out)``."""
        z = z.clamp(-self.config.input_clip, self.config.input_clip)
        return self.split_output(self.forward_layers(z, self.layers(), per_member=False))

    # ---------------------------------------------------------------- the fast path (FusedEnsemble)
    def layers(self) -> LayerStack:
        """The live layers (trainable parameters), on normalised inputs."""
        return LayerStack(list(self.weights), list(self.biases))

    @torch.no_grad()
    def folded_layers(self, dtype: torch.dtype | None = None) -> LayerStack:
        """Detached layers that take inputs in physical units (:meth:`LayerStack.take`), cast to ``dtype``
        (default: the model's own). In float32 and float64 the input normalisation is folded into the first
        layer. In a low-precision dtype (bfloat16, float16) it is not: the folded bias cancels large products,
        which bfloat16's 8 significant bits do not survive (over random inputs in the training clip the step's
        x-y change was 2.3 mm off float32's, of 21 mm, against 0.04 mm with the inputs normalised first), so the
        stack keeps the normalisation and applies it in float32 before its first layer.

        Subnormal weights (below float32's smallest normal number, 1.2e-38; training leaves a few hundred in a
        3 x 4 x 128 ensemble) are set to zero: their products are lost in any sum of normal numbers, so the
        outputs do not change, but x86 CPUs take a slow path for them, which made the shipped model's rollout
        about 2x slower than a fresh ensemble's."""
        w0, b0 = self.weights[0], self.biases[0]  # (M, in, h), (M, 1, h)
        inv_std = 1.0 / self.input_std
        cast = (lambda t: t.to(dtype)) if dtype is not None else (lambda t: t)
        if dtype is not None and torch.finfo(dtype).bits < 32:
            return LayerStack([cast(flush_subnormals(w.detach())).contiguous() for w in self.weights],
                              [cast(flush_subnormals(b.detach())).contiguous() for b in self.biases],
                              input_shift=self.input_mean.detach(), input_scale=inv_std.detach())
        weights = [w0 * inv_std[None, :, None]] + [w.detach() for w in self.weights[1:]]
        biases = [b0 - ((self.input_mean * inv_std) @ w0).unsqueeze(1)] + [b.detach() for b in self.biases[1:]]
        return LayerStack([cast(flush_subnormals(w)).contiguous() for w in weights],
                          [cast(flush_subnormals(b)).contiguous() for b in biases])

    def input_bounds(self) -> tuple[torch.Tensor, torch.Tensor]:
        """``(low, high)`` ``(in,)``: the input clip of ``config.input_clip`` training stds, in physical units."""
        clip = self.config.input_clip
        return self.input_mean - clip * self.input_std, self.input_mean + clip * self.input_std

    def forward_layers(self, h: torch.Tensor, layers: LayerStack, per_member: bool,
                       workspace: LayerWorkspace | None = None) -> torch.Tensor:
        """The one forward pass of the ensemble: ``h`` through ``layers`` -> raw output ``(M, N, 2 out)``.

        ``h (N, in)`` is shared by all members, ``h (M, N, in)`` gives each its own batch. With
        ``per_member`` each member runs as its own ``addmm``: on the CPU about 1.25x
        faster than one ``baddbmm`` (3 x 4 x 128 at N = 1024: 200 vs 160 GFLOP/s), because MKL's batched
        GEMM on small matrices is less tuned; on CUDA one ``baddbmm`` per layer is faster. With a
        ``workspace`` (``layers.workspace(N)``, per-member form) the same matmuls write into its buffers and the
        activations work in place: the same values bit for bit, with no allocation; the result is
        ``workspace.output``, overwritten by the next such call.
        """
        last = len(layers.weights) - 1
        if per_member and h.dim() == 2 and workspace is not None:
            for m in range(self.members):
                hm = h
                for i in range(last):
                    hm = torch.addmm(layers.member_biases[i][m], hm, layers.member_weights[i][m],
                                     out=workspace.hidden[i])
                    self._activation_(hm)
                torch.addmm(layers.member_biases[last][m], hm, layers.member_weights[last][m],
                            out=workspace.output[m])
            return workspace.output
        if per_member:
            outs = []
            for m in range(self.members):
                hm = h if h.dim() == 2 else h[m]
                for i in range(last + 1):
                    hm = torch.addmm(layers.member_biases[i][m], hm, layers.member_weights[i][m])
                    if i < last:
                        hm = self.activation(hm)
                outs.append(hm)
            return torch.stack(outs)
        if h.dim() == 2:
            h = h.unsqueeze(0).expand(self.members, -1, -1)
        for i in range(last + 1):
            h = torch.baddbmm(layers.biases[i], h, layers.weights[i])
            if i < last:
                h = self.activation(h)
        return h

    def split_output(self, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Raw output ``(M, N, 2 out)`` -> mean and soft-bounded log-variance ``(M, N, out)``."""
        out_dim = self.config.out_dim
        mean = h[..., :out_dim]
        if not self.config.probabilistic:
            return mean, torch.full_like(mean, DETERMINISTIC_LOGVAR)
        logvar = h[..., out_dim:]
        logvar = self.max_logvar - nn.functional.softplus(self.max_logvar - logvar)
        logvar = self.min_logvar + nn.functional.softplus(logvar - self.min_logvar)
        return mean, logvar

    def _to_physical(self, mean: torch.Tensor, logvar: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        std = self.output_std
        return mean * std + self.output_mean, torch.exp(logvar) * std**2

    def shared_forward(self, x: torch.Tensor, per_member: bool | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Inference: one batch ``x (N, in)`` in physical units shared by all members -> mean, variance
        ``(M, N, out)`` in physical units. ``per_member=None`` picks the faster form for the device
        (see :meth:`forward_layers`)."""
        if per_member is None:
            per_member = x.device.type == "cpu"
        z = ((x - self.input_mean) / self.input_std).clamp(-self.config.input_clip, self.config.input_clip)
        return self._to_physical(*self.split_output(self.forward_layers(z, self.layers(), per_member)))

    @torch.no_grad()
    def predict(self, robot: torch.Tensor, obj: torch.Tensor, command: torch.Tensor) -> Prediction:
        """Predict the object's next state from robot ``(..., 5)``, object ``(..., 6)``, command ``(..., 2)``.

        Batched over any leading dimensions, on the model's device; inputs may be numpy arrays.
        """
        dev, dt = self.input_mean.device, self.input_mean.dtype
        robot, obj, command = (torch.as_tensor(a, dtype=dt, device=dev) for a in (robot, obj, command))
        lead = obj.shape[:-1]
        x = model_input(robot, obj, command).reshape(-1, self.config.in_dim)
        means, variances = self.shared_forward(x)
        mu, var = ensemble_moments(means, variances)
        aleatoric = variances.mean(dim=0)
        epistemic = (var - aleatoric).clamp(min=0.0)
        theta = obj.reshape(-1, 6)[:, 2]
        world = [object_delta_to_world(mu, theta)] + [rotate_variance(v, theta) for v in (var, aleatoric, epistemic)]
        world = [w.reshape(*lead, 6) for w in world]
        return Prediction(apply_object_delta(obj, mu.reshape(*lead, 6)), *world)

    def member_loss(self, z: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """Training loss per member ``(M,)`` for normalised inputs ``(M, B, in)`` and targets ``(M, B, out)``:
        mean Gaussian NLL plus the soft log-variance bound penalty, or the MSE for deterministic members."""
        mean, logvar = self.normalised_forward(z)
        if not self.config.probabilistic:
            return ((mean - target) ** 2).mean(dim=(1, 2))
        nll = gaussian_nll(mean, logvar, target).mean(dim=(1, 2))
        bound = (self.max_logvar - self.min_logvar).sum(dim=(1, 2))
        return nll + LOGVAR_BOUND_PENALTY * bound

    # ---------------------------------------------------------------- step protocol (evaluation)
    kind = "ensemble"

    @property
    def probabilistic(self) -> bool:
        return self.config.probabilistic

    def initial_hidden(self, batch: int) -> None:
        return None

    @torch.no_grad()
    def rollout_step(self, inputs: torch.Tensor, hidden=None) -> tuple[torch.Tensor, torch.Tensor | None, None]:
        """Object-frame change mean and variance ``(B, 6)`` for inputs ``(B, 12)`` (eq 3.4-3.5)."""
        mu, var = ensemble_moments(*self.shared_forward(inputs))
        return mu, var if (self.probabilistic or self.members > 1) else None, None

    # ---------------------------------------------------------------- training protocol

    def fit_normalisation(self, data) -> None:
        """Set the normalisation statistics from training :class:`~mobipush.models.features.Transitions`."""
        x, y = torch.as_tensor(data.inputs, dtype=torch.float32), torch.as_tensor(data.targets, dtype=torch.float32)
        self.set_normalisation(x.mean(0), x.std(0), y.mean(0), y.std(0))

    def _normalise(self, inputs, targets) -> tuple[torch.Tensor, torch.Tensor]:
        dev = self.input_mean.device
        x = torch.as_tensor(inputs, dtype=torch.float32, device=dev)
        y = torch.as_tensor(targets, dtype=torch.float32, device=dev)
        return (x - self.input_mean) / self.input_std, (y - self.output_mean) / self.output_std

    def batch_losses(self, data, batch_size: int, rng: np.random.Generator):
        """Yield per-member losses ``(M,)`` over one epoch; each member draws its own bootstrap sample."""
        z, t = self._normalise(data.inputs, data.targets)
        n = len(z)
        order = torch.as_tensor(rng.integers(0, n, size=(self.members, n)), device=z.device)
        for start in range(0, n, batch_size):
            idx = order[:, start:start + batch_size]
            yield self.member_loss(z[idx], t[idx])

    @torch.no_grad()
    def validation_losses(self, data) -> torch.Tensor:
        """Per-member validation NLL (or MSE), without the bound penalty: ``(M,)``."""
        z, t = self._normalise(data.inputs, data.targets)
        mean, logvar = self.normalised_forward(z)
        if not self.config.probabilistic:
            return ((mean - t) ** 2).mean(dim=(1, 2))
        return gaussian_nll(mean, logvar, t).mean(dim=(1, 2))

    def member_state(self, m: int) -> dict[str, torch.Tensor]:
        return {k: v[m].detach().clone() for k, v in self.named_parameters()}

    def load_member_state(self, m: int, state: dict[str, torch.Tensor]) -> None:
        with torch.no_grad():
            for k, v in self.named_parameters():
                v[m].copy_(state[k])

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Physical input -> per-member mean and variance in physical units, ``(M, N, out)`` each."""
        z = (x - self.input_mean) / self.input_std
        return self._to_physical(*self.normalised_forward(z))


@torch.no_grad()
def sub_ensemble(model: GaussianEnsemble, members: int) -> GaussianEnsemble:
    """The ensemble of ``model``'s first ``members`` members (their weights, bounds and the shared normalisation
    copied): an ensemble-size ablation without retraining, each member as it was trained.

    Raises:
        InputError: ``members`` is not in ``1 .. model.members``.
    """
    if not (isinstance(members, int) and 1 <= members <= model.members):
        raise InputError(f"members={members!r} must be an integer in 1..{model.members} (the model has {model.members})")
    small = GaussianEnsemble(replace(model.config, members=members)).to(model.output_mean.device)
    state = {name: (value[:members] if value.dim() >= 1 and value.shape[0] == model.members
                    and not name.endswith(("_mean", "_std")) else value)
             for name, value in model.state_dict().items()}
    small.load_state_dict(state)
    small.metadata = {**getattr(model, "metadata", {}), "members_of": model.members, "members": members}
    for parameter in small.parameters():
        parameter.requires_grad_(False)
    return small.eval()


def gaussian_nll(mean: torch.Tensor, logvar: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Eq 3.3 per element, halved and with its constant, i.e. ``-log N(target; mean, exp(logvar))``.

    ``0.5 * (log sigma^2 + (y - mu)^2 / sigma^2 + log 2 pi)``. (Eq 3.3 writes ``mu^2``; the residual is
    ``y - mu``.)
    """
    return 0.5 * (logvar + (target - mean) ** 2 * torch.exp(-logvar) + math.log(2.0 * math.pi))


def ensemble_moments(means: torch.Tensor, variances: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Eq 3.4-3.5: ensemble mean and total variance over the member axis 0.

    ``means, variances (M, ..., D)`` -> ``mu_hat, sigma2_hat (..., D)``, where
    ``sigma2_hat = mean(sigma_m^2 + mu_m^2) - mu_hat^2`` (aleatoric + epistemic).
    """
    mu = means.mean(dim=0)
    var = (variances + means**2).mean(dim=0) - mu**2
    return mu, var.clamp(min=0.0)


class Prediction(NamedTuple):
    """One-step prediction in the world frame, each ``(..., 6)``: the change of ``[x, y, theta, vx, vy, omega]``.

    ``variance = aleatoric + epistemic`` (eq 3.5): the members' mean variance and the variance of their means.
    """

    next_object: torch.Tensor
    mean: torch.Tensor
    variance: torch.Tensor
    aleatoric: torch.Tensor
    epistemic: torch.Tensor


def rotate_variance(var_o: torch.Tensor, theta: torch.Tensor) -> torch.Tensor:
    """Diagonal variances ``(..., 6)`` of an object-frame change into W (the x-y pairs rotate)."""
    c2, s2 = torch.cos(theta) ** 2, torch.sin(theta) ** 2
    out = var_o.clone()
    for i, j in ((0, 1), (3, 4)):
        out[..., i] = c2 * var_o[..., i] + s2 * var_o[..., j]
        out[..., j] = s2 * var_o[..., i] + c2 * var_o[..., j]
    return out
