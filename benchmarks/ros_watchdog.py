"""How fast the robot stops over ROS: the controller's watchdog after a mocap loss, the base's command timeout
after the controller dies. The scenario of tests/test_ros_e2e.py, repeated on several seeds at real time.

For each seed: the simulated lab pushes the box to (4, 2); 2.5 s in, the mocap stops for 1 s (the delay from
the last pose to the first zero ``cmd_vel`` is measured in simulated time), the push resumes, then the
controller is killed with SIGKILL (the delay from its last ``cmd_vel`` to the base applying zero).

    python benchmarks/ros_watchdog.py --runs 5 --out results/ros/watchdog.json
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mobipush.core.source import commit_record

PROBE = Path(__file__).resolve().parents[1] / "tests" / "ros_probe.py"


def one_run(seed: int, rate: float) -> dict:
    from mobipush.ros.stack import RosStack, descendants

    work = Path(tempfile.mkdtemp(prefix="mobipush-watchdog-"))
    with RosStack(log_dir=work / "logs") as ros:
        lab = ros.launch("sim_lab.launch", goal="4,2", seed=seed, out=str(work / "data"), timeout=60.0,
                         exit_when_saved="false", rate=rate)
        probe = ros.spawn([sys.executable, str(PROBE), str(work)], "probe")
        deadline = time.monotonic() + 180
        while not (work / "watchdog.json").exists():
            if probe.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"seed {seed}: the probe failed; see {work}")
            time.sleep(0.05)
        controllers = [p for p in descendants(lab.pid) if b"push_controller" in Path(f"/proc/{p}/cmdline").read_bytes()]
        os.kill(controllers[0], signal.SIGKILL)
        (work / "killed").touch()
        if ros.wait(probe, 60) != 0:
            raise RuntimeError(f"seed {seed}: the probe failed after the kill; see {work}")
    return {"seed": seed, **json.loads((work / "watchdog.json").read_text()),
            **json.loads((work / "timeout.json").read_text())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--first-seed", type=int, default=1)
    parser.add_argument("--rate", type=float, default=1.0)
    parser.add_argument("--out", type=Path, default=Path("results/ros/watchdog.json"))
    args = parser.parse_args()
    runs = []
    for seed in range(args.first_seed, args.first_seed + args.runs):
        runs.append(one_run(seed, args.rate))
        print(f"seed {seed}: zero cmd_vel {runs[-1]['zero_delay'] * 1e3:.0f} ms after the last pose, "
              f"base stopped {runs[-1]['stop_delay'] * 1e3:.0f} ms after the last command", flush=True)
    zero = np.array([r["zero_delay"] for r in runs])
    stop = np.array([r["stop_delay"] for r in runs])
    summary = {"command": " ".join([Path(sys.executable).name, *sys.argv]),
               **commit_record(),
               "settings": {"rate": args.rate, "stale_timeout_s": 0.25, "watchdog_hz": 50, "command_timeout_s": 0.5},
               "watchdog_zero_delay_ms": {"median": float(np.median(zero) * 1e3), "max": float(zero.max() * 1e3)},
               "nonzero_commands_while_stale": int(sum(r["nonzero_while_stale"] for r in runs)),
               "base_stop_delay_ms": {"median": float(np.median(stop) * 1e3), "max": float(stop.max() * 1e3)},
               "runs": runs}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps({k: v for k, v in summary.items() if k != "runs"}, indent=2))


if __name__ == "__main__":
    main()
