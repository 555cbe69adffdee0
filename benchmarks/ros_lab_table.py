"""Table 5.6's analogue over ROS: the thesis-lab scene (the 9.0 x 4.0 m lab with its obstacle, the real limits),
pushed through the nodes of Figure 4.8 on the simulated lab, paired with the same seeds run in process.

For each controller, goal and seed: one push through ``mobipush.ros.sim_push.run_ros_sim`` (ROS 2 by default:
sim_bridge with motion-capture noise at 120 Hz, the UKF estimator, the controller node planning its corridor on
the scene, the data saver; the result read back from the recorded dataset), beside the in-process record of the
same seed from a suite folder (``mobipush bench --suite thesis-lab --block evaluation`` writes
``results/evaluation/thesis-lab``). Every push record carries its provenance; the run resumes from ``--out``.

    python benchmarks/ros_lab_table.py --seeds 30 --first-seed 100000 --out results/ros2/thesis-lab

The controller node stops a push on a collision its estimated poses show with the scene's obstacles (its
``collision_stop`` parameter, on with a scene since f1e00dc2; each push record says ``collision_stop``), as an
in-process push stops on one; pushes recorded before it went on against the obstacle.

Real time: a push takes its simulated time (20-40 s at the real limits) plus the nodes' start, so 30 seeds x 2
goals x 2 controllers is 75-95 min on a quiet machine (95 min at 8785d9ce); run it on one (the controller keeps its
10 Hz only there).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from mobipush.core.source import commit_record
from mobipush.experiments.provenance import current_provenance
from mobipush.experiments.report import paired_bootstrap_ci

SCENE = "thesis-lab"
GOALS = ((5.5, 0.0), (5.5, 2.0))


def in_process_records(folder: Path) -> dict[tuple, dict]:
    """The suite folder's records by (controller, goal, seed)."""
    records = {}
    for file in sorted((folder / "episodes").glob("*.json")):
        r = json.loads(file.read_text())
        records[(r["controller"], tuple(r["goal"]), r["seed"])] = r
    return records


def over_ros(controller: str, goal, seed: int, data: Path, samples: int, rate: float, ros: int) -> dict:
    from mobipush.ros.sim_push import run_ros_sim

    run = run_ros_sim(goal, data, seed=seed, controller=controller, scene=SCENE, samples=samples, profile="real",
                      rate=rate, ros=ros)
    return run.result.metrics() | {"latency": run.latency_summary()}


def summarise(pushes: list[dict], in_process: dict[tuple, dict]) -> dict:
    """Per controller and goal: success, accuracy, time and path lengths over ROS and in process, and the paired
    accuracy difference (ROS minus in process) where both succeeded."""
    out: dict = {}
    for controller in sorted({p["controller"] for p in pushes}):
        for goal in [*GOALS, None]:
            mine = [p for p in pushes if p["controller"] == controller and (goal is None or tuple(p["goal"]) == goal)]
            if not mine:
                continue
            row = {}
            for where, rows in (("ros", [p["ros"] for p in mine]),
                                ("in_process", [in_process.get((controller, tuple(p["goal"]), p["seed"]))
                                                for p in mine])):
                rows = [r for r in rows if r is not None]
                won = [r for r in rows if r["success"]]
                row[where] = {"episodes": len(rows), "success": len(won) / len(rows) if rows else None,
                              **{k: float(np.mean([r[k] for r in won])) if won else None
                                 for k in ("accuracy", "time", "path_length_object", "path_length_robot")},
                              "collisions": sum(r["stop_reason"] == "collision" for r in rows)}
            pairs = [(p["ros"]["accuracy"], in_process[(controller, tuple(p["goal"]), p["seed"])]["accuracy"])
                     for p in mine if p["ros"]["success"] and (controller, tuple(p["goal"]), p["seed"]) in in_process
                     and in_process[(controller, tuple(p["goal"]), p["seed"])]["success"]]
            d = np.array([a - b for a, b in pairs])
            row["paired_accuracy_ros_minus_in_process"] = (
                {"pairs": len(d), "mean_m": float(d.mean()), "ci_m": list(paired_bootstrap_ci(d))} if len(d) else None)
            out[f"{controller} {'all' if goal is None else f'({goal[0]:g}, {goal[1]:g})'}"] = row
    return out


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=30)
    parser.add_argument("--first-seed", type=int, default=100000)
    parser.add_argument("--controllers", default="mppi,adaptive")
    parser.add_argument("--goals", default="5.5,0 5.5,2", help="of the scene's two")
    parser.add_argument("--samples", type=int, default=256)
    parser.add_argument("--rate", type=float, default=1.0, help="simulated seconds per wall second over ROS")
    parser.add_argument("--ros", type=int, default=2, choices=(1, 2))
    parser.add_argument("--in-process", type=Path, default=Path("results/evaluation/thesis-lab"),
                        help="the suite folder with the same seeds run in process")
    parser.add_argument("--out", type=Path, default=Path("results/ros2/thesis-lab"))
    args = parser.parse_args(argv)
    goals = [tuple(float(v) for v in g.split(",")) for g in args.goals.split()]
    if any(g not in GOALS for g in goals):
        parser.error(f"--goals: the scene's goals are {GOALS}")
    args.out.mkdir(parents=True, exist_ok=True)
    pushes_file = args.out / "pushes.jsonl"
    done = {}
    if pushes_file.is_file():
        for line in pushes_file.read_text().splitlines():
            p = json.loads(line)
            done[(p["controller"], tuple(p["goal"]), p["seed"])] = p
    todo = [(c, g, s) for c in args.controllers.split(",") for g in goals
            for s in range(args.first_seed, args.first_seed + args.seeds)]
    started = time.time()
    for i, key in enumerate(todo):
        if key not in done:
            controller, goal, seed = key
            push = {"controller": controller, "goal": list(goal), "seed": seed, "scene": SCENE,
                    "ros": over_ros(controller, goal, seed, args.out / "data", args.samples, args.rate, args.ros),
                    "collision_stop": True, "provenance": current_provenance()}
            with pushes_file.open("a") as f:
                f.write(json.dumps(push) + "\n")
            done[key] = push
        r = done[key]["ros"]
        print(f"[{i + 1}/{len(todo)}] {key}: {r['stop_reason']} {r['accuracy']:.3f} m {r['time']:.1f} s "
              f"({time.time() - started:.0f} s)", flush=True)
    summary = {"command": " ".join(["python", *sys.argv]), **commit_record(), "provenance": current_provenance(),
               "settings": {"scene": SCENE, "profile": "real", "samples": args.samples, "rate": args.rate,
                            "ros": args.ros, "seeds": [args.first_seed, args.first_seed + args.seeds - 1]},
               "rows": summarise([done[k] for k in todo], in_process_records(args.in_process))}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary["rows"], indent=2))
    return summary


if __name__ == "__main__":
    main()
