"""The push controller node's latency over a 60 s push on the simulated lab, against the same controller's
in-process step, in one run: unpinned (the OS schedules all nodes) and pinned (``--pin-cpus``: the controller
alone on CPU 0, the bridge, estimator and saver on the other cores).

Latency = state in to ``cmd_vel`` out inside the node; "act" = the controller's own share of it ("act_cpu": the
CPU time of the acting thread, less than "act" by the time other processes took its core); the share against the
in-process step = the median mocap-to-command latency less the mean of the in-process step's medians timed back to
back before and after the ROS runs ("share_vs_in_process_10hz": less the in-process step timed at the 10 Hz
control rate, as the node runs it); a missed
deadline = a latency over the 0.1 s control period or a state the controller never answered (a gap of more
than 0.15 s between the states it answered).

    python benchmarks/ros_latency.py --samples 256 --out results/ros/latency.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np

from mobipush.core.cpu import cpu_info
from mobipush.core.source import commit_record
from mobipush.speed import ros_latency, step_speed


def in_process_step_ms(samples: int, steps: int = 60, period: float = 0.0) -> dict:
    """The controller's step in this process on one thread (:func:`mobipush.speed.step_speed`): back to back, or one
    step every ``period`` seconds (on the AVX2 EPYC 2-3 ms slower at 10 Hz than back to back)."""
    return step_speed(samples, steps, period)


def over_ros(samples: int, pin: bool, duration: float, ros: int = 1) -> dict:
    """The node's latency over a push (:func:`mobipush.speed.ros_latency`)."""
    return ros_latency(samples, duration, ros, pin)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=256)
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--ros", type=int, default=1, choices=(1, 2), help="ROS 1 (roscore) or ROS 2 (DDS)")
    parser.add_argument("--pinned", choices=("both", "no", "yes"), default="both")
    parser.add_argument("--out", type=Path, default=Path("results/ros/latency.json"))
    args = parser.parse_args()
    result = {"command": " ".join([Path(sys.executable).name, *sys.argv]),
              **commit_record(),
              "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, torch 1 thread",
              "cpu": {**asdict(cpu_info()), "family": cpu_info().family},
              "settings": {"samples": args.samples, "duration_s": args.duration, "goal": [40.0, 0.0], "seed": 10000,
                           "ros": args.ros,
                           "nodes": "sim_bridge (125 Hz mocap), state_estimator, push_controller, data_saver" +
                                    (", roscore" if args.ros == 1 else " (DDS on localhost)")}}
    result["in_process_step"] = in_process_step_ms(args.samples)
    result["in_process_step_10hz"] = in_process_step_ms(args.samples, period=0.1)
    print("in-process step", result["in_process_step"], "at 10 Hz", result["in_process_step_10hz"], flush=True)
    runs = {"both": (("ros_unpinned", False), ("ros_pinned", True)), "no": (("ros_unpinned", False),),
            "yes": (("ros_pinned", True),)}[args.pinned]
    for name, pin in runs:
        result[name] = over_ros(args.samples, pin, args.duration, args.ros)
        print(name, result[name], flush=True)
    result["in_process_step_after"] = in_process_step_ms(args.samples)
    step = float(np.mean([result["in_process_step"]["median_ms"], result["in_process_step_after"]["median_ms"]]))
    paced = result["in_process_step_10hz"]["median_ms"]
    for name, _ in runs:  # the definition: median mocap-to-command latency less the in-process step's median
        if "mocap_to_cmd_median_ms" in result[name]:
            result[name]["share_vs_in_process_ms"] = result[name]["mocap_to_cmd_median_ms"] - step
            result[name]["share_vs_in_process_10hz_ms"] = result[name]["mocap_to_cmd_median_ms"] - paced
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
