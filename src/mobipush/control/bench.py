"""``mobipush bench-mppi``: the controller that runs, timed beside what bounds it.

One run times, on the same samples, horizon and model (the shipped ensemble unless told otherwise):

* ``act_ms``: :meth:`PushingMPPI.act` on a mid-push state, everything a control period costs (and its 99th
  percentile, ``act_p99_ms``, against the 10 Hz period: ``within_10_hz``);
* ``ms_per_step``: the bare engine step of that controller (:meth:`MPPI.command` from the rollout start);
* ``forward_ms``: the bare forward passes of the model, a plain MLP ensemble forward over ``K`` samples, ``T``
  times (the floor any MPPI with this model pays);
* pytorch-mppi with the same model and cost;
* the CPU's own float32 matmul rate: a large square GEMM and the MPPI-shaped one (``M x K x 128 x 128``);
* a per-phase breakdown of the step (``phases_ms``): sampling, the rollout's matmuls, the rollout's features and
  normalisation (the rest of the rollout), cost terms, weighting and update, and the controller's own
  bookkeeping (``act`` minus the step);
* the CPU model, its instruction sets and torch's thread count.

Every figure is a median of ``repeats`` timed calls after ``warmup`` untimed ones; compare figures within one run
(ratios), since a shared machine drifts between runs.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import numpy as np
import torch

from mobipush.control.mppi import MPPI, MPPIConfig
from mobipush.control.push_cost import PushCost
from mobipush.control.push_dynamics import PushRollout
from mobipush.control.pushing import PushingConfig, PushingMPPI
from mobipush.core.cpu import cpu_info
from mobipush.core.state import CONTROL_PERIOD, PushState
from mobipush.models.ensemble import EnsembleConfig, GaussianEnsemble
from mobipush.spec.robot import SIM_LIMITS

BENCH_GOAL = (3.0, 1.0)
BENCH_ROBOT = np.array([-0.66, 0.02, 0.05, 0.40, 0.05])
"""Robot ``[x, y, theta, v, omega]`` of the timed state: mid-push, the box on the bumper."""
BENCH_OBJECT = np.array([0.0, 0.0, 0.02, 0.38, 0.02, 0.03])
"""Object ``[x, y, theta, vx, vy, omega]`` of the timed state."""
SQUARE_GEMM = 1024
"""Side of the square float32 GEMM that measures the CPU's matmul rate."""
HIDDEN = 128


def median_ms(fn: Callable[[], object], repeats: int, warmup: int, sync: Callable[[], None]) -> float:
    """Median wall time of ``fn`` [ms] over ``repeats`` calls after ``warmup`` untimed ones."""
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


def interleaved_times_ms(fns: dict[str, Callable[[], object]], repeats: int, warmup: int,
                         sync: Callable[[], None]) -> dict[str, list[float]]:
    """Wall times of each of ``fns`` [ms], timed in turn within each of ``repeats`` rounds, so that a machine's
    drift (another process, clock changes) weighs on all of them alike."""
    for _ in range(warmup):
        for fn in fns.values():
            fn()
    sync()
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            start = time.perf_counter()
            fn()
            sync()
            times[name].append(1e3 * (time.perf_counter() - start))
    return times


def interleaved_median_ms(fns: dict[str, Callable[[], object]], repeats: int, warmup: int,
                          sync: Callable[[], None]) -> dict[str, float]:
    """The median of each of :func:`interleaved_times_ms` [ms]."""
    return {name: statistics.median(t) for name, t in interleaved_times_ms(fns, repeats, warmup, sync).items()}


def _sync_for(device: torch.device) -> Callable[[], None]:
    return torch.cuda.synchronize if device.type == "cuda" else (lambda: None)


def machine_header(device: str = "cpu") -> dict:
    """What the figures ran on: the CPU, its instruction sets, torch's version, vector capability and threads."""
    info = cpu_info()
    header = {"cpu": info.model, "isa_family": info.family, "cpu_flags": " ".join(info.flags),
              "torch": torch.__version__, "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
              "torch_threads": torch.get_num_threads(), "device": device}
    if device.startswith("cuda") and torch.cuda.is_available():
        header["gpu"] = torch.cuda.get_device_name(torch.device(device))
    return header


def matmul_rates(samples: int, members: int = 3, device: str = "cpu", repeats: int = 10, warmup: int = 2) -> dict:
    """The float32 matmul rate of this machine [GFLOP/s]: a square ``SQUARE_GEMM`` GEMM and the MPPI-shaped
    ``members x samples x 128 x 128`` one (one ``addmm`` per member, as the rollout runs them on a CPU)."""
    dev = torch.device(device)
    sync = _sync_for(dev)
    gen = torch.Generator(device=dev).manual_seed(0)
    a = torch.randn(SQUARE_GEMM, SQUARE_GEMM, generator=gen, device=dev)
    b = torch.randn(SQUARE_GEMM, SQUARE_GEMM, generator=gen, device=dev)
    out = torch.empty(SQUARE_GEMM, SQUARE_GEMM, device=dev)
    square_ms = median_ms(lambda: torch.mm(a, b, out=out), repeats, warmup, sync)
    h = torch.randn(samples, HIDDEN, generator=gen, device=dev)
    weights = torch.randn(members, HIDDEN, HIDDEN, generator=gen, device=dev)
    bias = torch.randn(members, HIDDEN, generator=gen, device=dev)
    outs = torch.empty(members, samples, HIDDEN, device=dev)

    def shaped():
        for m in range(members):
            torch.addmm(bias[m], h, weights[m], out=outs[m])

    shaped_ms = median_ms(shaped, repeats * 5, warmup, sync)
    return {"square_gemm_gflops": round(2 * SQUARE_GEMM**3 / (square_ms * 1e6), 1),
            "mppi_gemm_gflops": round(2 * members * samples * HIDDEN * HIDDEN / (shaped_ms * 1e6), 1)}


def _mid_push_state(t: float) -> PushState:
    return PushState.from_poses(BENCH_ROBOT, BENCH_OBJECT, t, BENCH_GOAL)


def bench_mppi(samples: int, horizon: int, members: int = 3, device: str = "cpu", model=None,
               repeats: int = 20, warmup: int = 3, with_pytorch_mppi: bool = True, seed: int = 0,
               matmul_dtype: str = "auto", corridor_cost=None, random_model: bool = False,
               with_matmul_rates: bool = True, fused_loop: bool = True) -> dict:
    """Time one control period of the pushing controller and its parts, all in one run (module docstring).

    Args:
        samples, horizon: K and T.
        members: ensemble size of the random model (``random_model``).
        device: torch device.
        model: the model to plan with (default: the shipped one, ``mobipush.models.default_model``).
        random_model: plan with a freshly initialised ``members x 4 x 128`` ensemble instead.
        matmul_dtype: the rollout's matmul precision (:class:`~mobipush.control.push_dynamics.PushRollout`).
        corridor_cost: a :class:`~mobipush.control.push_cost.PushCost` between obstacles
            (:func:`~mobipush.control.corridor_cost.corridor_cost`): also time the step with the corridor terms of
            eq 4.16-4.18.
        with_pytorch_mppi, with_matmul_rates: also time pytorch-mppi and the CPU's matmul rate.
        fused_loop: False times the rollout's plain loop instead of its hand-fused one (the same values; what the
            controller ran before the fusion).

    Returns:
        a flat dict of figures (``*_ms`` in milliseconds) with ``phases_ms`` nested.
    """
    torch.manual_seed(seed)
    dev = torch.device(device)
    label = "random" if random_model else "given" if model is not None else "shipped"
    if random_model:
        model = GaussianEnsemble(EnsembleConfig(members=members))
    elif model is None:
        from mobipush.models import default_model

        model = default_model()
    model = model.to(dev).eval()
    for p in model.parameters():
        p.requires_grad_(False)
    sync = _sync_for(dev)
    config = MPPIConfig(samples=samples, horizon=horizon, device=device, seed=seed)
    controller = PushingMPPI(model, config, PushingConfig(matmul_dtype=matmul_dtype))
    engine, rollout = controller.engine, controller.rollout
    rollout.fused_loop = fused_loop
    clock = [0.0]

    def act():
        clock[0] += CONTROL_PERIOD
        controller.act(_mid_push_state(clock[0]), BENCH_GOAL)

    start = controller.predicted_start(BENCH_ROBOT, BENCH_OBJECT, 0.0)
    timed = {"act": act, "step": lambda: engine.command(start), **_phase_calls(controller, start)}
    library = _pytorch_mppi_call(rollout, controller.cost, start, config) if with_pytorch_mppi else None
    if callable(library):
        timed["pytorch_mppi"] = library
    times = interleaved_times_ms(timed, repeats, warmup, sync)
    ms = {name: statistics.median(t) for name, t in times.items()}
    act_ms, ms_step, forward_ms = ms["act"], ms["step"], ms["forward"]
    act_p99 = float(np.percentile(times["act"], 99))
    phases = {"sampling_ms": ms["sampling"], "rollout_ms": ms["rollout"], "rollout_matmuls_ms": ms["rollout_matmuls"],
              "rollout_features_ms": max(ms["rollout"] - ms["rollout_matmuls"], 0.0), "cost_terms_ms": ms["cost_terms"],
              "weighting_ms": ms["weighting"],
              "engine_rest_ms": max(ms_step - ms["sampling"] - ms["rollout"] - ms["cost_terms"] - ms["weighting"], 0.0),
              "controller_bookkeeping_ms": max(act_ms - ms_step, 0.0)}
    phases = {name: round(value, 3) for name, value in phases.items()}
    result = {
        **machine_header(device),
        "samples": samples, "horizon": horizon, "members": model.members,
        "model": label,
        "matmul_dtype": rollout.dtype_for(samples, horizon) if rollout.fused else "float32",
        "rollout_loop": "fused" if fused_loop else "plain",
        "act_ms": round(act_ms, 3), "act_p99_ms": round(act_p99, 3), "within_10_hz": act_p99 <= 1e3 * CONTROL_PERIOD,
        "ms_per_step": round(ms_step, 3), "forward_ms": round(forward_ms, 3),
        "act_over_step": round(act_ms / ms_step, 3), "step_over_forward": round(ms_step / forward_ms, 3),
        "act_over_forward": round(act_ms / forward_ms, 3),
        "samples_per_second": round(samples / (act_ms / 1e3), 1),
        "phases_ms": phases,
    }
    if "pytorch_mppi" in ms:
        result.update(pytorch_mppi_ms_per_step=round(ms["pytorch_mppi"], 3),
                      speedup_vs_pytorch_mppi=round(ms["pytorch_mppi"] / act_ms, 3))
    elif with_pytorch_mppi:
        result.update(pytorch_mppi_ms_per_step=None, pytorch_mppi_note=library)
    if with_matmul_rates and rollout.fused:
        rates = matmul_rates(samples, model.members, device)
        weights = rollout.weights_for(samples, horizon).weights
        flops = 2 * model.members * samples * sum(w.shape[1] * w.shape[2] for w in weights)
        result.update(rates, rollout_matmul_gflops=round(horizon * flops / (phases["rollout_matmuls_ms"] * 1e6), 1))
    if corridor_cost is not None:
        result.update(_bench_corridor(engine, start, corridor_cost, ms_step, repeats, warmup, sync))
    return result


def _phase_calls(controller: PushingMPPI, start: np.ndarray) -> dict[str, Callable[[], object]]:
    """Each phase of the controller's step as a call of its own, on its own engine and rollout; ``forward`` is the
    plain ensemble forward (float32, allocating, the rollout's folded weights), ``rollout_matmuls`` the forward as
    the rollout runs it (its precision, into its kept buffers)."""
    engine, rollout, model = controller.engine, controller.rollout, controller.rollout.model
    x0 = engine.checked_state(start)
    with torch.inference_mode():
        actions, noise = engine.sample()
        states = rollout.rollout(x0, actions)
    k, horizon = actions.shape[0], actions.shape[1]
    z = torch.randn(k, 12, generator=torch.Generator().manual_seed(0)).to(actions.device)
    calls: dict[str, Callable[[], object]] = {}
    if rollout.fused:
        plain, layers = rollout.weights_for_dtype("float32"), rollout.weights_for(k, horizon)
        workspace = layers.workspace(k) if rollout.per_member else None
        zl = layers.take(z)

        def forward():  # what any MPPI with this model pays
            with torch.inference_mode():
                for _ in range(horizon):
                    model.forward_layers(z, plain, rollout.per_member)

        def matmuls():
            with torch.inference_mode():
                for _ in range(horizon):
                    model.forward_layers(zl, layers, rollout.per_member, workspace)

        calls.update(forward=forward, rollout_matmuls=matmuls)
    else:  # a model without layers to fuse: its own batched step

        def forward():
            with torch.inference_mode():
                hidden = model.initial_hidden(k)
                for _ in range(horizon):
                    _, _, hidden = model.rollout_step(z, hidden)

        calls.update(forward=forward, rollout_matmuls=forward)

    def sampling():
        with torch.inference_mode():
            engine.sample()

    def rolling():
        with torch.inference_mode():
            rollout.rollout(x0, actions)

    def cost():
        with torch.inference_mode():
            engine.total_cost(states, actions, noise)

    with torch.inference_mode():
        costs = engine.total_cost(states, actions, noise)

    def weighting():  # the weights and the sequence's move from costs already scored (eq 4.6)
        kept = engine.U.clone()
        with torch.inference_mode():
            engine.weigh(costs, noise)
        engine.U = kept

    return {**calls, "sampling": sampling, "rollout": rolling, "cost_terms": cost, "weighting": weighting}


def _bench_corridor(engine: MPPI, start: np.ndarray, corridor_cost, ms_step: float, repeats: int, warmup: int,
                    sync) -> dict:
    free = engine.running_cost, engine.terminal_cost
    engine.reset()
    engine.running_cost, engine.terminal_cost = corridor_cost.running_cost, corridor_cost.terminal_cost
    ms_corridor = median_ms(lambda: engine.command(start), repeats, warmup, sync)
    engine.reset()  # the free step again, so that warm-up and drift weigh on both alike
    engine.running_cost, engine.terminal_cost = free
    ms_free_again = median_ms(lambda: engine.command(start), repeats, warmup, sync)
    around = 0.5 * (ms_step + ms_free_again)
    return {"corridor_ms_per_step": round(ms_corridor, 3), "free_ms_per_step_around": round(around, 3),
            "corridor_over_free": round(ms_corridor / around, 3)}


def _pytorch_mppi_call(rollout: PushRollout, cost: PushCost, state: np.ndarray,
                       config: MPPIConfig) -> Callable[[], None] | str:
    """One control step of pytorch-mppi with the same model (float32, through its step function) and cost, or why
    it cannot run."""
    try:
        from pytorch_mppi import MPPI as LibraryMPPI
    except ImportError:
        return "pytorch-mppi not installed"
    dev = torch.device(config.device)
    sigma = torch.tensor(config.noise_sigma, dtype=torch.float32, device=dev)
    reference = PushRollout(rollout.model, matmul_dtype="float32")
    library_cost = PushCost(BENCH_GOAL, cost.weights, cost.heading)
    lib = LibraryMPPI(
        reference.step, library_cost.running_cost, nx=state.shape[0], noise_sigma=torch.diag(sigma**2),
        num_samples=config.samples, horizon=config.horizon, device=dev, lambda_=config.temperature,
        u_min=torch.tensor(SIM_LIMITS.command_low, dtype=torch.float32, device=dev),
        u_max=torch.tensor(SIM_LIMITS.command_high, dtype=torch.float32, device=dev),
        terminal_state_cost=lambda states, actions: library_cost.terminal_cost(states[..., -1, :]),
    )
    x0 = torch.tensor(state, dtype=torch.float32, device=dev)

    def lib_step():
        with torch.inference_mode():  # in its favour: no autograd bookkeeping
            lib.command(x0)

    return lib_step


__all__ = ["BENCH_GOAL", "bench_mppi", "machine_header", "matmul_rates", "median_ms"]
