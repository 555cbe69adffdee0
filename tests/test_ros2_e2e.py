"""ROS 2 Jazzy end to end over DDS on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST), each test on a
DDS domain of its own: a push scored from the recorded data, a plain rclpy client's goal, the watchdog, the base's
command timeout after SIGKILL, and the lifecycle. Every process is stopped by its PID.

Needs the ``ros2`` extra (the README's test command installs it). They skip without it, except under
MOBIPUSH_REQUIRE_ROS=1 (CI), where a missing ROS 2 fails.
"""

import json
import os
import signal
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest
from _cli import run_cli

from mobipush.data import Dataset
from mobipush.ros.processes import descendants
from mobipush.ros.stack2 import ros2_available

PROBLEM = ros2_available()
if PROBLEM is not None and os.environ.get("MOBIPUSH_REQUIRE_ROS") == "1":
    raise RuntimeError(f"MOBIPUSH_REQUIRE_ROS=1 but {PROBLEM}")
pytestmark = pytest.mark.skipif(PROBLEM is not None, reason=f"ROS 2 not available: {PROBLEM}")

PROBE = Path(__file__).with_name("ros2_probe.py")
_DOMAINS = iter(range(150, 232))


def domain() -> int:
    """A DDS domain for one test (150-231, apart from ros-sim's private 1-101 and the default 0)."""
    return next(_DOMAINS) if os.environ.get("PYTEST_XDIST_WORKER") is None else 150 + os.getpid() % 80


def probe_error(folder: Path) -> str:
    path = folder / "error.json"
    return path.read_text() if path.exists() else ""


def alive(pid: int) -> bool:
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and " Z " not in stat.read_text()


def wait_for_file(path: Path, procs, timeout: float) -> dict:
    deadline = time.monotonic() + timeout
    while not path.exists():
        for name, proc in procs.items():
            assert proc.poll() is None, f"{name} exited with {proc.returncode}: {probe_error(path.parent)}"
        assert time.monotonic() < deadline, f"no {path.name} after {timeout:g} s"
        time.sleep(0.1)
    time.sleep(0.1)
    return json.loads(path.read_text())


def test_ros2_sim_pushes_the_box_and_the_mcap_bag_imports(tmp_path):
    out = tmp_path / "data"
    proc = run_cli("ros-sim", "--ros", "2", "--goal", "3,0", "--seed", "0", "--out", str(out), "--rate", "0.5",
                   "--json", timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(proc.stdout.splitlines()[-1])
    assert report["success"] and report["accuracy"] < 0.2, (report["stop_reason"], report["accuracy"])
    assert report["controller_latency"]["commands"] > 20
    data = Dataset.open(out)  # success above is scored from this: the data saver's recording
    assert data.episodes == [0] and data.num_rows == report["steps"] + 1
    bag = out / "bags" / "episode-000000-mcap"
    assert (bag / "metadata.yaml").is_file() and list(bag.glob("*.mcap"))
    imported = run_cli("import-bag", str(bag), "--out", str(tmp_path / "imported"), "--limits", "sim",
                       "--position-std", "0.002", "--angle-std", "0.0087", "--json", timeout=300)
    assert imported.returncode == 0, imported.stderr[-2000:]
    again = Dataset.open(tmp_path / "imported").arrays()
    assert abs(again["object"][-1, 0] - data.arrays()["object"][-1, 0]) < 0.02


def test_ros_lab_serves_a_plain_rclpy_client_until_ctrl_c(tmp_path):
    """`mobipush ros-lab --ros 2` runs until Ctrl-C; a client that imports rclpy and standard messages only
    (tests/ros2_probe.py, as a lab's own tool would) sends goal_pose and sees push_status reach `arrived`; Ctrl-C
    then ends the lab with exit 130 within 5 s, nothing left running, and --record's bag whole.

    The lab runs in real time, so no push is the same twice, and on a loaded machine the MPPI can stall just
    outside the shared stop's 0.09 m (results/ros2/fidelity: 3 of 10 to (3, 0); a CI run of 2026-12-23 from this
    seed, 10003: stalled at 0.105 m). This test is about the lab serving a client, so it asks ros-lab for a 0.2 m
    arrival radius, which also shows --arrival-radius reaching the controller node over ROS 2: the push ends
    `arrived`, by the arrival rule, inside 0.2 m. Placement at 0.09 m and below is tested in process
    (test_pushing.py, test_cli.py)."""
    import subprocess

    from mobipush.ros.stack2 import ros2_environment

    ident = domain()
    env = ros2_environment(ident)
    lab = subprocess.Popen([sys.executable, "-m", "mobipush.cli", "ros-lab", "--ros", "2", "--domain-id", str(ident),
                            "--seed", "10003", "--arrival-radius", "0.2",
                            "--out", str(tmp_path / "data"), "--record", str(tmp_path / "session")],
                           env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        client = subprocess.Popen([sys.executable, "-I", str(PROBE), str(tmp_path), "goal", "3", "0"], env=env,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        report = wait_for_file(tmp_path / "goal.json", {"ros-lab": lab, "client": client}, 400)
        family = [lab.pid, *descendants(lab.pid)]
        started = time.monotonic()
        lab.send_signal(signal.SIGINT)
        try:
            code = lab.wait(30)
        except subprocess.TimeoutExpired:  # where did it hang: its threads' stacks (`kill -USR1`), then stop it all
            lab.send_signal(signal.SIGUSR1)
            time.sleep(2.0)
            for pid in [*descendants(lab.pid), lab.pid]:
                if alive(pid):
                    os.kill(pid, signal.SIGKILL)
            lab.wait(10)
            pytest.fail(f"ros-lab did not stop within 30 s of Ctrl-C; its stacks and stderr: {lab.stderr.read()[-6000:]}")
        stopped_in = time.monotonic() - started
    finally:
        if lab.poll() is None:
            os.killpg(lab.pid, signal.SIGKILL)
    assert code == 130 and stopped_in < 5.0, (code, stopped_in, lab.stderr.read()[-2000:])
    time.sleep(0.5)
    assert not any(alive(pid) for pid in family)
    assert report["refused_map_frame"], report  # a goal in frame 'map' is refused, not guessed
    final = report["final"]
    assert final["state"] == "arrived" and final["stop_reason"] == "arrived" and final["distance"] < 0.2, report
    assert final["goal"] == [3.0, 0.0] and {"idle", "pushing", final["state"]} <= set(report["states"])
    assert report["keys"] == ["controller", "distance", "goal", "state", "stop_reason"]
    assert report["diagnostics"] == ["mobipush: push_controller"] and report["plans"] > 10
    assert report["most_markers"] >= 5 + 20  # robot, bumper, object, goal, plan and 20 sampled rollouts
    session = tmp_path / "session"  # --record: the whole session as one MCAP bag
    assert (session / "metadata.yaml").is_file() and list(session.glob("*.mcap"))
    assert Dataset.open(tmp_path / "data").episodes == [0]


def test_watchdog_and_command_timeout_over_ros2(tmp_path):
    """Stop the mocap mid-push: cmd_vel is zero within 0.3 s. SIGKILL the controller: the bridge stops the base
    within its command timeout."""
    from mobipush.ros.launch_plan import sim_lab_plan
    from mobipush.ros.stack2 import Ros2Stack

    with Ros2Stack(domain(), tmp_path / "logs") as ros:
        procs = ros.launch(sim_lab_plan(goal="4,2", seed="1", out=str(tmp_path / "data"), timeout="60", rate="0.5"))
        probe = ros.spawn([sys.executable, str(PROBE), str(tmp_path), "watchdog"], "probe")
        watchdog = wait_for_file(tmp_path / "watchdog.json", {**procs, "probe": probe}, 240)
        assert watchdog["zero_delay"] is not None and watchdog["zero_delay"] <= 0.3, watchdog
        assert watchdog["nonzero_while_stale"] == 0, watchdog
        os.kill(procs["push_controller"].pid, signal.SIGKILL)  # no clean shutdown, no last zero command
        (tmp_path / "killed").touch()
        assert ros.wait(probe, 90) == 0, probe_error(tmp_path)
        stop = json.loads((tmp_path / "timeout.json").read_text())
        assert 0.4 <= stop["stop_delay"] <= 0.5 + 0.05, stop  # the bridge's 0.5 s command timeout (+ one slice)
        started = [p.pid for p in ros.processes]
    assert not any(alive(pid) for pid in started)


def test_push_controller_lifecycle_transitions(tmp_path):
    """configure / activate / deactivate / cleanup / shutdown on push_controller/change_state, with the whole lab on
    stamped commands (geometry_msgs/TwistStamped, as nav2 on Jazzy sends them)."""
    from mobipush.ros.launch_plan import sim_lab_plan
    from mobipush.ros.stack2 import Ros2Stack

    plan = sim_lab_plan(goal="3,0", out=str(tmp_path / "data"), rate="0.5")
    stamped = tuple(replace(n, parameters={**n.parameters, "cmd_vel_stamped": True}) for n in plan.nodes)  # nav2's
    manual = tuple(replace(n, parameters={**n.parameters, "autostart": False}) if n.name == "push_controller" else n
                   for n in stamped)
    with Ros2Stack(domain(), tmp_path / "logs") as ros:
        procs = ros.launch(replace(plan, nodes=manual))
        probe = ros.spawn([sys.executable, str(PROBE), str(tmp_path), "lifecycle"], "probe")
        report = wait_for_file(tmp_path / "lifecycle.json", {**procs, "probe": probe}, 300)
        assert ros.wait(procs["push_controller"], 20) == 0  # the shutdown transition ends the node
    assert report["start"] == "unconfigured"
    assert report["configure"] and report["after_configure"] == "inactive"
    assert report["activate"] and report["after_activate"] == "active" and report["commands_while_active"] >= 5
    assert report["deactivate"] and report["after_deactivate"] == "inactive"
    after = report["commands_after_deactivate"]
    zeros = [c for c in after if c[1] == 0.0 and c[2] == 0.0]
    assert len(zeros) == 1 and after[-1][1:] == [0.0, 0.0], after  # one zero command ...
    assert all(t < 0.2 for t, _, _ in after), after  # ... and then nothing
    assert report["cleanup"] and report["after_cleanup"] == "unconfigured"
    assert report["configure_again"] and report["shutdown"]


def test_corridor_planner_latches_costmap_corridor_and_path_over_ros2(tmp_path):
    from mobipush.core import PushState
    from mobipush.ros.codec import PUSH_STATE_LABEL, EstimatorHealth, encode_push_state
    from mobipush.ros.launch_plan import NodeSpec
    from mobipush.ros.stack2 import Ros2Stack

    state = PushState.from_poses([-0.66, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0], time=0.0)
    encoded = json.dumps({"label": PUSH_STATE_LABEL, "data": list(encode_push_state(state, EstimatorHealth()))})
    with Ros2Stack(domain(), tmp_path / "logs") as ros:
        planner = ros.node(NodeSpec("corridor_planner", {"source": "scene", "scene": "clutter-turn"}))
        probe = ros.spawn([sys.executable, str(PROBE), str(tmp_path), "corridor", encoded], "probe")
        report = wait_for_file(tmp_path / "corridor.json", {"corridor_planner": planner, "probe": probe}, 180)
    assert report["topics"] == ["corridor", "costmap", "path"], report
    assert report["costmap_cells"] > 10_000 and 0 in report["corridor_values"] and 100 in report["corridor_values"]
    assert abs(report["path_start"][0]) < 0.3 and abs(report["path_end"][0] - 7.5) < 0.3  # object to the goal


LOGGING_SCRIPT = """
import threading, rclpy
from mobipush.ros.ros2 import Ros2Port
rclpy.init()
port = Ros2Port(rclpy.create_node("log_probe"), threading.Event())
port.log("error", "first an error")
port.log("info", "then info from the same method")
for k in range(5):
    port.log("warn", f"throttled warning {k}", throttle=30.0)
    port.log("error", f"throttled error {k}", throttle=30.0)
port.log("info", "done")
rclpy.shutdown()
"""


def test_the_ros2_port_logs_every_level_and_throttles_per_call_site():
    """rclpy refuses a second severity from one call site; the port must log any level from anywhere."""
    import subprocess

    from mobipush.ros.stack2 import ros2_environment

    proc = subprocess.run([sys.executable, "-c", LOGGING_SCRIPT], capture_output=True, text=True, timeout=120,
                          env=ros2_environment(domain()))
    assert proc.returncode == 0, proc.stderr
    log = proc.stderr
    for line in ("first an error", "then info from the same method", "throttled warning 0", "throttled error 0", "done"):
        assert line in log
    assert "throttled warning 1" not in log and "throttled error 4" not in log


def test_bench_speed_times_the_node_over_ros2():
    """mobipush bench speed's ROS part: the node's latency beside the in-process step, in one record, both on the
    thread count asked for."""
    import torch

    from mobipush.speed import bench_speed

    before = torch.get_num_threads()
    try:
        record = bench_speed(["ros"], samples=32, ros_duration=8.0, ros=2, threads=2)
    finally:
        torch.set_num_threads(before)
    over = record["ros"]
    assert "skipped" not in over, over
    assert over["mocap_to_cmd_median_ms"] > 0 and over["commands"] > 20
    assert record["torch_threads"] == 2 and over["controller_threads"] == 2  # the node planned on two threads
    assert over["share_vs_in_process_10hz_ms"] == pytest.approx(
        over["mocap_to_cmd_median_ms"] - record["step"]["at_10hz"]["median_ms"])
