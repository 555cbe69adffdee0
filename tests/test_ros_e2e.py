"""End to end over a real roscore (design.md section 7): the simulated lab, the estimator, the controller and the
data saver as separate processes on a private master port; every process the tests start is stopped by PID.

Skipped where ROS 1 is not installed (scripts/setup-ros.sh); CI sets MOBIPUSH_REQUIRE_ROS=1, which turns the
skip into a failure.
"""

import json
import os
import signal
import sys
import time
from pathlib import Path

import pytest
from _cli import run_cli

from mobipush.data import Dataset
from mobipush.ros.stack import RosStack, descendants, ros_available

PROBLEM = ros_available()
if PROBLEM is not None and os.environ.get("MOBIPUSH_REQUIRE_ROS") == "1":
    raise RuntimeError(f"MOBIPUSH_REQUIRE_ROS=1 but {PROBLEM}")
pytestmark = pytest.mark.skipif(PROBLEM is not None, reason=f"ROS 1 not available: {PROBLEM}")

PROBE = Path(__file__).with_name("ros_probe.py")


def processes_mentioning(text: str) -> list[int]:
    found = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            if text.encode() in cmdline.read_bytes():
                found.append(int(cmdline.parent.name))
        except OSError:
            continue
    return [pid for pid in found if pid != os.getpid()]


def probe_error(folder: Path) -> str:
    path = folder / "error.json"
    return path.read_text() if path.exists() else ""


def test_ros_sim_pushes_the_box_and_stops_everything(tmp_path):
    out = tmp_path / "data"
    # half real time: the controller keeps its 10 Hz budget on a machine that other jobs load (a CI run once
    # lost this push in real time while its own step ran slow)
    proc = run_cli("ros-sim", "--goal", "3,0", "--seed", "0", "--out", str(out), "--rate", "0.5", "--json",
                   timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(proc.stdout.splitlines()[-1])
    assert report["success"] and report["accuracy"] < 0.2, (report["stop_reason"], report["accuracy"],
                                                             report["controller_latency"])
    assert report["controller_latency"]["commands"] > 20
    data = Dataset.open(out)  # the data saver's dataset, as `mobipush train` reads it
    assert data.episodes == [0] and data.num_rows == report["steps"] + 1
    assert (out / "bags" / "episode-000000.bag").is_file()
    from mobipush.ros.bags import ImportConfig, import_bags  # the MCAP copy reads back as the same push

    again = import_bags([out / "bags" / "episode-000000-mcap"], tmp_path / "imported",
                        ImportConfig(limits="sim", position_std=0.002, angle_std=0.0087))
    imported = Dataset.open(tmp_path / "imported").arrays()
    assert again["episodes"] == 1 and abs(imported["object"][-1, 0] - data.arrays()["object"][-1, 0]) < 0.02
    assert processes_mentioning(str(out)) == []  # no node of the stack is left running


def test_watchdog_and_command_timeout_over_ros(tmp_path):
    """Stop the mocap mid-push: cmd_vel is zero within 0.3 s. Kill the controller: the base stops by its timeout."""
    with RosStack(log_dir=tmp_path / "logs") as ros:
        # at half real time, so a loaded machine still delivers messages well inside the 0.3 s being checked
        lab = ros.launch("sim_lab.launch", goal="4,2", seed=1, out=str(tmp_path / "data"), timeout=60.0,
                         exit_when_saved="false", rate=0.5)
        probe = ros.spawn([sys.executable, str(PROBE), str(tmp_path)], "probe")
        deadline = time.monotonic() + 180
        while not (tmp_path / "watchdog.json").exists():
            assert probe.poll() is None, probe_error(tmp_path)
            assert lab.poll() is None and time.monotonic() < deadline, "the lab stopped or took too long"
            time.sleep(0.1)
        watchdog = json.loads((tmp_path / "watchdog.json").read_text())
        assert watchdog["zero_delay"] is not None and watchdog["zero_delay"] <= 0.3, watchdog
        assert watchdog["nonzero_while_stale"] == 0, watchdog
        controllers = [pid for pid in descendants(lab.pid)
                       if b"push_controller" in Path(f"/proc/{pid}/cmdline").read_bytes()]
        assert len(controllers) == 1
        os.kill(controllers[0], signal.SIGKILL)  # no clean shutdown, no last zero command
        (tmp_path / "killed").touch()
        assert ros.wait(probe, 60) == 0, probe_error(tmp_path)
        stop = json.loads((tmp_path / "timeout.json").read_text())
        assert 0.4 <= stop["stop_delay"] <= 0.5 + 0.05, stop  # the bridge's 0.5 s command timeout (+ one slice)
        started = [lab.pid, *descendants(lab.pid)]
    assert all(not Path(f"/proc/{pid}").exists() or b" Z " in Path(f"/proc/{pid}/stat").read_bytes() for pid in started)


def test_corridor_planner_node_publishes_costmap_corridor_and_path(tmp_path):
    with RosStack(log_dir=tmp_path / "logs") as ros:
        ros.node("corridor_planner", "corridor_planner", source="scene", scene="clutter-turn")
        probe = ros.spawn([sys.executable, str(PROBE), str(tmp_path), "corridor"], "probe")
        assert ros.wait(probe, 120) == 0
    report = json.loads((tmp_path / "corridor.json").read_text())
    assert report["topics"] == ["corridor", "costmap", "path"], report
    assert report["costmap_cells"] > 10_000 and 0 in report["corridor_values"] and 100 in report["corridor_values"]
    assert abs(report["path_start"][0]) < 0.3 and abs(report["path_end"][0] - 7.5) < 0.3  # object to the goal


def test_launch_files_name_the_nodes_of_figure_4_8(tmp_path):
    import subprocess

    from mobipush.ros.stack import launch_file, package_dir

    env = {**os.environ, "ROS_PACKAGE_PATH": str(package_dir()), "ROS_HOME": str(tmp_path)}
    nodes = {}
    for name, args in (("lab.launch", []), ("sim_lab.launch", ["scene:=clutter-turn", "corridor_from:=scan"])):
        proc = subprocess.run(["roslaunch", "--nodes", str(launch_file(name)), *args], capture_output=True, text=True,
                              env=env, timeout=120)
        assert proc.returncode == 0, proc.stderr
        nodes[name] = set(proc.stdout.split())
    assert nodes["lab.launch"] == {"/state_estimator", "/push_controller", "/data_saver"}
    mine = tmp_path / "mine.yaml"
    mine.write_text("push_controller:\n  samples: 128\n  model: /lab/models/box-real\n")
    proc = subprocess.run(["roslaunch", "--dump-params", str(launch_file("lab.launch")), f"params:={mine}"],
                          capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "/push_controller/model: /lab/models/box-real" in proc.stdout  # a lab's own YAML wins over the profile
    assert "/push_controller/samples: 128" in proc.stdout and "limits: real" in proc.stdout
    assert nodes["sim_lab.launch"] == {"/sim_bridge", "/state_estimator", "/push_controller", "/corridor_planner",
                                       "/data_saver"}
