"""Training with early stopping on validation loss, keeping the best weights per member."""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
import torch

from mobipush.errors import InputError
from mobipush.models.features import Transitions


@dataclass(frozen=True)
class TrainConfig:
    """Optimiser settings (Table 5.1 defaults).

    Args:
        epochs: maximum epochs.
        batch_size: per member.
        lr: Adam learning rate.
        weight_decay: L2 on the weights.
        patience: stop after this many epochs without a validation improvement of any member.
        seed: fixes initialisation and batches.
        device: torch device.
    """

    epochs: int = 300
    batch_size: int = 64
    lr: float = 5e-4
    weight_decay: float = 1e-5
    patience: int = 30
    seed: int = 0
    device: str = "cpu"

    def __post_init__(self) -> None:
        for name in ("epochs", "batch_size", "patience"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise InputError(f"training {name}={getattr(self, name)!r} must be a positive integer")
        if not (math.isfinite(self.lr) and self.lr > 0):
            raise InputError(f"training lr={self.lr} must be positive")
        if not (math.isfinite(self.weight_decay) and self.weight_decay >= 0):
            raise InputError(f"training weight_decay={self.weight_decay} must be >= 0")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class TrainResult:
    """What training did: best validation loss per member, epochs run, wall time, whether interrupted."""

    best_validation: list[float]
    best_epoch: list[int]
    epochs: int
    seconds: float
    interrupted: bool
    history: list[float]


def fit(model, train: Transitions, validation: Transitions, config: TrainConfig | None = None,
        progress: Callable[[int, float], None] | None = None, keep_normalisation: bool = False) -> TrainResult:
    """Train ``model`` in place and leave it holding each member's best validation weights.

    ``keep_normalisation``: a warm start: keep the model's input and output normalisation (its weights were
    trained on it) instead of fitting it to ``train``.

    ``model`` implements the training protocol of :class:`~mobipush.models.ensemble.GaussianEnsemble`
    (``fit_normalisation``, ``batch_losses``, ``validation_losses``, ``member_state``,
    ``load_member_state``, ``members``). Ctrl-C stops training early and keeps the best weights so far.
    """
    config = config or TrainConfig()
    if len(train) == 0 or len(validation) == 0:
        raise InputError(f"training needs data: {len(train)} training and {len(validation)} validation pairs")
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    model.to(config.device).train()
    if not keep_normalisation:
        model.fit_normalisation(train)
    optimiser = torch.optim.Adam(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    members = model.members
    best = [math.inf] * members
    best_epoch = [0] * members
    best_state = [model.member_state(m) for m in range(members)]
    history: list[float] = []
    start = time.perf_counter()
    epoch, interrupted = 0, False
    try:
        for epoch in range(1, config.epochs + 1):
            model.train()
            for losses in model.batch_losses(train, config.batch_size, rng):
                optimiser.zero_grad(set_to_none=True)
                losses.sum().backward()
                optimiser.step()
            model.eval()
            val = model.validation_losses(validation).tolist()
            history.append(float(np.mean(val)))
            for m, v in enumerate(val):
                if v < best[m]:
                    best[m], best_epoch[m] = v, epoch
                    best_state[m] = copy.deepcopy(model.member_state(m))
            if progress:
                progress(epoch, float(np.mean(best)))
            if epoch - max(best_epoch) >= config.patience:
                break
    except KeyboardInterrupt:
        interrupted = True
    for m in range(members):
        model.load_member_state(m, best_state[m])
    model.eval()
    return TrainResult(best, best_epoch, epoch, time.perf_counter() - start, interrupted, history)
