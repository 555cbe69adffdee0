"""Open-loop evaluation of dynamics models (section 5.1.1, Figure 5.1 / A.1).

From every test transition that starts at least ``horizon`` contact steps of one episode, the model
predicts the object ``horizon`` steps ahead by composing its predicted changes the way the MPPI does
(eq 3.15), fed with the recorded robot states and commands. Errors are measured against the recorded
object states.

Calibration (``coverage``): the share of true positions at step H inside the predicted 95% ellipse.
The per-step predicted variances must be accumulated over the horizon. Treating the step errors as
independent (variances add) assumes the wrong noise: the friction that makes pushing stochastic is
drawn per episode and drifts slowly (:class:`~mobipush.world.FrictionVariability`), so one rollout's
step errors are strongly correlated and their standard deviations add instead. We report both;
``coverage`` uses the correlated accumulation. (On the shipped model: one-step coverage 0.97, 20-step
coverage 0.98 correlated, 0.45 independent.)
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np
import torch

from mobipush.errors import InputError
from mobipush.geometry import apply_object_delta, wrap_angle
from mobipush.models.ensemble import gaussian_nll, rotate_variance
from mobipush.models.features import Transitions, model_inputs

CHI2_2DOF_95 = 5.991464547107979
"""95% quantile of the chi-square distribution with 2 degrees of freedom."""


@dataclass
class Evaluation:
    """Metrics of one model on one test set (JSON keys of ``mobipush evaluate-model``)."""

    model: str
    horizon: int
    windows: int
    position_error_mm: list[float]
    angle_error_deg: list[float]
    position_error_std_mm: list[float]
    angle_error_std_deg: list[float]
    nll: float | None
    coverage: float | None
    coverage_independent: float | None
    one_step_coverage: float | None
    inference_ms_per_batch: float
    inference_batch: int

    def to_dict(self) -> dict:
        return asdict(self)


def rollout_windows(data: Transitions, horizon: int) -> np.ndarray:
    """Start indices ``(W,)`` of the windows of ``horizon`` consecutive transitions within one episode."""
    if horizon < 1:
        raise InputError(f"horizon={horizon} must be >= 1")
    ep, st = data.episode, data.step
    starts = []
    n = len(ep)
    for i in range(n - horizon + 1):
        j = i + horizon - 1
        if ep[j] == ep[i] and st[j] - st[i] == horizon - 1:
            starts.append(i)
    return np.asarray(starts, dtype=int)


def open_loop_rollout(model, data: Transitions, starts: np.ndarray, horizon: int, device: str = "cpu"):
    """Predicted object states ``(W, H, 6)`` and accumulated position variances, correlated and independent
    (each ``(W, H, 2)``, or None for models without variance)."""
    obj = torch.as_tensor(data.obj[starts], dtype=torch.float32, device=device)
    hidden = model.initial_hidden(len(starts))
    states, variances, stds = [], [], []
    pos_var = torch.zeros(len(starts), 2, device=device)
    pos_std = torch.zeros(len(starts), 2, device=device)
    has_var = True
    for k in range(horizon):
        idx = starts + k
        inputs = model_inputs(data.robot[idx], obj.cpu().numpy().astype(float), data.command[idx])
        mean, var, hidden = model.rollout_step(torch.as_tensor(inputs, dtype=torch.float32, device=device), hidden)
        if var is None:
            has_var = False
        else:
            step_var = rotate_variance(var, obj[:, 2])[:, 0:2]
            pos_var = pos_var + step_var
            pos_std = pos_std + step_var.sqrt()
        obj = apply_object_delta(obj, mean)
        states.append(obj)
        variances.append(pos_var.clone())
        stds.append(pos_std.clone())
    if not has_var:
        return torch.stack(states, 1).cpu().numpy(), None, None
    return (torch.stack(states, 1).cpu().numpy(), (torch.stack(stds, 1) ** 2).cpu().numpy(),
            torch.stack(variances, 1).cpu().numpy())


def evaluate(model, data: Transitions, horizon: int = 20, name: str | None = None, device: str = "cpu",
             inference_batch: int = 1024) -> Evaluation:
    """Open-loop errors per step, one-step NLL, 95% coverage at step H and inference time."""
    starts = rollout_windows(data, horizon)
    if len(starts) == 0:
        raise InputError(f"no test window of {horizon} consecutive contact steps in the data")
    predicted, pos_var, pos_var_independent = open_loop_rollout(model, data, starts, horizon, device)
    idx = starts[:, None] + np.arange(horizon)[None, :]
    truth = data.next_obj[idx]  # (W, H, 6)
    pos_err = 1e3 * np.linalg.norm(predicted[..., 0:2] - truth[..., 0:2], axis=-1)
    ang_err = np.degrees(np.abs(wrap_angle(predicted[..., 2] - truth[..., 2])))
    coverage = coverage_independent = None
    if pos_var is not None:
        err2 = (predicted[:, -1, 0:2] - truth[:, -1, 0:2]) ** 2
        coverage = float(np.mean((err2 / np.maximum(pos_var[:, -1], 1e-12)).sum(-1) <= CHI2_2DOF_95))
        d2 = (err2 / np.maximum(pos_var_independent[:, -1], 1e-12)).sum(-1)
        coverage_independent = float(np.mean(d2 <= CHI2_2DOF_95))
    nll, step_coverage = one_step_metrics(model, data, device)
    return Evaluation(
        model=name or getattr(model, "kind", type(model).__name__), horizon=horizon, windows=len(starts),
        position_error_mm=pos_err.mean(0).round(3).tolist(), angle_error_deg=ang_err.mean(0).round(4).tolist(),
        position_error_std_mm=pos_err.std(0).round(3).tolist(), angle_error_std_deg=ang_err.std(0).round(4).tolist(),
        nll=nll, coverage=coverage, coverage_independent=coverage_independent, one_step_coverage=step_coverage,
        inference_ms_per_batch=inference_time_ms(model, inference_batch, device), inference_batch=inference_batch,
    )


@torch.no_grad()
def one_step_metrics(model, data: Transitions, device: str = "cpu") -> tuple[float | None, float | None]:
    """One-step NLL (mean per dimension, physical units) and the share of true position changes inside the
    predicted 95% ellipse; ``(None, None)`` for models without variance."""
    inputs = torch.as_tensor(data.inputs, dtype=torch.float32, device=device)
    mean, var, _ = model.rollout_step(inputs, model.initial_hidden(len(inputs)))
    if var is None:
        return None, None
    target = torch.as_tensor(data.targets, dtype=torch.float32, device=device)
    var = var.clamp(min=1e-12)
    nll = float(gaussian_nll(mean, torch.log(var), target).mean())
    d2 = ((mean[:, 0:2] - target[:, 0:2]) ** 2 / var[:, 0:2]).sum(-1)
    return nll, float((d2 <= CHI2_2DOF_95).float().mean())


def inference_time_ms(model, batch: int, device: str = "cpu", repeats: int = 20) -> float:
    """Median wall time of one prediction for ``batch`` inputs [ms]."""
    x = torch.randn(batch, 12, device=device) * 0.1
    hidden = model.initial_hidden(batch)
    for _ in range(3):
        model.rollout_step(x, hidden)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        model.rollout_step(x, hidden)
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        times.append(time.perf_counter() - start)
    return round(1e3 * float(np.median(times)), 4)


def final_errors(result: Evaluation) -> tuple[float, float]:
    """(position error at H [mm], angle error at H [deg])."""
    return result.position_error_mm[-1], result.angle_error_deg[-1]


__all__ = ["CHI2_2DOF_95", "Evaluation", "evaluate", "final_errors", "inference_time_ms", "one_step_metrics",
           "open_loop_rollout", "rollout_windows"]
