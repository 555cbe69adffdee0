"""Episodes per second of the suite runner: one episode at a time, batched (E = 1, 4, 16, 64), Ray, on the same
free-suite MPPI episodes in one run; and the whole free suite (540 episodes, three controllers) with the best
setting, its records checked against results/free.

    python benchmarks/suite_throughput.py [--seeds 10] [--workers 2] [--full-suite] [--out results/throughput]

Writes ``throughput.json`` (the command, the settings, the commit, every figure) and prints a table. Each
configuration runs into its own temporary folder; the records of the per-episode precision are compared with the
first configuration's (they should be equal), those of the batch precision by paired accuracy differences.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.stats import wilcoxon

from mobipush.core.io import atomic_write_bytes
from mobipush.core.source import commit_record
from mobipush.experiments import load_suite, run_suite
from mobipush.experiments.suites import SuiteConfig

ROOT = Path(__file__).resolve().parent.parent
METRICS = ("success", "accuracy", "time", "path_length_object", "path_length_robot", "stop_reason", "steps",
           "success_at_0_2", "success_at_0_1")
"""What an episode's record says about the push (records of older runs lack later bookkeeping fields)."""


def timed(suite: SuiteConfig, **options) -> tuple[float, list[dict]]:
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        records = run_suite(suite, folder, **options)
        return time.perf_counter() - start, records


def by_key(records: list[dict]) -> dict:
    return {(r["controller"], r["object"], tuple(r["goal"]), r["seed"]): r for r in records}


def compare(reference: list[dict], records: list[dict]) -> dict:
    """How records differ from the reference: identical count, success and paired accuracy differences."""
    ref, new = by_key(reference), by_key(records)
    keys = sorted(set(ref) & set(new))
    identical = sum(all(ref[k][m] == new[k][m] for m in METRICS) for k in keys)
    diff = np.array([new[k]["accuracy"] - ref[k]["accuracy"] for k in keys])
    out = {"episodes": len(keys), "identical": identical,
           "success": [float(np.mean([ref[k]["success"] for k in keys])),
                       float(np.mean([new[k]["success"] for k in keys]))],
           "mean_accuracy_m": [float(np.mean([ref[k]["accuracy"] for k in keys])),
                               float(np.mean([new[k]["accuracy"] for k in keys]))]}
    if identical < len(keys):
        rng = np.random.default_rng(0)
        boots = [rng.choice(diff, len(diff)).mean() for _ in range(2000)]
        out["accuracy_difference_m"] = {"mean": float(diff.mean()), "ci95": [float(np.percentile(boots, 2.5)),
                                                                              float(np.percentile(boots, 97.5))],
                                        "wilcoxon_p": float(wilcoxon(diff).pvalue) if np.any(diff) else 1.0}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="seeds per goal of the MPPI episodes")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--batches", default="1,4,16,64")
    parser.add_argument("--no-ray", action="store_true")
    parser.add_argument("--full-suite", action="store_true", help="also time the whole free suite, best setting")
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "throughput")
    args = parser.parse_args()
    free = load_suite("free")
    suite = free.with_overrides(seeds=args.seeds, controllers=["mppi"])
    episodes = len(suite.goals) * suite.seeds
    rows, reference = [], None
    configurations = [("one at a time (today's runner)", {"batch": 1})]
    configurations += [(f"batched E={e}", {"batch": int(e)}) for e in args.batches.split(",")]
    best_e = max(int(e) for e in args.batches.split(","))
    configurations.append((f"batched E={min(best_e, 16)}, bfloat16 batch precision",
                           {"batch": min(best_e, 16), "precision": "batch"}))
    if not args.no_ray:
        configurations.append(("Ray, E=16", {"batch": 16, "backend": "ray"}))
    for label, options in configurations:
        seconds, records = timed(suite, workers=args.workers, **options)
        reference = reference or records
        row = {"runner": label, **options, "seconds": round(seconds, 1), "episodes_per_s": episodes / seconds,
               "vs_today": None, "records": compare(reference, records)}
        rows.append(row)
        base = rows[0]["episodes_per_s"]
        row["vs_today"] = row["episodes_per_s"] / base
        print(f"{label:45s} {seconds:7.1f} s  {row['episodes_per_s']:.3f} episodes/s  x{row['vs_today']:.2f}  "
              f"identical {row['records']['identical']}/{episodes}", flush=True)
    full = None
    if args.full_suite:
        best = max((r for r in rows if r.get("precision", "episode") == "episode" and r.get("backend", "local")
                    == "local"), key=lambda r: r["episodes_per_s"])
        seconds, records = timed(free, workers=args.workers, batch=best["batch"])
        from mobipush.experiments.execution import episode_specs
        from mobipush.experiments.runner import load_records

        stored = load_records(ROOT / "results" / "free", episode_specs(free))
        full = {"batch": best["batch"], "seconds": round(seconds, 1), "episodes": len(records),
                "vs_results_free": compare(stored, records)}
        print(f"free suite, {len(records)} episodes, E={best['batch']}: {seconds / 60:.1f} min; identical to "
              f"results/free: {full['vs_results_free']['identical']}/{len(records)}", flush=True)
    report = {"command": "python " + " ".join(sys.argv), **commit_record(), "cpu_count": os.cpu_count(),
              "workers": args.workers, "mppi_episodes": episodes, "configurations": rows, "free_suite": full}
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(args.out / "throughput.json", json.dumps(report, indent=2).encode())
    print(f"wrote {args.out / 'throughput.json'}")


if __name__ == "__main__":
    main()
