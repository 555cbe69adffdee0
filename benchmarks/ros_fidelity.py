"""Does the middleware cost anything? The same seeds pushed in-process and over ROS on the simulated lab.

For each goal and seed: one episode through the in-process runner (``experiments.run_episode``: the exact
simulated state) and one through ``mobipush ros-sim`` (roscore, sim_bridge with mocap noise at 120 Hz, the UKF
estimator, the controller node, the data saver; the result read back from the recorded dataset). Prints
success, accuracy and time side by side with a paired Wilcoxon test on accuracy, and the controller node's
latency distribution over all ROS episodes. Resumable: episodes already in ``--out`` are kept; each names the
commit it ran at.

    python benchmarks/ros_fidelity.py --seeds 10 --goals "3,0 4,2" --out results/ros/fidelity
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from mobipush.core.source import commit_record


def in_process(goal, seed: int, samples: int) -> dict:
    import torch

    from mobipush.experiments import run_episode
    from mobipush.registry import make_controller

    torch.set_num_threads(1)
    controller = make_controller("mppi", samples=samples)
    return run_episode(controller, goal, seed, name="mppi").metrics()


def over_ros(goal, seed: int, samples: int, data: Path, rate: float, limits_profile: str, ros: int = 1) -> dict:
    from mobipush.ros.sim_push import run_ros_sim

    run = run_ros_sim(goal, data, seed=seed, samples=samples, rate=rate, profile=limits_profile, ros=ros)
    return run.result.metrics() | {"latency": run.latency_summary(), "latencies_s": run.latencies.tolist(),
                                   "state_times_s": run.state_times.tolist()}


def summarise(records: list[dict]) -> dict:
    from scipy.stats import wilcoxon

    out = {}
    for where in ("in_process", "ros"):
        rows = [r[where] for r in records]
        out[where] = {"episodes": len(rows), "success": float(np.mean([r["success"] for r in rows])),
                      "accuracy_m": float(np.mean([r["accuracy"] for r in rows])),
                      "accuracy_std_m": float(np.std([r["accuracy"] for r in rows])),
                      "time_s": float(np.mean([r["time"] for r in rows]))}
    a = np.array([r["in_process"]["accuracy"] for r in records])
    b = np.array([r["ros"]["accuracy"] for r in records])
    out["paired_accuracy"] = {"mean_difference_m": float(np.mean(b - a)),
                              "wilcoxon_p": float(wilcoxon(a, b).pvalue) if len(a) > 5 and np.any(a != b) else None}
    lat = np.concatenate([np.array(r["ros"]["latencies_s"]) for r in records])
    gaps = np.concatenate([np.diff(r["ros"]["state_times_s"]) for r in records if len(r["ros"]["state_times_s"]) > 1])
    out["controller_latency"] = {"commands": int(lat.size), "median_ms": float(np.median(lat) * 1e3),
                                 "p95_ms": float(np.percentile(lat, 95) * 1e3),
                                 "p99_ms": float(np.percentile(lat, 99) * 1e3),
                                 "max_ms": float(lat.max() * 1e3), "over_100ms": int(np.sum(lat > 0.1)),
                                 "skipped_states": int(np.sum(gaps > 0.15))}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=10000)
    parser.add_argument("--goals", default="3,0 4,2")
    parser.add_argument("--samples", type=int, default=256)
    parser.add_argument("--rate", type=float, default=1.0, help="simulated seconds per wall second over ROS")
    parser.add_argument("--profile", default="sim")
    parser.add_argument("--ros", type=int, default=1, choices=(1, 2), help="ROS 1 (roscore) or ROS 2 (DDS)")
    parser.add_argument("--out", type=Path, default=Path("results/ros/fidelity"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    episodes_file = args.out / "episodes.jsonl"
    done = {}
    if episodes_file.is_file():
        for line in episodes_file.read_text().splitlines():
            record = json.loads(line)
            done[(tuple(record["goal"]), record["seed"])] = record
    goals = [tuple(float(v) for v in g.split(",")) for g in args.goals.split()]
    todo = [(g, s) for g in goals for s in range(args.first_seed, args.first_seed + args.seeds)]
    started = time.time()
    for i, (goal, seed) in enumerate(todo):
        if (goal, seed) not in done:
            record = {"goal": list(goal), "seed": seed, "in_process": in_process(goal, seed, args.samples),
                      "ros": over_ros(goal, seed, args.samples, args.out / "data", args.rate, args.profile,
                                            args.ros), **commit_record()}
            with episodes_file.open("a") as f:
                f.write(json.dumps(record) + "\n")
            done[(goal, seed)] = record
        r = done[(goal, seed)]
        print(f"[{i + 1}/{len(todo)}] goal {goal} seed {seed}: in-process {r['in_process']['accuracy']:.3f} m "
              f"{r['in_process']['stop_reason']}, ROS {r['ros']['accuracy']:.3f} m {r['ros']['stop_reason']} "
              f"({time.time() - started:.0f} s)", flush=True)
    records = [done[k] for k in todo]
    summary = {"command": " ".join([Path(sys.executable).name, *sys.argv]),
               **commit_record(),
               "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
               "settings": {"samples": args.samples, "rate": args.rate, "profile": args.profile, "goals": goals,
                            "ros": args.ros,
                            "seeds": [args.first_seed, args.first_seed + args.seeds - 1]},
               **summarise(records)}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps({k: v for k, v in summary.items() if k not in ("command",)}, indent=2))


if __name__ == "__main__":
    main()
