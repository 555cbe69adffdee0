"""The real-robot workflow of section 5.2, end to end on the simulated lab (a Table 5.5 analogue, NOT a real robot).

1. collect: push episodes over ROS with the real profile (0.3 m/s, 0.3 rad/s) and mocap noise (2 mm, 0.5 deg at
   120 Hz): the shipped MPPI pushes the box to random goals ahead of it, as the thesis drove push trajectories in
   the lab; the data saver records each episode's ROS 1 bag;
2. import: ``mobipush import-bag`` turns the bags into a dataset (UKF velocities, contact flag, 10 Hz);
3. train: the Table 5.4 model (6 members, 3 layers of 128, batch 64, lr 5e-4) with ``mobipush train``;
4. evaluate: its 20-step error on the test split (``mobipush evaluate-model``, Figure 5.5);
5. push: over ROS with that model and the real profile to the six goals of Figure 4.6, the same seeds for each.

Each stage keeps what it finished (rerun the command to continue). Results: ``OUT/summary.json`` and ``OUT/table.md``;
each push in ``OUT/pushes.jsonl`` names the commit it ran at. ``--push-only`` runs stage 5 alone with the model
already in ``OUT/model`` (a rerun of the pushes under a later commit, without collecting and training again).

    python benchmarks/ros_lab_workflow.py --collect 40 --seeds 3 --out results/ros/lab-workflow
    python benchmarks/ros_lab_workflow.py --push-only --seeds 3 --out results/ros/lab-workflow
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from mobipush.core.source import commit_record

GOALS = ((3.0, 0.0), (2.0, 1.0), (4.0, 2.0), (5.5, 2.0), (3.0, -1.0), (3.0, -1.5))
THESIS_TABLE_5_5 = {  # success, accuracy [m], time [s] of the real robot (thesis Table 5.5, 11 runs per goal)
    (3.0, 0.0): (1.0, 0.25, 14.4), (2.0, 1.0): (1.0, 0.31, 15.4), (4.0, 2.0): (0.82, 0.36, 21.6),
    (5.5, 2.0): (0.91, 0.42, 27.5), (3.0, -1.0): (0.91, 0.31, 14.7), (3.0, -1.5): (0.91, 0.34, 15.3)}


def cli(*args: str) -> dict:
    proc = subprocess.run([sys.executable, "-m", "mobipush.cli", *args, "--json"], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"mobipush {' '.join(args)} failed: {proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def collection_goal(seed: int) -> tuple[float, float]:
    rng = np.random.default_rng([seed, 55])
    distance, heading = rng.uniform(1.5, 3.5), rng.uniform(-math.radians(40), math.radians(40))
    return round(distance * math.cos(heading), 3), round(distance * math.sin(heading), 3)


def stage_collect(out: Path, episodes: int, first_seed: int, ros: int = 1) -> None:
    raw = out / "collected"
    done = len(list((raw / "shards").glob("episode-*.parquet"))) if (raw / "shards").is_dir() else 0
    for k in range(done, episodes):
        seed = first_seed + k
        goal = collection_goal(seed)
        r = cli("ros-sim", "--goal", f"{goal[0]},{goal[1]}", "--seed", str(seed), "--profile", "real", "--out", str(raw),
                "--ros", str(ros))
        print(f"collect {k + 1}/{episodes}: seed {seed} goal {goal} -> {r['stop_reason']} {r['accuracy']:.2f} m, "
              f"{r['steps']} steps", flush=True)


def stage_import(out: Path, ros: int = 1) -> dict:
    data = out / "imported"
    if (data / "manifest.json").is_file():
        return json.loads((data / "manifest.json").read_text())
    bags = sorted((out / "collected" / "bags").glob("episode-*.bag" if ros == 1 else "episode-*-mcap"))
    return cli("import-bag", *map(str, bags), "--out", str(data), "--limits", "real", "--cmd-topic", "/cmd_vel",
               "--position-std", "0.002", "--angle-std", "0.0087")


def stage_train(out: Path) -> dict:
    model = out / "model"
    if (model / "metrics.json").is_file():
        return json.loads((model / "metrics.json").read_text())
    metrics = cli("train", "--data", str(out / "imported"), "--out", str(model), "--members", "6", "--layers", "3",
                  "--width", "128", "--batch-size", "64", "--lr", "0.0005")
    (model / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    return metrics


def stage_push(out: Path, seeds: int, first_seed: int, ros: int = 1) -> list[dict]:
    records_file = out / "pushes.jsonl"
    records = [json.loads(line) for line in records_file.read_text().splitlines()] if records_file.is_file() else []
    done = {(tuple(r["goal"]), r["seed"]) for r in records}
    for goal in GOALS:
        for seed in range(first_seed, first_seed + seeds):
            if (goal, seed) in done:
                continue
            r = cli("ros-sim", "--goal", f"{goal[0]},{goal[1]}", "--seed", str(seed), "--profile", "real",
                    "--model", str(out / "model"), "--out", str(out / "pushes"), "--ros", str(ros))
            r = {**r, **commit_record()}
            records.append(r)
            with records_file.open("a") as f:
                f.write(json.dumps(r) + "\n")
            print(f"push {goal} seed {seed}: {r['stop_reason']} {r['accuracy']:.3f} m {r['time']:.1f} s", flush=True)
    return records


def table(records: list[dict]) -> tuple[str, dict]:
    lines = ["| goal | success | accuracy [m] | time [s] | path O [m] | path R [m] | thesis real (success, acc, time) |",
             "|---|---|---|---|---|---|---|"]
    per_goal = {}
    for goal in GOALS:
        rows = [r for r in records if tuple(r["goal"]) == goal]
        if not rows:
            continue
        acc = np.array([r["accuracy"] for r in rows])
        t = np.array([r["time"] for r in rows])
        po, pr = np.array([r["path_length_object"] for r in rows]), np.array([r["path_length_robot"] for r in rows])
        success = float(np.mean([r["success"] for r in rows]))
        per_goal[str(goal)] = {"episodes": len(rows), "success": success, "accuracy": float(acc.mean()),
                               "time": float(t.mean())}
        thesis = THESIS_TABLE_5_5[goal]
        lines.append(f"| ({goal[0]:g}, {goal[1]:g}) | {success:.2f} | {acc.mean():.3f} ± {acc.std():.3f} | "
                     f"{t.mean():.1f} ± {t.std():.1f} | {po.mean():.2f} | {pr.mean():.2f} | "
                     f"{thesis[0]:.2f}, {thesis[1]:.2f}, {thesis[2]:.1f} |")
    return "\n".join(lines), per_goal


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--collect", type=int, default=40, help="episodes collected over ROS")
    parser.add_argument("--collect-seed", type=int, default=30000)
    parser.add_argument("--seeds", type=int, default=3, help="pushes per goal")
    parser.add_argument("--first-seed", type=int, default=10000)
    parser.add_argument("--ros", type=int, default=1, choices=(1, 2), help="ROS 1 (roscore) or ROS 2 (DDS)")
    parser.add_argument("--out", type=Path, default=Path("results/ros/lab-workflow"))
    parser.add_argument("--push-only", action="store_true", help="stage 5 alone, with the model in OUT/model")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.time()
    if args.push_only:
        if not (args.out / "model" / "metrics.json").is_file():
            parser.error(f"--push-only needs a trained model in {args.out / 'model'} (run the whole workflow first)")
        earlier = json.loads((args.out / "summary.json").read_text()) if (args.out / "summary.json").is_file() else {}
        imported, evaluation = earlier.get("imported", {}), earlier.get("evaluation")
        trained = json.loads((args.out / "model" / "metrics.json").read_text())
    else:
        stage_collect(args.out, args.collect, args.collect_seed, args.ros)
        imported = stage_import(args.out, args.ros)
        trained = stage_train(args.out)
        evaluation = cli("evaluate-model", "--model", str(args.out / "model"), "--data", str(args.out / "imported"),
                         "--plot", str(args.out / "model-error.png"))
    records = stage_push(args.out, args.seeds, args.first_seed, args.ros)
    markdown, per_goal = table(records)
    summary = {"command": " ".join([Path(sys.executable).name, *sys.argv]),
               **commit_record(),
               "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
               "label": "simulated lab (MuJoCo behind ROS), not a real robot",
               "settings": {"collect_episodes": args.collect, "collect_seeds": [args.collect_seed,
                                                                                 args.collect_seed + args.collect - 1],
                            "profile": "real", "ros": args.ros, "push_only": args.push_only,
                            "push_seeds": [args.first_seed, args.first_seed + args.seeds - 1],
                            "model": "6 members x 3 layers x 128, batch 64, lr 5e-4 (Table 5.4)"},
               "imported": {k: imported.get(k) for k in ("episodes", "samples", "rows_passing_filters")},
               "training": trained, "evaluation": evaluation,
               "overall": {"episodes": len(records), "success": float(np.mean([r["success"] for r in records])),
                           "accuracy": float(np.mean([r["accuracy"] for r in records])),
                           "time": float(np.mean([r["time"] for r in records]))},
               "per_goal": per_goal, "wall_s": round(time.time() - started)}
    if args.push_only:  # the data and the model are the earlier run's
        summary["settings"].update({k: v for k, v in earlier.get("settings", {}).items() if k.startswith("collect")})
        summary["model_from_commit"] = earlier.get("commit")
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    (args.out / "table.md").write_text(f"Simulated lab over ROS {args.ros} (not a real robot): Table 5.5 analogue\n\n"
                                       + markdown + "\n")
    print(markdown)
    print(json.dumps(summary["overall"]))


if __name__ == "__main__":
    main()
