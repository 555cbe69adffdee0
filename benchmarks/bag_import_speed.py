"""How fast `import-bag` reads a long recording: a 10-minute MCAP bag of two 120 Hz PoseStamped topics and 10 Hz
Twist commands (a robot pushing a box back and forth), written here with rosbags, then imported; the wall time of
each phase and the whole.

    python benchmarks/bag_import_speed.py --minutes 10 --out results/bags/import-speed.json
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from dataclasses import asdict
from pathlib import Path

from mobipush.core.source import commit_record


def write_bag(path: Path, minutes: float, rate: float = 120.0) -> int:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    T = store.types
    pose_t, twist_t = "geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/Twist"
    count = 0
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        robot = writer.add_connection("/mocap_node/robot/pose", pose_t, typestore=store)
        obj = writer.add_connection("/mocap_node/object/pose", pose_t, typestore=store)
        cmd = writer.add_connection("/cmd_vel", twist_t, typestore=store)
        for k in range(int(minutes * 60 * rate)):
            t = 1000.0 + k / rate
            x = 1.5 * math.sin(0.05 * (t - 1000.0))  # back and forth along x
            for conn, offset in ((robot, -0.66), (obj, 0.0)):
                stamp = T["builtin_interfaces/msg/Time"](sec=int(t), nanosec=int(round((t % 1) * 1e9)))
                msg = T[pose_t](header=T["std_msgs/msg/Header"](stamp=stamp, frame_id="world"),
                                pose=T["geometry_msgs/msg/Pose"](
                                    position=T["geometry_msgs/msg/Point"](x=x + offset, y=0.0, z=0.0),
                                    orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
                writer.write(conn, int(t * 1e9), store.serialize_cdr(msg, pose_t))
                count += 1
            if k % int(rate / 10) == 0:
                v = 0.075 * math.cos(0.05 * (t - 1000.0))
                msg = T[twist_t](linear=T["geometry_msgs/msg/Vector3"](x=max(v, 0.0), y=0.0, z=0.0),
                                 angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0))
                writer.write(cmd, int(t * 1e9), store.serialize_cdr(msg, twist_t))
                count += 1
    return count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--out", type=Path, default=Path("results/bags/import-speed.json"))
    args = parser.parse_args()
    from mobipush.core.cpu import cpu_info
    from mobipush.ros.bags import ImportConfig, bag_rows, import_bags, read_bag

    work = Path(tempfile.mkdtemp(prefix="mobipush-bag-speed-"))
    bag = work / "long"
    started = time.perf_counter()
    messages = write_bag(bag, args.minutes)
    written = time.perf_counter() - started
    config = ImportConfig(limits="real")
    started = time.perf_counter()
    streams = read_bag(bag, config)
    read_s = time.perf_counter() - started
    started = time.perf_counter()
    rows = bag_rows(streams, config)
    rows_s = time.perf_counter() - started
    started = time.perf_counter()
    manifest = import_bags([bag], work / "ds", config)
    total_s = time.perf_counter() - started
    result = {"command": " ".join([Path(sys.executable).name, *sys.argv]),
              **commit_record(),
              "cpu": {**asdict(cpu_info()), "family": cpu_info().family},
              "settings": {"minutes": args.minutes, "pose_rate_hz": 120, "command_rate_hz": 10, "storage": "mcap"},
              "messages": messages, "rows": len(rows["step"]), "episodes": manifest["episodes"],
              "write_s": round(written, 2), "read_s": round(read_s, 2), "rows_s": round(rows_s, 2),
              "import_s": round(total_s, 2), "target_s": 10.0, "within_target": total_s < 10.0}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
