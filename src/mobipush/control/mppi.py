"""Model Predictive Path Integral control (Williams et al.; thesis section 4.1.1, eq 4.1-4.7).

One batched engine shared by every MPPI user in the project. Per control step it

1. samples perturbations ``eps ~ N(0, diag(sigma^2))`` of shape ``(K, T, nu)``,
2. clamps ``U + eps`` to the command bounds (and, with a ``rate_limit``, each command to within that step of the
   one before it, from the last command applied: the robot's acceleration bounds) and keeps the *projected* noise
   ``eps = project(U + eps) - U``,
3. rolls out all K trajectories at once (no Python loop over samples),
4. scores them with a running cost ``(K, T)`` and a terminal cost ``(K,)`` (eq 4.5),
5. weights them by ``w_k ~ exp(-(C_k - min C) / lambda)`` and updates ``U <- U + sum_k w_k eps_k``
   (eq 4.7; the thesis prints the exponent without its minus sign, the update of Williams et al. has it),
6. returns ``U[0]`` and shifts ``U`` one step for the next call (warm start).

Dynamics come in one of two forms:

* a batched step function ``f(x (K, nx), u (K, nu)) -> x_next (K, nx)``, or
* a :class:`RolloutModel` whose ``rollout(x0 (nx,), u (K, T, nu))`` returns states ``(K, T, nx)``
  itself (the pushing model does, to keep its ensemble on a fast path), or ``(S K, T, nx)``: S scenarios of
  every sample (rows ``s K + k``; the pushing model's ensemble members, each on its own), whose costs the engine
  combines into one per sample by its ``scenario_cost``: ``worst`` (the highest: a sample must be good in every
  scenario, so the best of many samples is not the one a single scenario overrates) or ``mean``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
import torch

from mobipush.errors import InputError

StepFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
RunningCost = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
TerminalCost = Callable[[torch.Tensor], torch.Tensor]
SCENARIO_COSTS = ("worst", "mean")
"""How the engine combines a sample's costs over the scenarios of a rollout (:class:`MPPI`)."""


class MPPIConfigError(InputError):
    """An MPPI setting out of range; the message names it."""


@runtime_checkable
class RolloutModel(Protocol):
    """Dynamics that roll out a whole batch of command sequences."""

    def rollout(self, x0: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """``x0 (nx,)``, ``actions (K, T, nu)`` -> states ``(K, T, nx)`` (the states *after* each command)."""
        ...


@dataclass(frozen=True)
class MPPIConfig:
    """Settings of the MPPI engine. The defaults are the tuned settings of the pushing controller
    (README, "Tuning the controller"), so changing K or T keeps the rest tuned; :meth:`thesis` gives the
    thesis's Table 5.1 values.

    Args:
        samples: K, sampled trajectories per iteration (256; the thesis used 150).
        horizon: T, steps per trajectory (0.1 s each; 20 as in the thesis).
        temperature: lambda of eq 4.7; lower trusts the best sample more (0.5; the thesis's 2.0).
        noise_sigma: standard deviation of the perturbation per command dimension, ``(v, omega)``
            ((0.2, 0.4); the thesis's (0.1, 2.0) saturates nearly every omega sample at the bounds).
        iterations: sample-and-update rounds per control step.
        control_cost: weight gamma of the control cost ``gamma * lambda * u^T Sigma^-1 eps`` (0 = off).
        smoothing_window: Savitzky-Golay window over the horizon for the updated sequence (7; 0 = off, as
            in the thesis; odd; shrunk to the horizon when longer).
        smoothing_order: polynomial order of the smoothing.
        invalid_cost: finite cost that replaces NaN or inf costs.
        device: torch device for sampling and rollouts.
        dtype: ``"float32"`` or ``"float64"``.
        seed: seed of the perturbation generator.
    """

    samples: int = 256
    horizon: int = 20
    temperature: float = 0.5
    noise_sigma: tuple[float, ...] = (0.2, 0.4)
    iterations: int = 1
    control_cost: float = 0.0
    smoothing_window: int = 7
    smoothing_order: int = 2
    invalid_cost: float = 1e9
    device: str = "cpu"
    dtype: str = "float32"
    seed: int = 0

    def __post_init__(self) -> None:
        def need(ok: bool, message: str) -> None:
            if not ok:
                raise MPPIConfigError(message)

        need(isinstance(self.samples, int) and self.samples >= 1, f"MPPI samples={self.samples} must be >= 1")
        need(isinstance(self.horizon, int) and self.horizon >= 1, f"MPPI horizon={self.horizon} must be >= 1")
        need(math.isfinite(self.temperature) and self.temperature > 0,
             f"MPPI temperature={self.temperature} must be positive")
        need(len(self.noise_sigma) >= 1 and all(math.isfinite(s) and s >= 0 for s in self.noise_sigma),
             f"MPPI noise_sigma={self.noise_sigma} must be non-negative numbers")
        need(isinstance(self.iterations, int) and self.iterations >= 1,
             f"MPPI iterations={self.iterations} must be >= 1")
        need(math.isfinite(self.control_cost) and self.control_cost >= 0,
             f"MPPI control_cost={self.control_cost} must be >= 0")
        if self.smoothing_window:
            need(self.smoothing_window % 2 == 1 and 3 <= self.smoothing_window,
                 f"MPPI smoothing_window={self.smoothing_window} must be odd and >= 3")
            need(0 <= self.smoothing_order < self.smoothing_window,
                 f"MPPI smoothing_order={self.smoothing_order} must be below the window")
        need(self.dtype in ("float32", "float64"), f"MPPI dtype={self.dtype!r} must be 'float32' or 'float64'")
        need(math.isfinite(self.invalid_cost) and self.invalid_cost > 0, "MPPI invalid_cost must be positive")
        try:
            torch.device(self.device)
        except RuntimeError:
            raise MPPIConfigError(f"MPPI device={self.device!r} is not a torch device") from None

    @classmethod
    def thesis(cls, **overrides) -> MPPIConfig:
        """The thesis's values (section 5.1.2): K = 150, T = 20, lambda = 2, sigma = (0.1, 2.0), no smoothing."""
        return cls(**{"samples": 150, "horizon": 20, "temperature": 2.0, "noise_sigma": (0.1, 2.0),
                      "smoothing_window": 0, **overrides})

    @property
    def torch_dtype(self) -> torch.dtype:
        return torch.float32 if self.dtype == "float32" else torch.float64


class MPPIStep(NamedTuple):
    """What one control step computed, kept for plots and debugging.

    Attributes:
        command: ``(nu,)`` the command returned.
        solution: ``(T, nu)`` the optimised sequence before the warm-start shift.
        states: ``(K, T, nx)`` sampled trajectories of the last iteration (``(S K, T, nx)`` for S scenarios).
        actions: ``(K, T, nu)`` their (clamped) command sequences.
        costs: ``(K,)`` their total costs (invalid ones replaced).
        weights: ``(K,)`` importance weights, summing to one.
        valid: False when every sample had an invalid cost and a safe command was returned.
    """

    command: np.ndarray
    solution: np.ndarray
    states: torch.Tensor
    actions: torch.Tensor
    costs: torch.Tensor
    weights: torch.Tensor
    valid: bool


def mppi_weights(costs: torch.Tensor, temperature: float, invalid_cost: float) -> tuple[torch.Tensor, bool]:
    """Importance weights ``(K,)`` from costs ``(K,)``, stable against NaN, inf and large costs.

    Returns the weights and whether any cost was valid.
    """
    finite = torch.isfinite(costs)
    any_valid = bool(finite.any())
    clean = torch.where(finite, costs, torch.full_like(costs, invalid_cost))
    clean = clean.clamp(max=invalid_cost)
    shifted = clean - clean.min()
    w = torch.exp(-shifted / temperature)
    return w / w.sum(), any_valid


def savgol_matrix(horizon: int, window: int, order: int) -> np.ndarray:
    """``(T, T)`` matrix S with ``S @ U`` the Savitzky-Golay smoothing of ``U (T, nu)`` along time."""
    from scipy.signal import savgol_filter

    window = min(window, horizon if horizon % 2 == 1 else horizon - 1)
    if window <= order:
        return np.eye(horizon)
    return savgol_filter(np.eye(horizon), window, order, axis=0, mode="interp")


class MPPI:
    """The batched MPPI engine.

    Args:
        dynamics: a step function ``f(x (K, nx), u (K, nu)) -> (K, nx)`` or a :class:`RolloutModel`.
        running_cost: ``q(states (K, T, nx), actions (K, T, nu)) -> (K, T) or (K,)``.
        terminal_cost: ``phi(final_states (K, nx)) -> (K,)``, or None.
        u_min, u_max: command bounds, ``(nu,)`` each.
        config: :class:`MPPIConfig`.
        u_init: command that fills the end of the sequence after a shift (default: zeros clipped to bounds).
        rate_limit: the largest change of each command dimension from one step to the next, ``(nu,)`` (the
            acceleration bounds times the step), or None for none. Samples and the optimised sequence are then
            projected step by step onto it, starting from :attr:`previous` (the command applied last; zero after a
            reset), so every sequence the rollout sees is one the robot can follow. The constraint set is convex,
            so the weighted update of projected samples stays on it.
        scenario_cost: how a sample's costs over a rollout's scenarios become its cost, one of
            :data:`SCENARIO_COSTS` (only rollouts of ``S K`` trajectories have scenarios).
    """

    def __init__(
        self,
        dynamics: StepFn | RolloutModel,
        running_cost: RunningCost,
        terminal_cost: TerminalCost | None,
        u_min: Sequence[float],
        u_max: Sequence[float],
        config: MPPIConfig | None = None,
        u_init: Sequence[float] | None = None,
        rate_limit: Sequence[float] | None = None,
        scenario_cost: str = "worst",
    ):
        if scenario_cost not in SCENARIO_COSTS:
            raise MPPIConfigError(f"MPPI scenario_cost={scenario_cost!r}: choose one of {', '.join(SCENARIO_COSTS)}")
        self.scenario_cost = scenario_cost
        self.scenario_costs: torch.Tensor | None = None
        """``(S, K)`` the last scored batch's costs per scenario (None for rollouts without scenarios)."""
        self.config = cfg = config if config is not None else MPPIConfig()
        self.device = torch.device(cfg.device)
        self.dtype = cfg.torch_dtype
        as_t = lambda v: torch.as_tensor(np.asarray(v, dtype=float), dtype=self.dtype, device=self.device)  # noqa: E731
        self.u_min, self.u_max = as_t(u_min), as_t(u_max)
        nu = self.u_min.numel()
        if self.u_max.numel() != nu or bool((self.u_min > self.u_max).any()):
            raise MPPIConfigError(f"MPPI bounds u_min={list(u_min)} and u_max={list(u_max)} do not match")
        sigma = list(cfg.noise_sigma)
        if len(sigma) == 1:
            sigma = sigma * nu
        if len(sigma) != nu:
            raise MPPIConfigError(f"MPPI noise_sigma has {len(sigma)} entries for {nu} command dimensions")
        self.nu = nu
        self.sigma = as_t(sigma)
        self._inv_var = torch.where(self.sigma > 0, 1.0 / self.sigma.clamp(min=1e-12) ** 2, torch.zeros_like(self.sigma))
        self.u_init = torch.clamp(as_t(u_init if u_init is not None else np.zeros(nu)), self.u_min, self.u_max)
        self.rate_limit: torch.Tensor | None = None
        if rate_limit is not None:
            self.rate_limit = as_t(rate_limit).reshape(-1)
            if self.rate_limit.numel() != nu or not bool((self.rate_limit > 0).all()):
                raise MPPIConfigError(f"MPPI rate_limit={list(rate_limit)} must hold {nu} positive numbers")
        self.previous = torch.clamp(torch.zeros(nu, dtype=self.dtype, device=self.device), self.u_min, self.u_max)
        """``(nu,)`` the command applied last: where a ``rate_limit`` projection starts (set it before each step)."""
        self.dynamics = dynamics
        self.running_cost = running_cost
        self.terminal_cost = terminal_cost
        self._is_rollout_model = isinstance(dynamics, RolloutModel)
        self._generator = torch.Generator(device=self.device)
        self._generator.manual_seed(cfg.seed)
        self._noise = torch.empty((cfg.samples, cfg.horizon, nu), dtype=self.dtype, device=self.device)
        self._smoother = (
            as_t(savgol_matrix(cfg.horizon, cfg.smoothing_window, cfg.smoothing_order))
            if cfg.smoothing_window else None
        )
        self.U = self.u_init.expand(cfg.horizon, nu).clone()
        self.last: MPPIStep | None = None

    # ------------------------------------------------------------------ public
    def reset(self, seed: int | None = None) -> None:
        """Forget the warm start (and reseed the sampler if ``seed`` is given)."""
        self.U = self.u_init.expand(self.config.horizon, self.nu).clone()
        self.last = None
        self.previous = torch.clamp(torch.zeros_like(self.u_init), self.u_min, self.u_max)
        if seed is not None:
            self._generator.manual_seed(seed)

    def shift(self) -> None:
        """Warm start: drop the first command, move the rest forward, append ``u_init``."""
        self.U = torch.cat([self.U[1:], self.u_init.unsqueeze(0)], dim=0)

    def rollout(self, x0: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """States ``(K, T, nx)`` after each command of ``actions (K, T, nu)`` from ``x0 (nx,)``."""
        if self._is_rollout_model:
            return self.dynamics.rollout(x0, actions)  # type: ignore[union-attr]
        k, horizon = actions.shape[0], actions.shape[1]
        x = x0.expand(k, -1)
        states = []
        for t in range(horizon):
            x = self.dynamics(x, actions[:, t])  # type: ignore[operator]
            states.append(x)
        return torch.stack(states, dim=1)

    def total_cost(self, states: torch.Tensor, actions: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """Eq 4.5 plus the optional control cost, ``(K,)``; for states of S scenarios ``(S K, T, nx)`` each
        scenario's eq 4.5, combined per sample by :attr:`scenario_cost` (kept in :attr:`scenario_costs`)."""
        k = actions.shape[0]
        scenarios = states.shape[0] // k
        if scenarios * k != states.shape[0]:
            raise InputError(f"MPPI rollout returned {states.shape[0]} trajectories for {k} samples")
        rows = actions if scenarios == 1 else actions.repeat(scenarios, 1, 1)
        running = self.running_cost(states, rows)
        cost = running.sum(dim=1) if running.dim() == 2 else running
        if self.terminal_cost is not None:
            cost = cost + self.terminal_cost(states[:, -1])
        self.scenario_costs = None
        if scenarios > 1:
            self.scenario_costs = per_scenario = cost.reshape(scenarios, k)
            cost = per_scenario.amax(dim=0) if self.scenario_cost == "worst" else per_scenario.mean(dim=0)
        if self.config.control_cost:
            u_sigma = (self.U * self._inv_var).unsqueeze(0)  # (1, T, nu)
            cost = cost + self.config.control_cost * self.config.temperature * (u_sigma * noise).sum(dim=(1, 2))
        return cost

    def checked_state(self, state) -> torch.Tensor:
        """``state`` as a tensor ``(nx,)`` on the engine's device; InputError when it holds NaN or inf."""
        x0 = torch.as_tensor(np.asarray(state, dtype=float), dtype=self.dtype, device=self.device).reshape(-1)
        if not bool(torch.isfinite(x0).all()):
            raise InputError(f"MPPI state contains NaN or inf: {np.asarray(state).tolist()}")
        return x0

    def sample(self) -> tuple[torch.Tensor, torch.Tensor]:
        """One iteration's perturbed sequences ``actions (K, T, nu)`` (clamped to the bounds) and their clamped
        perturbations ``noise`` from this engine's own random stream."""
        torch.randn(self._noise.shape, generator=self._generator, out=self._noise, dtype=self.dtype,
                    device=self.device)
        actions = torch.clamp(self.U + self._noise * self.sigma, self.u_min, self.u_max)
        if self.rate_limit is not None:
            self.limit_rate(actions)
        return actions, actions - self.U

    def limit_rate(self, sequences: torch.Tensor) -> torch.Tensor:
        """Project command sequences ``(..., T, nu)`` (within the bounds) in place so that each command is within
        ``rate_limit`` of the one before, the first of :attr:`previous`; returns them. Clamping a command that lies
        in the bounds towards a previous one that does keeps it in the bounds."""
        step = self.rate_limit
        before = self.previous.expand_as(sequences[..., 0, :])
        for t in range(sequences.shape[-2]):
            current = sequences[..., t, :]
            current.clamp_(before - step, before + step)
            before = current
        return sequences

    def update(self, states: torch.Tensor, actions: torch.Tensor, noise: torch.Tensor
               ) -> tuple[torch.Tensor, torch.Tensor, bool]:
        """Score rolled-out ``states (K, T, nx)`` and move the sequence by the weighted perturbations (eq 4.6);
        returns ``(costs (K,), weights (K,), valid)``, the sequence unchanged when no cost was finite."""
        costs = self.total_cost(states, actions, noise)
        weights, valid = self.weigh(costs, noise)
        return costs, weights, valid

    def weigh(self, costs: torch.Tensor, noise: torch.Tensor) -> tuple[torch.Tensor, bool]:
        """Eq 4.6 from scored samples: importance weights ``(K,)`` from ``costs (K,)``, and the sequence moved by
        the weighted perturbations ``noise (K, T, nu)`` (smoothed, clamped, rate-limited); returns the weights and
        whether any cost was finite (the sequence unchanged when none was)."""
        weights, valid = mppi_weights(costs, self.config.temperature, self.config.invalid_cost)
        if valid:
            self.U = self.U + torch.einsum("k,ktu->tu", weights, noise)
            if self._smoother is not None:
                self.U = self._smoother @ self.U
            self.U = torch.clamp(self.U, self.u_min, self.u_max)
            if self.rate_limit is not None:
                self.limit_rate(self.U)
        return weights, valid

    def conclude(self, states: torch.Tensor, actions: torch.Tensor, costs: torch.Tensor, weights: torch.Tensor,
                 valid: bool) -> MPPIStep:
        """The step's result after its last iteration; shifts the warm start (or, with no finite cost, warns,
        resets and returns the safe command)."""
        if not valid:
            warnings.warn("MPPI: every sampled trajectory had a NaN or inf cost; returning the safe command",
                          RuntimeWarning, stacklevel=3)
            self.reset()
            command = self.u_init.cpu().numpy().astype(float)
        else:
            command = self.U[0].cpu().numpy().astype(float)
        solution = self.U.cpu().numpy().astype(float)
        clean_costs = torch.where(torch.isfinite(costs), costs, torch.full_like(costs, self.config.invalid_cost))
        self.last = MPPIStep(command, solution, states, actions, clean_costs, weights, valid)
        if valid:
            self.shift()
        return self.last

    @torch.inference_mode()
    def step(self, state) -> MPPIStep:
        """Optimise from ``state (nx,)`` and return the full :class:`MPPIStep`; shifts the warm start.

        Each iteration is :meth:`sample`, a rollout, :meth:`update`; :class:`mobipush.control.batched.BatchedPlanner`
        runs the same phases for many engines with one rollout."""
        x0 = self.checked_state(state)
        for _ in range(self.config.iterations):
            actions, noise = self.sample()
            states = self.rollout(x0, actions)
            costs, weights, valid = self.update(states, actions, noise)
            if not valid:
                break
        return self.conclude(states, actions, costs, weights, valid)

    def command(self, state) -> np.ndarray:
        """The first command ``(nu,)`` of the optimised sequence from ``state (nx,)``."""
        return self.step(state).command
