"""The comparison networks of Appendix A that are not ensembles of MLPs: an LSTM and a Mixture Density
Network. Both follow the same training and step protocols as :class:`~mobipush.models.ensemble.GaussianEnsemble`
(one "member"). The deterministic MLP, the deterministic ensemble and the single probabilistic MLP are
:class:`GaussianEnsemble` configurations (see :func:`mobipush.models.zoo.build`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn

from mobipush.errors import InputError
from mobipush.models.evaluation import rollout_windows


class _Normalised(nn.Module):
    """Input/target normalisation buffers and the one-member training protocol shared by both networks."""

    members = 1

    def __init__(self, in_dim: int, out_dim: int, input_clip: float = 5.0):
        super().__init__()
        self.register_buffer("input_mean", torch.zeros(in_dim))
        self.register_buffer("input_std", torch.ones(in_dim))
        self.register_buffer("output_mean", torch.zeros(out_dim))
        self.register_buffer("output_std", torch.ones(out_dim))
        self.input_clip = input_clip

    def fit_normalisation(self, data) -> None:
        x, y = torch.as_tensor(data.inputs, dtype=torch.float32), torch.as_tensor(data.targets, dtype=torch.float32)
        self.input_mean.copy_(x.mean(0))
        self.input_std.copy_(x.std(0).clamp(min=1e-8))
        self.output_mean.copy_(y.mean(0))
        self.output_std.copy_(y.std(0).clamp(min=1e-8))

    def _z(self, x: torch.Tensor) -> torch.Tensor:
        return ((x - self.input_mean) / self.input_std).clamp(-self.input_clip, self.input_clip)

    def _t(self, y: torch.Tensor) -> torch.Tensor:
        return (y - self.output_mean) / self.output_std

    def _normalised(self, data) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.as_tensor(data.inputs, dtype=torch.float32)
        return self._z(x), self._t(torch.as_tensor(data.targets, dtype=torch.float32))

    def member_state(self, m: int) -> dict[str, torch.Tensor]:
        return {k: v.detach().clone() for k, v in self.state_dict().items()}

    def load_member_state(self, m: int, state: dict[str, torch.Tensor]) -> None:
        self.load_state_dict(state)


# ----------------------------------------------------------------------------- MDN
@dataclass(frozen=True)
class MDNConfig:
    """Appendix A: three fully connected layers of 128 and a mixture of 35 Gaussians."""

    in_dim: int = 12
    out_dim: int = 6
    layers: int = 3
    width: int = 128
    components: int = 35

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (isinstance(value, int) and value >= 1):
                raise InputError(f"MDN {name}={value!r} must be a positive integer")

    def to_dict(self) -> dict:
        return asdict(self)


class MixtureDensityNetwork(_Normalised):
    """A mixture of diagonal Gaussians over the state change (Bishop 1994; Arruda et al.)."""

    kind = "mdn"
    probabilistic = True

    def __init__(self, config: MDNConfig | None = None):
        self.config = cfg = config or MDNConfig()
        super().__init__(cfg.in_dim, cfg.out_dim)
        layers: list[nn.Module] = []
        d = cfg.in_dim
        for _ in range(cfg.layers):
            layers += [nn.Linear(d, cfg.width), nn.ReLU()]
            d = cfg.width
        self.body = nn.Sequential(*layers)
        self.head = nn.Linear(d, cfg.components * (1 + 2 * cfg.out_dim))

    def _mixture(self, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Normalised input ``(B, in)`` -> log weights ``(B, C)``, means and log-variances ``(B, C, D)``."""
        c, d = self.config.components, self.config.out_dim
        out = self.head(self.body(z))
        log_pi = torch.log_softmax(out[:, :c], dim=-1)
        mean = out[:, c:c + c * d].reshape(-1, c, d)
        logvar = out[:, c + c * d:].reshape(-1, c, d).clamp(-12.0, 4.0)
        return log_pi, mean, logvar

    def _nll(self, z: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        log_pi, mean, logvar = self._mixture(z)
        log_n = -0.5 * (logvar + (t[:, None] - mean) ** 2 * torch.exp(-logvar) + math.log(2 * math.pi)).sum(-1)
        return -torch.logsumexp(log_pi + log_n, dim=-1).mean() / self.config.out_dim

    def batch_losses(self, data, batch_size: int, rng: np.random.Generator):
        z, t = self._normalised(data)
        order = rng.permutation(len(z))
        for start in range(0, len(z), batch_size):
            idx = order[start:start + batch_size]
            yield self._nll(z[idx], t[idx]).reshape(1)

    @torch.no_grad()
    def validation_losses(self, data) -> torch.Tensor:
        z, t = self._normalised(data)
        return self._nll(z, t).reshape(1)

    def initial_hidden(self, batch: int) -> None:
        return None

    @torch.no_grad()
    def rollout_step(self, inputs: torch.Tensor, hidden=None):
        """Mixture mean and total variance ``(B, 6)`` in physical units."""
        log_pi, mean, logvar = self._mixture(self._z(inputs))
        pi = torch.exp(log_pi)[..., None]
        mu = (pi * mean).sum(1)
        var = (pi * (torch.exp(logvar) + mean**2)).sum(1) - mu**2
        std = self.output_std
        return mu * std + self.output_mean, var.clamp(min=0) * std**2, None


# ----------------------------------------------------------------------------- LSTM
@dataclass(frozen=True)
class LSTMConfig:
    """Appendix A: four LSTM layers of 128 followed by a linear layer of 128; trained on windows."""

    in_dim: int = 12
    out_dim: int = 6
    layers: int = 4
    width: int = 128
    window: int = 10

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (isinstance(value, int) and value >= 1):
                raise InputError(f"LSTM {name}={value!r} must be a positive integer")

    def to_dict(self) -> dict:
        return asdict(self)


class LSTMDynamics(_Normalised):
    """A deterministic recurrent model: the hidden state carries the history of the push."""

    kind = "lstm"
    probabilistic = False

    def __init__(self, config: LSTMConfig | None = None):
        self.config = cfg = config or LSTMConfig()
        super().__init__(cfg.in_dim, cfg.out_dim)
        self.lstm = nn.LSTM(cfg.in_dim, cfg.width, num_layers=cfg.layers, batch_first=True)
        self.head = nn.Sequential(nn.Linear(cfg.width, cfg.width), nn.ReLU(), nn.Linear(cfg.width, cfg.out_dim))

    def windows(self, data) -> np.ndarray:
        """Start indices of the windows of ``window`` consecutive steps of one episode in ``data``."""
        return rollout_windows(data, self.config.window)

    def _loss(self, z: torch.Tensor, t: torch.Tensor, starts: np.ndarray) -> torch.Tensor:
        idx = torch.as_tensor(starts[:, None] + np.arange(self.config.window)[None, :])
        out, _ = self.lstm(z[idx])
        return ((self.head(out) - t[idx]) ** 2).mean()

    def batch_losses(self, data, batch_size: int, rng: np.random.Generator):
        z, t = self._normalised(data)
        starts = rng.permutation(self.windows(data))
        for b in range(0, len(starts), batch_size):
            yield self._loss(z, t, starts[b:b + batch_size]).reshape(1)

    @torch.no_grad()
    def validation_losses(self, data) -> torch.Tensor:
        z, t = self._normalised(data)
        return self._loss(z, t, self.windows(data)).reshape(1)

    def initial_hidden(self, batch: int):
        return None

    @torch.no_grad()
    def rollout_step(self, inputs: torch.Tensor, hidden=None):
        out, hidden = self.lstm(self._z(inputs)[:, None, :], hidden)
        mean = self.head(out[:, 0]) * self.output_std + self.output_mean
        return mean, None, hidden
