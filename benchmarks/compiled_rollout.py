"""Does torch.compile pay for the MPPI's rollout on this CPU? The hand-fused loop against the plain loop compiled.

The rollout of the shipped ensemble (``PushRollout``, the ensemble mean, float32) over K samples and T = 20 steps
from the benchmark's mid-push state, three ways, timed in turn (medians of ``--repeats`` calls each, interleaved
so that the machine's drift weighs on all alike): the plain loop as written, the same loop through
``torch.compile`` (inductor, its C++ backend on the CPU; the compile time is reported), and the hand-fused loop the
controller runs. Also: whether each gives the plain loop's states bit for bit (the fused loop does, by
construction and test; a compiled graph reorders and fuses arithmetic).

    python benchmarks/compiled_rollout.py --samples 256 1024 --out results/speed/compiled-rollout.json
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

from mobipush.control.bench import BENCH_OBJECT, BENCH_ROBOT, machine_header
from mobipush.control.push_dynamics import PushRollout, rollout_state
from mobipush.experiments.provenance import current_provenance
from mobipush.models import default_model

HORIZON = 20


def commands(samples: int, horizon: int, seed: int = 0) -> torch.Tensor:
    """``(K, T, 2)`` commands within the sim limits, the same for every loop."""
    g = torch.Generator().manual_seed(seed)
    return torch.stack([0.5 * torch.rand(samples, horizon, generator=g),
                        (torch.rand(samples, horizon, generator=g) - 0.5) * 2.0], dim=-1)


def time_calls(calls: dict, repeats: int) -> dict[str, float]:
    """Median milliseconds of each call, the calls taken in turn ``repeats`` times (after two warm-up rounds)."""
    times: dict[str, list[float]] = {name: [] for name in calls}
    for round_ in range(repeats + 2):
        for name, call in calls.items():
            start = time.perf_counter()
            call()
            if round_ >= 2:
                times[name].append(1e3 * (time.perf_counter() - start))
    return {name: round(statistics.median(t), 3) for name, t in times.items()}


def measure(samples: int, repeats: int) -> dict:
    model = default_model().eval()
    for p in model.parameters():
        p.requires_grad_(False)
    rollout = PushRollout(model, matmul_dtype="float32")
    x0 = torch.tensor(rollout_state(np.asarray(BENCH_ROBOT, float), np.asarray(BENCH_OBJECT, float)),
                      dtype=torch.float32)
    actions = commands(samples, HORIZON)

    def plain():
        rollout.fused_loop = False
        return rollout.rollout(x0, actions)

    def fused():
        rollout.fused_loop = True
        return rollout.rollout(x0, actions)

    compiled_plain = torch.compile(plain, dynamic=False)
    with torch.inference_mode():
        reference = plain()
        start = time.perf_counter()
        compiled_states = compiled_plain()
        compile_s = time.perf_counter() - start
        fused_states = fused()
        ms = time_calls({"plain": plain, "compiled": compiled_plain, "fused": fused}, repeats)
    return {"samples": samples, "horizon": HORIZON, "compile_s": round(compile_s, 1), "ms": ms,
            "fused_bit_for_bit": bool(torch.equal(fused_states, reference)),
            "compiled_bit_for_bit": bool(torch.equal(compiled_states, reference)),
            "compiled_max_abs_difference": float((compiled_states - reference).abs().max())}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, nargs="+", default=[256, 1024])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    record = {"command": " ".join(["python", *sys.argv]), "provenance": current_provenance(),
              **machine_header("cpu"), "rows": []}
    for samples in args.samples:
        row = measure(samples, args.repeats)
        print(json.dumps(row), flush=True)
        record["rows"].append(row)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(record, indent=2) + "\n")
    return record


if __name__ == "__main__":
    main()
