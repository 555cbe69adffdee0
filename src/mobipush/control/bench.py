"""``mobipush bench-mppi``: our engine against bare forward passes and the pytorch-mppi package."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import numpy as np
import torch

from mobipush.control.mppi import MPPI, MPPIConfig
from mobipush.control.push_cost import PushCost
from mobipush.control.push_dynamics import PushRollout, rollout_state
from mobipush.models.ensemble import EnsembleConfig, GaussianEnsemble
from mobipush.robot import SIM_LIMITS

BENCH_GOAL = (3.0, 1.0)


def _median_ms(fn: Callable[[], object], repeats: int, warmup: int, sync: Callable[[], None]) -> float:
    for _ in range(warmup):
        fn()
    sync()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        sync()
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def bench_mppi(samples: int, horizon: int, members: int, device: str = "cpu", model: GaussianEnsemble | None = None,
               repeats: int = 20, warmup: int = 3, with_pytorch_mppi: bool = True, seed: int = 0,
               matmul_dtype: str = "auto", corridor_cost=None) -> dict:
    """Time one control step of our engine, the bare forward passes and pytorch-mppi, all in one run; with a
    ``corridor_cost`` (a :class:`~mobipush.control.corridor_cost.CorridorCost`), also the step with the
    corridor terms of eq 4.16-4.18 instead of eq 4.8-4.15 alone."""
    torch.manual_seed(seed)
    dev = torch.device(device)
    model = (model or GaussianEnsemble(EnsembleConfig(members=members))).to(dev).eval()
    for p in model.parameters():
        p.requires_grad_(False)
    sync = torch.cuda.synchronize if dev.type == "cuda" else (lambda: None)
    rollout = PushRollout(model, matmul_dtype=matmul_dtype)
    cost = PushCost(BENCH_GOAL)
    config = MPPIConfig(samples=samples, horizon=horizon, device=device, seed=seed)
    engine = MPPI(rollout, cost.running_cost, cost.terminal_cost, SIM_LIMITS.command_low, SIM_LIMITS.command_high,
                  config)
    state = rollout_state(np.array([-0.66, 0.0, 0.0, 0.2, 0.0]), np.zeros(6))
    ms_step = _median_ms(lambda: engine.command(state), repeats, warmup, sync)

    x = torch.randn(samples, model.config.in_dim, device=dev)  # float32 forward: the baseline any user gets

    def forward_passes():
        with torch.inference_mode():
            for _ in range(horizon):
                model.shared_forward(x)

    forward_ms = _median_ms(forward_passes, repeats, warmup, sync)
    result = {
        "samples": samples, "horizon": horizon, "members": model.members, "device": str(dev),
        "matmul_dtype": str(rollout.weights_for(samples).dtype).removeprefix("torch."),
        "torch_threads": torch.get_num_threads(), "ms_per_step": round(ms_step, 3),
        "forward_ms": round(forward_ms, 3), "step_over_forward": round(ms_step / forward_ms, 3),
        "samples_per_second": round(samples / (ms_step / 1e3), 1),
    }
    if corridor_cost is not None:
        engine.reset()
        engine.running_cost, engine.terminal_cost = corridor_cost.running_cost, corridor_cost.terminal_cost
        ms_corridor = _median_ms(lambda: engine.command(state), repeats, warmup, sync)
        engine.reset()  # the free step again, so that warm-up and drift weigh on both alike
        engine.running_cost, engine.terminal_cost = cost.running_cost, cost.terminal_cost
        ms_free_again = _median_ms(lambda: engine.command(state), repeats, warmup, sync)
        free = 0.5 * (ms_step + ms_free_again)
        result.update(corridor_ms_per_step=round(ms_corridor, 3), free_ms_per_step_around=round(free, 3),
                      corridor_over_free=round(ms_corridor / free, 3))
    if with_pytorch_mppi:
        result.update(_bench_pytorch_mppi(rollout, cost, state, config, repeats, warmup, sync, ms_step))
    return result


def _bench_pytorch_mppi(rollout: PushRollout, cost: PushCost, state: np.ndarray, config: MPPIConfig,
                        repeats: int, warmup: int, sync, ms_step: float) -> dict:
    try:
        from pytorch_mppi import MPPI as LibraryMPPI
    except ImportError:
        return {"pytorch_mppi_ms_per_step": None, "pytorch_mppi_note": "pytorch-mppi not installed"}
    dev = torch.device(config.device)
    sigma = torch.tensor(config.noise_sigma, dtype=torch.float32, device=dev)
    # the library gets the float32 model through its step function
    reference = PushRollout(rollout.model, matmul_dtype="float32")
    lib = LibraryMPPI(
        reference.step, cost.running_cost, nx=state.shape[0], noise_sigma=torch.diag(sigma**2),
        num_samples=config.samples, horizon=config.horizon, device=dev, lambda_=config.temperature,
        u_min=torch.tensor(SIM_LIMITS.command_low, dtype=torch.float32, device=dev),
        u_max=torch.tensor(SIM_LIMITS.command_high, dtype=torch.float32, device=dev),
        terminal_state_cost=lambda states, actions: cost.terminal_cost(states[..., -1, :]),
    )
    x0 = torch.tensor(state, dtype=torch.float32, device=dev)

    def lib_step():
        with torch.inference_mode():  # in its favour: no autograd bookkeeping
            lib.command(x0)

    lib_ms = _median_ms(lib_step, repeats, warmup, sync)
    return {"pytorch_mppi_ms_per_step": round(lib_ms, 3), "speedup_vs_pytorch_mppi": round(lib_ms / ms_step, 3)}
