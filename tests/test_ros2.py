"""The ROS 2 side without a running graph: message conversions (goal frames, the three mocap types, stamped
commands), push_status, the launch plan and its two launchers in step, the parameter profiles, the MCAP bag
writer, and the lifecycle-free parts of the rclpy adapter."""

import ast
import importlib
import json
import math
import runpy
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from mobipush.core import PushState
from mobipush.core.episode import EpisodeProtocol
from mobipush.core.protocols import Diagnostics
from mobipush.errors import InputError
from mobipush.ros.codec import EstimatorHealth
from mobipush.ros.launch_plan import (
    LAB_ARGUMENTS,
    SIM_LAB_ARGUMENTS,
    NodeSpec,
    config_dir,
    lab_plan,
    ros_args,
    sim_lab_plan,
)
from mobipush.ros.push_loop import PushControlLoop, push_status
from mobipush.spec.robot import SIM_LIMITS

HAVE_ROS2 = importlib.util.find_spec("rclpy") is not None and importlib.util.find_spec("geometry_msgs") is not None
needs_ros2 = pytest.mark.skipif(not HAVE_ROS2, reason="the ros2 extra is not installed")


class FakePort:
    """The part of RosPort the message builders use, over ROS 2's message classes."""

    ros_version = 2

    def msg(self, name):
        package, _, kind = name.partition("/")
        return getattr(importlib.import_module(f"{package}.msg"), kind)

    def stamp(self, seconds):
        from builtin_interfaces.msg import Time

        ns = int(round(seconds * 1e9))
        return Time(sec=ns // 10**9, nanosec=ns % 10**9)

    def seconds(self, stamp):
        return stamp.sec + 1e-9 * stamp.nanosec


# ---------------------------------------------------------------- messages
@needs_ros2
@pytest.mark.parametrize("kind", ["geometry_msgs/PoseStamped", "geometry_msgs/PoseWithCovarianceStamped",
                                  "nav_msgs/Odometry"])
def test_mocap_poses_of_every_type_round_trip(kind):
    from mobipush.ros.messages import pose_msg, pose_of

    port = FakePort()
    msg = pose_msg(port, 12.375, (1.5, -2.25, 2.9), msg_type=kind)
    stamp, pose = pose_of(port, msg)
    assert stamp == pytest.approx(12.375, abs=1e-9)
    np.testing.assert_allclose(pose, [1.5, -2.25, 2.9], atol=1e-12)
    assert msg.header.frame_id == "world"


@needs_ros2
def test_goals_in_another_frame_are_refused_not_guessed():
    from mobipush.ros.messages import goal_of_point, goal_of_pose, point_msg, pose_msg

    port = FakePort()
    pose = pose_msg(port, 0.0, (3.0, 1.0, math.pi / 2))
    assert goal_of_pose(pose) == pytest.approx((3.0, 1.0, math.pi / 2))
    pose.header.frame_id = ""  # what a bare `ros2 topic pub` sends: taken as world
    assert goal_of_pose(pose)[0:2] == pytest.approx((3.0, 1.0))
    pose.header.frame_id = "map"
    with pytest.raises(InputError, match="frame 'map'"):
        goal_of_pose(pose)
    point = point_msg(port, 0.0, (2.0, -1.0), frame="odom")
    with pytest.raises(InputError, match="push_goal is in frame 'odom'"):
        goal_of_point(point)


@needs_ros2
def test_commands_plain_and_stamped():
    from geometry_msgs.msg import Twist, TwistStamped

    from mobipush.ros.messages import command_of, twist_msg

    port = FakePort()
    plain, stamped = twist_msg(port, (0.3, -0.2)), twist_msg(port, (0.3, -0.2), stamped=True, stamp=4.5)
    assert isinstance(plain, Twist) and isinstance(stamped, TwistStamped)
    assert stamped.header.stamp.sec == 4 and stamped.header.stamp.nanosec == 500_000_000
    np.testing.assert_array_equal(command_of(plain), [0.3, -0.2])
    np.testing.assert_array_equal(command_of(stamped), [0.3, -0.2])


@needs_ros2
def test_push_state_message_round_trip_and_markers():
    from mobipush.ros.markers import push_markers
    from mobipush.ros.messages import push_state_msg, push_state_of
    from mobipush.spec.objects import parse_object_spec

    port = FakePort()
    s = PushState.from_poses([1.0, 2.0, 0.3, 0.4, -0.1], [3.0, 4.0, -0.5, 0.1, 0.2, 0.05], time=7.25)
    back, health = push_state_of(push_state_msg(port, s, EstimatorHealth(stale=True, outliers=2)))
    np.testing.assert_array_equal(back.object, s.object)
    assert back.time == 7.25 and health.stale and health.outliers == 2
    plan = np.array([[3.0, 4.0], [3.5, 4.2]])
    samples = np.zeros((3, 5, 2))
    markers = push_markers(port, 7.25, s, (5.0, 5.0), parse_object_spec("box"), plan=plan, samples=samples).markers
    assert [m.id for m in markers] == [0, 1, 2, 3, 4, 10, 11, 12]  # robot, bumper, object, goal, plan, 3 samples
    body = markers[2]
    assert (body.pose.position.x, body.pose.position.y) == (3.0, 4.0)
    assert (body.scale.x, body.scale.y) == pytest.approx((0.32, 0.48))  # depth along O_x, the pushed face along O_y
    assert all(m.header.frame_id == "world" for m in markers)


# ---------------------------------------------------------------- push_status
class _Still:
    """A controller that does nothing (push_status reads only the loop)."""

    diagnostics = Diagnostics()

    def reset(self, seed):
        pass

    def act(self, state, goal):
        return np.array([0.2, 0.0])


def _state(t, x=0.0):
    return PushState.from_poses([x - 0.66, 0, 0, 0, 0], [x, 0, 0, 0, 0, 0], time=t)


def test_push_status_states_follow_the_loop():
    loop = PushControlLoop(_Still(), SIM_LIMITS, EpisodeProtocol(timeout=30.0))
    assert push_status(loop, "still") == {"state": "idle", "goal": None, "distance": None, "stop_reason": None,
                                          "controller": "still"}
    loop.set_goal((3.0, 0.0))
    loop.on_state(_state(0.0), 0.0)
    status = push_status(loop, "still")
    assert status["state"] == "pushing" and status["goal"] == [3.0, 0.0] and status["distance"] == 3.0
    loop.watchdog(0.5)  # the state is 0.5 s old: stale
    assert push_status(loop, "still")["state"] == "stale"
    loop.on_state(_state(0.6, 2.99), 0.6)  # within the reach radius: the protocol ends the push
    assert loop.status == "finished"
    status = push_status(loop, "still")
    assert status["state"] == "arrived" and status["stop_reason"] == loop.reason
    loop.set_goal((6.0, 0.0))
    loop.on_state(_state(1.0, 2.99), 1.0)
    for t in np.arange(1.1, 32.0, 0.1):
        loop.on_state(_state(float(t), 2.99), float(t))  # never moves: stalled or timed out
    assert push_status(loop, "still")["state"] in ("stalled", "failed")


class _StillTurning(_Still):
    takes_heading = True


def _turned(t, x, yaw):
    return PushState.from_poses([x - 0.66, 0, 0, 0, 0], [x, 0, yaw, 0, 0, 0], time=t)


def test_push_status_of_a_pose_goal_needs_the_heading_too():
    """A pose goal (goal_pose with goal_heading): ``goal`` [x, y, yaw (rad)] and ``yaw_error`` [deg]; within the reach
    radius but 28.6 deg off, the push ends ``stalled``, turned as asked ``arrived``. A controller that takes no
    heading is refused the pose goal."""
    loop = PushControlLoop(_StillTurning(), SIM_LIMITS, EpisodeProtocol(timeout=30.0))
    loop.set_goal((3.0, 0.0, 0.5))
    loop.on_state(_turned(0.0, 0.0, 0.0), 0.0)
    status = push_status(loop, "turning")
    assert status["goal"] == [3.0, 0.0, 0.5] and status["yaw_error"] == pytest.approx(28.65, abs=0.01)
    loop.on_state(_turned(0.6, 2.99, 0.0), 0.6)
    assert loop.status == "finished" and push_status(loop, "turning")["state"] == "stalled"
    loop.set_goal((4.0, 0.0, 0.5))
    loop.on_state(_turned(1.0, 3.0, 0.45), 1.0)
    loop.on_state(_turned(1.1, 3.99, 0.45), 1.1)
    status = push_status(loop, "turning")
    assert status["state"] == "arrived" and status["yaw_error"] == pytest.approx(2.86, abs=0.01)
    with pytest.raises(InputError, match="not applicable"):
        PushControlLoop(_Still(), SIM_LIMITS).set_goal((3.0, 0.0, 0.5))
    assert sim_lab_plan(goal_heading="true").nodes[2].parameters["goal_heading"] is True
    assert "goal_heading" not in sim_lab_plan().nodes[2].parameters


# ---------------------------------------------------------------- launch plan and launchers
def test_plans_name_the_nodes_of_figure_4_8():
    sim = sim_lab_plan(scene="clutter-turn", corridor_from="scan", goal="7.5,3.5")
    assert [n.name for n in sim.nodes] == ["sim_bridge", "state_estimator", "push_controller", "corridor_planner",
                                           "data_saver"]
    assert all(n.parameters.get("use_sim_time") for n in sim.nodes if n.name != "sim_bridge")
    assert "use_sim_time" not in sim.nodes[0].parameters  # the bridge makes the clock
    controller = sim.nodes[2].parameters
    assert controller["costmap_topic"] == "costmap" and "scene" not in controller and controller["timeout"] == 90.0
    lab = lab_plan(robot_pose="/vrpn/husky/pose", cmd_vel="/husky/cmd_vel", model="/lab/model")
    assert [n.name for n in lab.nodes] == ["state_estimator", "push_controller", "data_saver"]
    assert dict(lab.nodes[1].remaps) == {"/mocap_node/robot/pose": "/vrpn/husky/pose", "cmd_vel": "/husky/cmd_vel"}
    assert lab.nodes[1].parameters == {"model": "/lab/model"} and lab.parameter_files[0].name == "real.yaml"
    with pytest.raises(InputError, match="rate"):
        sim_lab_plan(rate="50")
    with pytest.raises(InputError, match="corridor_from"):
        sim_lab_plan(corridor_from="scan")  # needs a scene
    with pytest.raises(InputError, match="profile"):
        sim_lab_plan(profile="moon")


def test_the_arrival_radius_reaches_the_controller_nodes_protocol():
    """``arrival_radius`` (ros-lab / ros-sim ``--arrival-radius``) is the push_controller's parameter and its
    protocol's shared stop: below the 0.05 m reach radius that one shrinks too. Bad values are refused by name."""
    from mobipush.ros.nodes.push_controller import build_loop

    plan = sim_lab_plan(arrival_radius="0.03")
    assert plan.nodes[2].name == "push_controller" and plan.nodes[2].parameters["arrival_radius"] == 0.03
    assert "arrival_radius" not in sim_lab_plan().nodes[2].parameters  # the default: the parameter's own 0.09
    for bad in ("fast", "0", "2"):
        with pytest.raises(InputError, match="arrival_radius"):
            sim_lab_plan(arrival_radius=bad)

    def params(values):
        return lambda name, default, kind: kind(values.get(name, default))

    loop, name = build_loop(params({"controller": "adaptive", "arrival_radius": 0.03}))
    assert name == "adaptive" and loop.protocol.arrival_radius == 0.03 and loop.protocol.reach_radius == 0.03
    default, _ = build_loop(params({"controller": "adaptive"}))
    assert default.protocol.arrival_radius == 0.09 and default.protocol.reach_radius == 0.05
    with pytest.raises(InputError, match="parameter arrival_radius"):
        build_loop(params({"controller": "adaptive", "arrival_radius": float("nan")}))


def test_the_real_lab_pins_its_controller_to_a_core_of_its_own():
    from mobipush.ros.launch_plan import launch_nodes

    plan = lab_plan(controller_cpus="0", lab_cpus="1-3")
    assert {n.name: n.cpus for n in plan.nodes} == {"state_estimator": "1-3", "push_controller": "0",
                                                    "data_saver": "1-3"}
    made = launch_nodes(plan, lambda **kwargs: kwargs)
    assert [m.get("prefix") for m in made] == ["taskset -c 1-3", "taskset -c 0", "taskset -c 1-3"]
    assert all("prefix" not in m for m in launch_nodes(lab_plan(), lambda **kwargs: kwargs))


def test_ros_args_are_what_launch_ros_would_pass():
    spec = NodeSpec("push_controller", {"goal": "3,0", "samples": 256, "use_sim_time": True, "scene": ""},
                    (("cmd_vel", "/husky/cmd_vel"),))
    assert ros_args(spec, (Path("/p/sim.yaml"),)) == [
        "--ros-args", "-r", "__node:=push_controller", "--params-file", "/p/sim.yaml", "-p", 'goal:="3,0"',
        "-p", "samples:=256", "-p", "use_sim_time:=true", "-r", "cmd_vel:=/husky/cmd_vel"]  # empty: unset


def _fake_launch_modules(recorded: list) -> dict:
    """``launch`` and ``launch_ros`` stand-ins that record what a launch file builds."""

    class Node:
        def __init__(self, **kwargs):
            recorded.append(kwargs)

    class LaunchConfiguration:
        def __init__(self, name):
            self.name = name

        def perform(self, context):
            return context[self.name]

    class DeclareLaunchArgument:
        def __init__(self, name, default_value):
            self.name, self.default = name, default_value

    class OpaqueFunction:
        def __init__(self, function):
            self.function = function

    modules = {"launch": types.ModuleType("launch"), "launch.actions": types.ModuleType("launch.actions"),
               "launch.substitutions": types.ModuleType("launch.substitutions"),
               "launch_ros": types.ModuleType("launch_ros"), "launch_ros.actions": types.ModuleType("launch_ros.actions")}
    modules["launch"].LaunchDescription = list
    modules["launch.actions"].DeclareLaunchArgument = DeclareLaunchArgument
    modules["launch.actions"].OpaqueFunction = OpaqueFunction
    modules["launch.substitutions"].LaunchConfiguration = LaunchConfiguration
    modules["launch_ros.actions"].Node = Node
    return modules


def _launch_ros_argv(node: dict) -> list[str]:
    """The ``--ros-args`` launch_ros gives a ``Node(name=..., parameters=[files..., dict], remappings=...)``."""
    args = ["--ros-args", "-r", f"__node:={node['name']}"]
    for item in node["parameters"]:
        if isinstance(item, str):
            args += ["--params-file", item]
        else:
            args += [arg for key, value in item.items() for arg in ("-p", f"{key}:={json.dumps(value)}")]
    return args + [arg for a, b in node["remappings"] for arg in ("-r", f"{a}:={b}")]


@pytest.mark.parametrize("launch_file, arguments, plan", [
    ("sim_lab.launch.py", {**SIM_LAB_ARGUMENTS, "scene": "clutter-turn", "corridor_from": "scan", "goal": "7.5,3.5"},
     sim_lab_plan),
    ("lab.launch.py", {**LAB_ARGUMENTS, "robot_pose": "/vrpn/husky/pose", "model": "/lab/model"}, lab_plan)])
def test_launch_py_files_start_what_the_python_launcher_starts(monkeypatch, launch_file, arguments, plan):
    recorded: list = []
    for name, module in _fake_launch_modules(recorded).items():
        monkeypatch.setitem(sys.modules, name, module)
    path = config_dir().parent.parent / "launch" / launch_file
    description = runpy.run_path(str(path))["generate_launch_description"]()
    declared = {a.name: a.default for a in description if hasattr(a, "default")}
    defaults = SIM_LAB_ARGUMENTS if launch_file.startswith("sim") else LAB_ARGUMENTS
    assert declared == defaults
    opaque = [a for a in description if hasattr(a, "function")]
    assert len(opaque) == 1
    opaque[0].function(arguments)
    expected = plan(**arguments)
    assert [n["name"] for n in recorded] == [s.name for s in expected.nodes]
    for node, spec in zip(recorded, expected.nodes, strict=True):
        assert node["executable"] == "mobipush-ros2" and node["arguments"] == [spec.name]
        assert _launch_ros_argv(node) == ros_args(spec, expected.parameter_files)


def test_ros2_profiles_hold_the_ros1_profiles_values():
    import yaml

    ros1_dir = config_dir().parent
    for profile in ("sim", "real"):
        ros1 = yaml.safe_load((ros1_dir / f"{profile}.yaml").read_text())
        ros2 = yaml.safe_load((config_dir() / f"{profile}.yaml").read_text())
        assert set(ros2) == set(ros1), profile
        for node, values in ros1.items():
            params = ros2[node]["ros__parameters"]
            for key, value in values.items():
                if key == "wait_for":  # ROS 2 counts the data saver's cmd_vel subscription too
                    continue
                assert str(params[key]) == str(value), (profile, node, key)


def test_the_goal_client_imports_no_mobipush():
    tree = ast.parse(Path(__file__).with_name("ros2_probe.py").read_text())
    imported = {alias.name.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.Import)
                for alias in node.names}
    imported |= {node.module.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert "rclpy" in imported and "mobipush" not in imported


# ---------------------------------------------------------------- bags
def test_rosbag2_writer_writes_a_whole_mcap_bag_that_imports(tmp_path):
    from rosbags.typesys import Stores, get_typestore

    from mobipush.ros.bags import Rosbag2Writer, read_bag

    store = get_typestore(Stores.ROS2_JAZZY)
    pose_t = store.types["geometry_msgs/msg/PoseStamped"]
    header_t, time_t = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    point_t, quat_t = store.types["geometry_msgs/msg/Point"], store.types["geometry_msgs/msg/Quaternion"]
    pose_inner_t = store.types["geometry_msgs/msg/Pose"]
    twist_t, vec_t = store.types["geometry_msgs/msg/Twist"], store.types["geometry_msgs/msg/Vector3"]

    def pose(t, x):
        stamp = time_t(sec=int(t), nanosec=int(round((t % 1) * 1e9)))
        return pose_t(header=header_t(stamp=stamp, frame_id="world"),
                      pose=pose_inner_t(position=point_t(x=x, y=0.0, z=0.0), orientation=quat_t(x=0, y=0, z=0, w=1)))

    bag = Rosbag2Writer(tmp_path / "episode-mcap")
    for k in range(20):
        t = 0.1 * k
        for topic, x in (("/mocap_node/robot/pose", 0.02 * k - 0.66), ("/mocap_node/object/pose", 0.02 * k)):
            bag.write(topic, "geometry_msgs/PoseStamped", store.serialize_cdr(pose(t, x), pose_t.__msgtype__),
                      int(t * 1e9))
        command = twist_t(linear=vec_t(x=0.2, y=0, z=0), angular=vec_t(x=0, y=0, z=0))
        bag.write("/cmd_vel", "geometry_msgs/msg/Twist", store.serialize_cdr(command, twist_t.__msgtype__), int(t * 1e9))
        assert not (tmp_path / "episode-mcap").exists()  # nothing at the final name until it is whole
    assert bag.close() == tmp_path / "episode-mcap" and bag.messages == 60
    streams = read_bag(tmp_path / "episode-mcap")
    assert streams.robot.shape == (20, 4) and streams.commands.shape == (20, 3)
    np.testing.assert_allclose(streams.object[-1], [1.9, 0.38, 0.0, 0.0], atol=1e-9)


@needs_ros2
def test_a_raw_subscriptions_bytes_record_as_the_message_would(tmp_path):
    """The data saver records mocap poses undeserialized: the bag must hold what the decoded message would."""
    from geometry_msgs.msg import PoseStamped, Twist
    from rclpy.serialization import serialize_message

    from mobipush.ros.bags import read_bag
    from mobipush.ros.port import SerializedMessage
    from mobipush.ros.ros2 import Ros2Bag

    bags = {}
    for kind in ("decoded", "raw"):
        bag = Ros2Bag(tmp_path / kind)
        for k in range(12):
            for topic, x in (("/mocap_node/robot/pose", 0.02 * k - 0.66), ("/mocap_node/object/pose", 0.02 * k)):
                msg = PoseStamped()
                msg.header.stamp.sec, msg.header.stamp.nanosec = 0, int(k * 1e8)
                msg.header.frame_id, msg.pose.position.x, msg.pose.orientation.w = "world", x, 1.0
                if kind == "raw":
                    msg = SerializedMessage("geometry_msgs/msg/PoseStamped", serialize_message(msg))
                bag.write(topic, msg, 0.1 * k)
            bag.write("/cmd_vel", Twist(), 0.1 * k)
        bags[kind] = read_bag(bag.close()[0])
    np.testing.assert_array_equal(bags["raw"].object, bags["decoded"].object)
    np.testing.assert_allclose(bags["raw"].robot[-1, 1:3], [-0.44, 0.0], atol=1e-12)


# ---------------------------------------------------------------- the rclpy adapter's pure parts
@needs_ros2
def test_ros2_qos_and_private_names():
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    from mobipush.ros.ros2 import private, qos_profile, type_name

    assert private("~diagnostics") == "~/diagnostics" and private("cmd_vel") == "cmd_vel"
    assert qos_profile("sensor", 5).reliability == ReliabilityPolicy.BEST_EFFORT
    latched = qos_profile("latched", 1)
    assert latched.durability == DurabilityPolicy.TRANSIENT_LOCAL and latched.reliability == ReliabilityPolicy.RELIABLE
    assert qos_profile("reliable", 10).durability == DurabilityPolicy.VOLATILE
    with pytest.raises(ValueError, match="QoS"):
        qos_profile("fast", 1)
    from geometry_msgs.msg import Twist

    assert type_name(Twist()) == "geometry_msgs/msg/Twist"
