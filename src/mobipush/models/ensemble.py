"""A vectorised ensemble of probabilistic MLPs (thesis section 3.2.1, Figure 3.2).

Weights are stored as ``(members, in, out)`` tensors, so all M members run as one batched matmul per
layer; no Python loop over members. Each member outputs the mean and log-variance of a Gaussian over
the (normalised) state change; eq 3.4-3.5 combine them.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch import nn

from mobipush.errors import InputError

_ACTIVATIONS = {"relu": nn.functional.relu, "tanh": torch.tanh, "silu": nn.functional.silu}


@dataclass(frozen=True)
class EnsembleConfig:
    """Architecture of a :class:`GaussianEnsemble` (Table 5.1 defaults).

    Args:
        in_dim: input size (12 for the object-frame pushing input of eq 3.9).
        out_dim: size of the predicted state change (6).
        members: M.
        layers: hidden layers.
        width: neurons per hidden layer.
        activation: ``relu``, ``tanh`` or ``silu``.
    """

    in_dim: int = 12
    out_dim: int = 6
    members: int = 3
    layers: int = 4
    width: int = 128
    activation: str = "relu"

    def __post_init__(self) -> None:
        for name in ("in_dim", "out_dim", "members", "layers", "width"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise InputError(f"ensemble {name}={value!r} must be a positive integer")
        if self.activation not in _ACTIVATIONS:
            raise InputError(f"ensemble activation={self.activation!r}; choose one of {sorted(_ACTIVATIONS)}")

    def to_dict(self) -> dict:
        return asdict(self)


class GaussianEnsemble(nn.Module):
    """M probabilistic MLPs evaluated together.

    Inputs and outputs are normalised inside the module with stored statistics, so callers work in
    physical units. ``forward`` takes ``x (M, N, in)`` (each member its own batch) or ``x (N, in)``
    (one batch shared by all members) and returns mean and variance of shape ``(M, N, out)``.
    """

    def __init__(self, config: EnsembleConfig | None = None):
        super().__init__()
        self.config = cfg = config or EnsembleConfig()
        dims = [cfg.in_dim] + [cfg.width] * cfg.layers + [2 * cfg.out_dim]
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
        self.max_logvar = nn.Parameter(torch.full((1, 1, cfg.out_dim), 0.5))
        self.min_logvar = nn.Parameter(torch.full((1, 1, cfg.out_dim), -10.0))
        self.register_buffer("input_mean", torch.zeros(cfg.in_dim))
        self.register_buffer("input_std", torch.ones(cfg.in_dim))
        self.register_buffer("output_mean", torch.zeros(cfg.out_dim))
        self.register_buffer("output_std", torch.ones(cfg.out_dim))
        self._act = _ACTIVATIONS[cfg.activation]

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
        h = z if z.dim() == 3 else z.unsqueeze(0).expand(self.members, -1, -1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = torch.baddbmm(b, h, w)
            if i < last:
                h = self._act(h)
        return self._split_bounded(h)

    def _split_bounded(self, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Raw output ``(M, N, 2 out)`` -> mean and soft-bounded log-variance ``(M, N, out)``."""
        out_dim = self.config.out_dim
        mean, logvar = h[..., :out_dim], h[..., out_dim:]
        logvar = self.max_logvar - nn.functional.softplus(self.max_logvar - logvar)
        logvar = self.min_logvar + nn.functional.softplus(logvar - self.min_logvar)
        return mean, logvar

    def _to_physical(self, mean: torch.Tensor, logvar: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        std = self.output_std
        return mean * std + self.output_mean, torch.exp(logvar) * std**2

    def shared_forward(self, x: torch.Tensor, per_member: bool | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Inference fast path: one batch ``x (N, in)`` shared by all members -> mean, variance ``(M, N, out)``.

        On the CPU a short loop of ``addmm`` per member is about 1.25x faster than ``baddbmm`` (measured
        with 3 x 4 x 128 at N = 1024: 200 vs 160 GFLOP/s), because MKL's batched GEMM on small matrices
        is less tuned; on CUDA one ``baddbmm`` per layer is faster. ``per_member=None`` picks by device.
        """
        if per_member is None:
            per_member = x.device.type == "cpu"
        if not per_member:
            return self.forward(x)
        z = (x - self.input_mean) / self.input_std
        last = len(self.weights) - 1
        outs = []
        for m in range(self.members):
            h = z
            for i, (w, b) in enumerate(zip(self.weights, self.biases)):
                h = torch.addmm(b[m, 0], h, w[m])
                if i < last:
                    h = self._act(h)
            outs.append(h)
        return self._to_physical(*self._split_bounded(torch.stack(outs)))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Physical input -> per-member mean and variance in physical units, ``(M, N, out)`` each."""
        z = (x - self.input_mean) / self.input_std
        return self._to_physical(*self.normalised_forward(z))


def ensemble_moments(means: torch.Tensor, variances: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Eq 3.4-3.5: ensemble mean and total variance over the member axis 0.

    ``means, variances (M, ..., D)`` -> ``mu_hat, sigma2_hat (..., D)``, where
    ``sigma2_hat = mean(sigma_m^2 + mu_m^2) - mu_hat^2`` (aleatoric + epistemic).
    """
    mu = means.mean(dim=0)
    var = (variances + means**2).mean(dim=0) - mu**2
    return mu, var.clamp(min=0.0)
