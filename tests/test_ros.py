"""The robot side without ROS: estimator, controller loop and watchdog, recorder, simulated lab, bags, codec."""

import json
import math

import numpy as np
import pytest
from _cli import run_cli

from mobipush.core import PushState
from mobipush.core.episode import EpisodeProtocol
from mobipush.data import Dataset
from mobipush.errors import InputError
from mobipush.ros.codec import PUSH_STATE_LABEL, EstimatorHealth, decode_push_state, encode_push_state
from mobipush.ros.estimator import EstimatorConfig, MocapStateEstimator
from mobipush.ros.push_loop import PushControlLoop
from mobipush.ros.recorder import EpisodeRecorder, RecorderConfig, read_episode_meta, recorded_episode_result
from mobipush.ros.sim_lab import SimLabConfig, SimulatedLab
from mobipush.spec.robot import SIM_LIMITS
from mobipush.world import PoseNoise, Scenario, World

RATE = 125.0


def state_at(t, robot=(-0.66, 0.0, 0.0, 0.0, 0.0), obj=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)):
    return PushState.from_poses(np.array(robot, float), np.array(obj, float), time=t)


# ---------------------------------------------------------------- codec
def test_push_state_codec_round_trip_and_layout_check():
    s = PushState.from_poses([1.0, 2.0, 0.3, 0.4, -0.1], [3.0, 4.0, -0.5, 0.1, 0.2, 0.05], time=12.5)
    health = EstimatorHealth(stale=True, robot_age=0.3, object_age=0.01, outliers=4)
    back, h = decode_push_state(encode_push_state(s, health), PUSH_STATE_LABEL)
    np.testing.assert_array_equal(back.robot, s.robot)
    np.testing.assert_array_equal(back.object, s.object)
    assert back.time == 12.5 and back.in_contact and h == health
    with pytest.raises(InputError, match="layout"):
        decode_push_state(encode_push_state(s, health), "mobipush/push_state/v0:time")
    with pytest.raises(InputError, match="values"):
        decode_push_state([0.0] * 3)


# ---------------------------------------------------------------- estimator
def drive(est, duration, v=0.3, omega=0.2, noise=0.0, seed=0, start=0.0):
    """Robot on an arc at (v, omega), the object 0.66 m ahead of it, poses at 125 Hz; the true final states."""
    rng = np.random.default_rng(seed)
    x = y = th = 0.0
    t = start
    for _ in range(int(round(duration * RATE))):
        t += 1 / RATE
        x, y, th = x + v * math.cos(th) / RATE, y + v * math.sin(th) / RATE, th + omega / RATE
        ox, oy = x + 0.66 * math.cos(th), y + 0.66 * math.sin(th)
        n = rng.normal(0, noise, 6) if noise else np.zeros(6)
        est.robot_pose(t, (x + n[0], y + n[1], th + n[2] * 4))
        est.object_pose(t, (ox + n[3], oy + n[4], th + n[5] * 4))
    ovx = v * math.cos(th) - 0.66 * omega * math.sin(th)
    ovy = v * math.sin(th) + 0.66 * omega * math.cos(th)
    return t, np.array([x, y, th, v, omega]), np.array([ox, oy, th, ovx, ovy, omega])


def test_estimator_velocities_from_noisy_poses():
    est = MocapStateEstimator()
    t, robot, obj = drive(est, 4.0, noise=0.002)
    state, health = est.estimate(t)
    assert not health.stale and health.outliers == 0
    np.testing.assert_allclose(state.robot[0:2], robot[0:2], atol=0.005)
    assert abs(state.robot[3] - 0.3) < 0.03 and abs(state.robot[4] - 0.2) < 0.05  # v along the heading, omega
    np.testing.assert_allclose(state.object[3:5], obj[3:5], atol=0.04)
    assert state.in_contact  # 0.66 m straight ahead: eq 3.16-3.17 contact
    assert state.time == pytest.approx(t)


def test_estimator_holds_then_flags_stale_and_restarts_after_a_gap():
    est = MocapStateEstimator(EstimatorConfig(stale_after=0.25, restart_after=1.0))
    t, _, _ = drive(est, 2.0)
    held, health = est.estimate(t + 0.2)
    assert not health.stale and held.time == pytest.approx(t)
    later, health = est.estimate(t + 0.3)
    assert health.stale and health.robot_age == pytest.approx(0.3)
    np.testing.assert_array_equal(later.robot, held.robot)  # held, not extrapolated
    t2, robot, _ = drive(est, 1.0, start=t + 2.0)  # a 2 s gap: the filters restart from the next pose
    state, health = est.estimate(t2)
    assert not health.stale and abs(state.robot[3] - 0.3) < 0.05


def test_estimator_rejects_outliers_and_non_finite_poses():
    est = MocapStateEstimator()
    t, _, _ = drive(est, 2.0)
    before, _ = est.estimate(t)
    assert not est.robot_pose(t + 0.008, (before.robot[0] + 1.0, before.robot[1], before.robot[2]))  # a 1 m jump
    assert not est.object_pose(t + 0.008, (math.nan, 0.0, 0.0))
    after, health = est.estimate(t + 0.01)
    np.testing.assert_array_equal(after.robot, before.robot)
    assert health.outliers == 2


def test_live_kalman_filter_is_the_ukf_with_the_same_gate():
    """The estimator's linear filter against the offline UKF at uneven mocap intervals, with outliers."""
    from mobipush.data.pose_filter import PoseFilter, PoseKalmanFilter
    from mobipush.ros.estimator import LIVE_POSE_FILTER

    rng = np.random.default_rng(4)
    dts = rng.uniform(0.004, 0.012, 600)
    t = np.concatenate([[0.0], np.cumsum(dts[1:])])
    truth = np.column_stack([0.3 * t, 0.1 * np.sin(t), 3.0 + 0.2 * t])  # the heading wraps at pi
    poses = truth + rng.normal(0.0, [0.002, 0.002, 0.0087], truth.shape)
    poses[50::50, 0] += 0.3  # a reflection every 50 frames
    ukf, kf = PoseFilter(poses[0], LIVE_POSE_FILTER), PoseKalmanFilter(poses[0], LIVE_POSE_FILTER)
    accepted = []
    for dt, pose in zip(dts[1:], poses[1:]):
        accepted.append(kf.gated_update(dt, pose, 8.0))
        assert ukf.gated_update(dt, pose, 8.0) == accepted[-1]
        diff = kf.x - ukf.x
        diff[2] = (diff[2] + np.pi) % (2 * np.pi) - np.pi
        assert np.abs(diff).max() < 1e-10
    assert accepted.count(False) == 11 and all(not accepted[i - 1] for i in range(50, 600, 50))


def test_estimator_needs_both_bodies():
    est = MocapStateEstimator()
    est.robot_pose(0.0, (0, 0, 0))
    state, health = est.estimate(0.05)
    assert state is None and math.isinf(health.object_age)


# ---------------------------------------------------------------- controller loop and watchdog
class ConstantController:
    def __init__(self, command=(0.4, 0.1), fail=False):
        from mobipush.core.protocols import Diagnostics

        self.command, self.fail, self.diagnostics, self.resets = np.array(command), fail, Diagnostics(), []

    def reset(self, seed=None):
        self.resets.append(seed)

    def act(self, state, goal):
        self.seen = state
        if self.fail:
            raise RuntimeError("boom")
        return self.command


def test_the_controller_is_told_how_old_the_state_is_when_it_acts():
    ctrl = ConstantController()
    loop = PushControlLoop(ctrl, SIM_LIMITS, seed=0)
    loop.set_goal((3.0, 0.0))
    loop.on_state(state_at(0.1), now=0.18)
    assert ctrl.seen.age == pytest.approx(0.08) and ctrl.seen.time == pytest.approx(0.1)
    est = MocapStateEstimator()
    t, _, _ = drive(est, 1.0)
    state, _ = est.estimate(t + 0.05)
    assert state.age == pytest.approx(0.05)


def test_loop_waits_for_goal_and_state_and_clips_commands():
    ctrl = ConstantController(command=(2.0, -3.0))
    loop = PushControlLoop(ctrl, SIM_LIMITS, seed=7)
    out = loop.on_state(state_at(0.0), now=0.0)
    assert out.status == "waiting" and out.reason == "no goal" and not np.any(out.command)
    loop.set_goal((3.0, 0.0))
    assert ctrl.resets == [7]
    out = loop.on_state(state_at(0.1), now=0.11)
    assert out.status == "running"
    np.testing.assert_array_equal(out.command, [0.5, -0.5])  # inside the sim limits


def test_watchdog_zero_within_stale_timeout_and_repeated_every_period():
    loop = PushControlLoop(ConstantController(), SIM_LIMITS, stale_timeout=0.25)
    loop.set_goal((3.0, 0.0))
    assert np.any(loop.on_state(state_at(1.0), now=1.02).command)
    assert loop.watchdog(1.2).command is None  # still fresh: nothing to publish
    times = np.arange(1.2, 2.0, 0.02)
    zeros = [t for t in times if (c := loop.watchdog(t).command) is not None and not np.any(c)]
    assert zeros[0] == pytest.approx(1.26) and zeros[0] - 1.0 <= 0.3  # the first check past 0.25 s
    assert np.allclose(np.diff(zeros), 0.1, atol=0.021)  # then once per control period
    assert loop.status == "stopped" and "older than" in loop.reason
    assert loop.warnings  # counted, not raised


def test_loop_zero_for_nan_and_stale_flag_and_controller_errors():
    loop = PushControlLoop(ConstantController(), SIM_LIMITS)
    loop.set_goal((3.0, 0.0))
    out = loop.on_state(state_at(0.0, robot=(math.nan, 0, 0, 0, 0)), now=0.0)
    assert out.status == "stopped" and out.reason == "non-finite state" and not np.any(out.command)
    out = loop.on_state(state_at(0.1), now=0.1, stale=True)
    assert out.status == "stopped" and not np.any(out.command)
    assert np.any(loop.on_state(state_at(0.2), now=0.2).command)  # fresh again: it goes on
    broken = PushControlLoop(ConstantController(fail=True), SIM_LIMITS)
    broken.set_goal((3.0, 0.0))
    out = broken.on_state(state_at(0.0), now=0.0)
    assert out.status == "stopped" and "boom" in out.reason and not np.any(out.command)


def test_loop_ends_the_episode_under_the_protocol():
    loop = PushControlLoop(ConstantController(), SIM_LIMITS, EpisodeProtocol(timeout=1.0))
    loop.set_goal((3.0, 0.0))
    loop.on_state(state_at(0.0), now=0.0)
    out = loop.on_state(state_at(0.1, obj=(2.97, 0.0, 0, 0, 0, 0)), now=0.1)  # within 0.05 m of the goal
    assert out.status == "finished" and out.reason == "reached" and not np.any(out.command)
    assert not np.any(loop.on_state(state_at(0.2), now=0.2).command)  # stays finished
    loop.set_goal((4.0, 0.0))  # a new goal is a new episode
    assert loop.on_state(state_at(0.3), now=0.3).status == "running"
    out = None
    for k in range(1, 12):
        out = loop.on_state(state_at(0.3 + 0.1 * k, obj=(0.01 * k, 0, 0, 0, 0, 0)), now=0.3 + 0.1 * k)
        if out.status == "finished":
            break
    assert out.reason == "timeout" and k == 10


# ---------------------------------------------------------------- recorder
def test_recorder_pairs_states_with_the_commands_sent_after_them(tmp_path):
    rec = EpisodeRecorder(tmp_path / "ds", RecorderConfig(rest_timeout=0.3))
    assert rec.start((1.0, 0.0), seed=3) == 0
    for k in range(5):
        rec.state(state_at(0.1 * k, obj=(0.1 * k, 0, 0, 0.1, 0, 0)))
        if k < 4:
            rec.command((0.1 * (k + 1), 0.0))  # the command for state k comes after it
    rec.finish("reached")  # the controller ended the push on state 4: no command for it
    saved = None
    for k in range(5, 10):
        saved = rec.state(state_at(0.1 * k, obj=(0.4, 0, 0, 0.1, 0, 0))) or saved  # moving: rest_timeout ends it
    assert saved is not None and saved["stop_reason"] == "reached" and saved["seed"] == 3
    data = Dataset.open(tmp_path / "ds").arrays()
    np.testing.assert_allclose(data["command"][:5, 0], [0.1, 0.2, 0.3, 0.4, 0.0])
    assert not np.any(data["command"][4:])  # zero from the finish on
    assert data["last"][-1] and data["step"].tolist() == list(range(len(data["step"])))
    result = recorded_episode_result(tmp_path / "ds", 0)
    assert result.stop_reason == "reached" and result.accuracy == pytest.approx(0.6)
    assert result.time == pytest.approx(0.4) and result.path_length_object == pytest.approx(0.4)
    assert rec.start((2.0, 0.0)) == 1  # the next episode appends


def test_recorder_numbers_rows_by_control_period_across_gaps(tmp_path):
    rec = EpisodeRecorder(tmp_path / "ds")
    rec.start((1.0, 0.0))
    for t in (0.0, 0.104, 0.2, 0.296, 0.7, 0.8, 0.904):  # jitter, then 0.4 s without a fresh state
        rec.state(state_at(t))
    rec.abort()
    assert Dataset.open(tmp_path / "ds").arrays()["step"].tolist() == [0, 1, 2, 3, 7, 8, 9]


def test_recorder_abort_keeps_what_was_recorded(tmp_path):
    rec = EpisodeRecorder(tmp_path / "ds")
    rec.start((1.0, 0.0))
    rec.state(state_at(0.0))
    rec.state(state_at(0.1))
    assert rec.abort()["stop_reason"] == "aborted"
    assert Dataset.open(tmp_path / "ds").num_rows == 2
    assert read_episode_meta(tmp_path / "ds")["0"]["rows"] == 2


# ---------------------------------------------------------------- simulated lab and World.advance
def test_world_advance_in_slices_equals_step():
    a, b = World(Scenario(seed=4)), World(Scenario(seed=4))
    a.reset(goal=(3, 0), seed=4)
    b.reset(goal=(3, 0), seed=4)
    for _ in range(6):
        sa = a.step((0.4, 0.2))
        for _ in range(5):
            sb = b.advance((0.4, 0.2), 5)  # 5 x 5 physics steps = one 0.1 s period
        np.testing.assert_array_equal(sa.robot, sb.robot)
        np.testing.assert_array_equal(sa.object, sb.object)
        assert sa.time == sb.time and sa.friction == sb.friction
    with pytest.raises(InputError, match="substeps"):
        a.advance((0, 0), 0)


def test_sim_lab_command_timeout_stops_the_base():
    lab = SimulatedLab(Scenario(), (3.0, 0.0), seed=1, config=SimLabConfig(command_timeout=0.5))
    assert 1.0 / lab.slice_dt == pytest.approx(125.0)
    lab.command((0.4, 0.0))
    frames = [lab.advance() for _ in range(int(1.5 * 125))]
    applied = np.array([f.command[0] for f in frames])
    times = np.array([f.time for f in frames])
    assert np.all(applied[times <= 0.5] == 0.4) and np.all(applied[times > 0.51] == 0.0)
    assert abs(frames[-1].truth.robot[3]) < 0.01  # the base has stopped by itself


def test_sim_lab_mocap_noise_dropouts_and_switch():
    lab = SimulatedLab(Scenario(pose_noise=PoseNoise(0.002, 0.01)), (3.0, 0.0), seed=2,
                       config=SimLabConfig(dropout_rate=0.05, dropout_frames=5))
    frames = [lab.advance() for _ in range(500)]
    seen = np.array([f.robot_pose is not None for f in frames])
    assert 0.5 < seen.mean() < 0.95  # dropouts in bursts
    errors = np.array([f.robot_pose[0:2] - f.truth.robot[0:2] for f in frames if f.robot_pose is not None])
    assert 0.001 < errors.std() < 0.004
    lab.mocap_enabled = False
    assert all(lab.advance().object_pose is None for _ in range(10))


def test_lab_pipeline_pushes_the_box_in_process(tmp_path):
    """sim lab -> estimator -> controller loop -> lab, with the recorder: the nodes' logic without the middleware."""
    from mobipush.registry import make_controller

    goal, seed = (2.0, 0.0), 3
    lab = SimulatedLab(Scenario(pose_noise=PoseNoise()), goal, seed)
    est, rec = MocapStateEstimator(), EpisodeRecorder(tmp_path / "ds")
    loop = PushControlLoop(make_controller("mppi", samples=64), SIM_LIMITS, seed=seed)
    loop.set_goal(goal)
    rec.start(goal, seed=seed)
    next_tick, saved, costs = 0.1, None, []
    while saved is None and lab.time < 40.0:
        f = lab.advance()
        if f.robot_pose is not None:
            est.robot_pose(f.time, f.robot_pose)
            est.object_pose(f.time, f.object_pose)
        if f.time + 1e-9 >= next_tick:
            next_tick += 0.1
            state, health = est.estimate(f.time)
            out = loop.on_state(state, f.time, health.stale)
            saved = rec.state(state)
            lab.command(out.command)
            rec.command(out.command)
            if "best_cost" in out.info:
                costs.append(out.info["best_cost"])
                assert out.info["effective_samples"] >= 1.0
                terms = {k: v for k, v in out.info.items() if k.startswith("cost.")}  # the chosen plan, by critic
                assert {"cost.distance", "cost.variance", "cost.terminal"} <= set(terms)
                assert sum(terms.values()) >= out.info["best_cost"] - 1e-3 * abs(out.info["best_cost"])
            if out.status == "finished":
                rec.finish(out.reason)
    result = recorded_episode_result(tmp_path / "ds", 0)
    assert result.success and result.accuracy < 0.2, result.metrics()
    assert len(costs) > 20 and all(math.isfinite(c) for c in costs)  # the diagnostics carry the plan's cost


# ---------------------------------------------------------------- bags
def _write_bag(path, ros2=False, duration=3.0, v=0.2, gap=None):
    """A bag of a straight push at v along +x: poses at 125 Hz (none in ``gap = (t0, t1)``), commands at 10 Hz."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE if ros2 else Stores.ROS1_NOETIC)
    Pose, Header, Time = (store.types[n] for n in ("geometry_msgs/msg/PoseStamped", "std_msgs/msg/Header",
                                                    "builtin_interfaces/msg/Time"))
    P, Q = store.types["geometry_msgs/msg/Pose"], store.types["geometry_msgs/msg/Quaternion"]
    Point, Twist, V3 = (store.types[n] for n in ("geometry_msgs/msg/Point", "geometry_msgs/msg/Twist",
                                                  "geometry_msgs/msg/Vector3"))

    def pose(t, x):
        stamp = Time(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)))
        header = Header(seq=0, stamp=stamp, frame_id="world") if not ros2 else Header(stamp=stamp, frame_id="world")
        return Pose(header=header, pose=P(position=Point(x=x, y=0.0, z=0.0), orientation=Q(x=0, y=0, z=0, w=1)))

    if ros2:
        from rosbags.rosbag2 import StoragePlugin, Writer

        writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        serialize = store.serialize_cdr
    else:
        from rosbags.rosbag1 import Writer

        writer, serialize = Writer(path), store.serialize_ros1
    with writer:
        topics = {name: writer.add_connection(name, kind, typestore=store) for name, kind in (
            ("/mocap_node/robot/pose", Pose.__msgtype__), ("/mocap_node/object/pose", Pose.__msgtype__),
            ("/cmd_vel", Twist.__msgtype__))}
        t0 = 100.0
        for k in range(int(duration * 125)):
            t = t0 + k / 125
            x = v * max(0.0, t - t0 - 0.5)
            if gap is not None and gap[0] <= t - t0 < gap[1]:
                continue
            for name, offset in (("/mocap_node/robot/pose", -0.66), ("/mocap_node/object/pose", 0.0)):
                msg = pose(t, x + offset)
                writer.write(topics[name], int(t * 1e9), serialize(msg, Pose.__msgtype__))
            if k % 12 == 6 and t - t0 >= 0.4:
                cmd = Twist(linear=V3(x=v, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=0.1))
                writer.write(topics["/cmd_vel"], int((t + 0.02) * 1e9), serialize(cmd, Twist.__msgtype__))


@pytest.mark.parametrize("ros2", [False, True], ids=["ros1", "ros2-mcap"])
def test_import_bag_into_the_dataset_format(tmp_path, ros2):
    from mobipush.ros.bags import ImportConfig, import_bags

    bag = tmp_path / ("push-mcap" if ros2 else "push.bag")
    _write_bag(bag, ros2=ros2)
    manifest = import_bags([bag], tmp_path / "ds", ImportConfig(limits="real"))
    data = Dataset.open(tmp_path / "ds").arrays()
    assert manifest["episodes"] == 1 and 28 <= len(data["step"]) <= 30
    np.testing.assert_allclose(np.diff(data["time"]), 0.1)
    moving = data["time"] > 1.5
    np.testing.assert_allclose(data["object"][moving, 3], 0.2, atol=0.02)  # UKF velocities
    np.testing.assert_allclose(data["robot"][moving, 3], 0.2, atol=0.02)
    np.testing.assert_allclose(data["command"][moving & ~data["last"], 0], 0.2)
    assert not np.any(data["command"][data["time"] < 0.3])  # before the first command
    assert data["in_contact"].all() and manifest["rows_passing_filters"] > 20
    assert manifest["limits"]["name"] == "real"


def test_import_bag_leaves_tracking_gaps_out(tmp_path):
    from mobipush.ros.bags import ImportConfig, import_bags

    bag = tmp_path / "gap.bag"
    _write_bag(bag, duration=4.0, gap=(2.0, 2.6))  # 0.6 s without mocap
    import_bags([bag], tmp_path / "ds", ImportConfig(limits="real"))
    data = Dataset.open(tmp_path / "ds").arrays()
    jumps = np.nonzero(np.diff(data["step"]) > 1)[0]
    assert len(jumps) == 1 and np.diff(data["step"])[jumps[0]] in (4, 5, 6)  # the periods of the gap are missing
    after = data["time"] > data["time"][jumps[0] + 1] + 0.5  # the filter restarted and settled again
    np.testing.assert_allclose(data["object"][after, 3], 0.2, atol=0.03)


def test_import_bag_errors_name_the_problem(tmp_path):
    bag = tmp_path / "push.bag"
    _write_bag(bag)
    proc = run_cli("import-bag", str(bag), "--out", str(tmp_path / "ds"), "--cmd-topic", "/husky/cmd_vel")
    assert proc.returncode == 2 and "/husky/cmd_vel" in proc.stderr and not (tmp_path / "ds").exists()
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"not a bag at all")
    proc = run_cli("import-bag", str(junk), "--out", str(tmp_path / "ds"))
    assert proc.returncode == 2 and "junk.bag" in proc.stderr and not (tmp_path / "ds").exists()
    proc = run_cli("import-bag", str(bag), "--out", str(tmp_path / "ds"), "--json")
    assert proc.returncode == 0, proc.stderr
    assert '"episodes": 1' in proc.stdout.splitlines()[-1]


# ---------------------------------------------------------------- corridor planner node's logic
def test_corridor_service_plans_replans_and_round_trips_costmaps():
    from mobipush.planning import scene_costmap
    from mobipush.planning.costmap import to_occupancy_grid
    from mobipush.ros.corridor_service import (
        CorridorService,
        corridor_grid_values,
        costmap_from_map,
        costmap_from_occupancy,
    )
    from mobipush.spec.scenes import load_scene

    scene = load_scene("clutter-turn")
    costmap = scene_costmap(scene)
    back = costmap_from_occupancy(to_occupancy_grid(costmap.costs).reshape(-1), costmap.grid)
    assert np.array_equal(back.occupied, costmap.occupied)
    assert np.abs(back.costs.astype(int) - costmap.costs.astype(int)).max() <= 2
    as_map = costmap_from_map(np.where(costmap.occupied, 100, 0).reshape(-1), costmap.grid)
    assert np.array_equal(as_map.costs, costmap.costs)  # a map server's map inflates to the same costmap
    service = CorridorService()
    assert service.update((0.0, 0.0)) is None  # no costmap, no goal yet
    assert service.set_costmap(costmap) and not service.set_costmap(as_map)  # same costs: no change
    service.set_goal(scene.goals[0])
    corridor = service.update((0.0, 0.0))
    assert corridor is not None and service.update((0.05, 0.0)) is None  # still inside: no new plan
    values = corridor_grid_values(corridor)
    assert values.dtype == np.int8 and values.min() == 0 and values.max() == 100
    x, y = costmap.grid.centres()
    outside = (corridor.normalized > 1.5) & (costmap.costs == 0)
    far = np.array([x[outside][0], y[outside][0]])  # a free cell well outside the corridor
    assert service.update(far) is not None and service.plans == 2  # the object left the corridor: replanned
    service.set_goal((100.0, 100.0))  # off the map: no plan, the old corridor stays, the reason is kept
    assert service.update((0.0, 0.0)) is None and service.last_error and service.corridor is not None
    with pytest.raises(InputError, match="occupancy grid"):
        costmap_from_map([0] * 10, costmap.grid)


# ---------------------------------------------------------------- live view (Foxglove)
def test_push_records_the_live_scene_to_mcap(tmp_path):
    from mcap.reader import make_reader

    out = tmp_path / "push.mcap"
    proc = run_cli("push", "--goal", "1.5,0", "--samples", "32", "--mcap", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    steps = json.loads(proc.stdout.splitlines()[-1])["steps"]
    with open(out, "rb") as f:
        messages = list(make_reader(f).iter_messages())
    assert 20 < len(messages) <= steps  # every period of the push (not of the rest that follows it)
    schema, channel, _message = messages[0]
    assert channel.topic == "/mobipush/scene" and schema.name == "foxglove.SceneUpdate"
    times = [m[2].log_time for m in messages]
    assert times == sorted(times) and times[1] - times[0] == 100_000_000  # one frame per 0.1 s period
    proc = run_cli("push", "--goal", "1.5,0", "--mcap", str(tmp_path / "nowhere" / "x.mcap"))
    assert proc.returncode == 2 and "nowhere" in proc.stderr


def test_live_view_serves_foxglove_on_a_free_port():
    from mobipush.spec.objects import parse_object_spec
    from mobipush.viz.live import LiveView

    view = LiveView(parse_object_spec("cylinder"), port=0)
    try:
        assert view.port and view.port > 0
        view.show(state_at(0.1), (2.0, 0.0), plan=np.array([[0.5, 0.0], [1.0, 0.1]]), guide=np.array([[0, 0], [2, 0]]))
        assert view.frames == 1
    finally:
        view.close()


def test_without_ros_the_stack_says_how_to_get_it(monkeypatch):
    import mobipush.ros.stack as stack

    monkeypatch.setattr(stack.shutil, "which", lambda tool: None)
    assert "setup-ros.sh" in stack.ros_available()
    with pytest.raises(InputError, match="roscore is not on PATH"):
        stack.RosStack()
