"""import-bag on the recording shapes labs make (tests/bag_factory.py writes each with rosbags), checked against the
rows they must give, and every bad input refused with a message naming its cause."""

import json

import numpy as np
import pytest
from _cli import run_cli
from bag_factory import RATE, START, Shape, write, x_at

from mobipush.data import Dataset
from mobipush.errors import InputError
from mobipush.ros.bags import BagError, BagTopics, ImportConfig, import_bags, read_bag

TF_TOPICS = BagTopics(robot_frame="husky", object_frame="box", world_frame="world")


def imported(tmp_path, shape: Shape, **config) -> tuple[dict, dict]:
    bag = write(tmp_path / ("push.bag" if shape.fmt == "ros1" else "push"), shape)
    manifest = import_bags([bag], tmp_path / "ds", ImportConfig(limits="real", **config))
    return manifest, Dataset.open(tmp_path / "ds").arrays()


def check_push_rows(data: dict, v: float = 0.2, measured: bool = False, y: float = 0.0) -> None:
    """The rows of the factory's push: a tick every 0.1 s from the first pose, the object at x_at(t), the robot
    0.66 m behind, the command (0.2, 0.1) from the first command on (or the measured velocity)."""
    t = data["time"]
    assert 29 <= len(t) <= 30 and np.allclose(np.diff(t), 0.1)
    frame = np.floor(t * RATE + 1e-6) / RATE  # each tick takes the latest pose at or before it (125 Hz)
    np.testing.assert_allclose(data["object"][:, 0], [x_at(ti, v) for ti in frame], atol=1e-9)
    np.testing.assert_allclose(data["robot"][:, 0], [x_at(ti, v) - 0.66 for ti in frame], atol=1e-9)
    np.testing.assert_allclose(data["object"][:, 1], y, atol=1e-9)
    np.testing.assert_allclose(data["robot"][:, 1], y, atol=1e-9)
    np.testing.assert_allclose(data["object"][:, 2], 0.0, atol=1e-9)
    moving = t > START + 1.0
    np.testing.assert_allclose(data["object"][moving, 3], v, atol=0.02)  # UKF velocities
    body = ~data["last"]
    if measured:
        np.testing.assert_allclose(data["command"][moving & body, 0], v, atol=0.02)
    else:
        np.testing.assert_allclose(data["command"][(t > 0.35) & body], [[v, 0.1]] * int(np.sum((t > 0.35) & body)))
        assert not np.any(data["command"][t < 0.3])  # before the first command
    assert data["in_contact"].all()


@pytest.mark.parametrize("fmt", ["ros1", "sqlite", "mcap", "bare-mcap", "bare-db3"])
def test_every_bag_format_gives_the_same_rows(tmp_path, fmt):
    manifest, data = imported(tmp_path, Shape(fmt=fmt))
    check_push_rows(data)
    report = manifest["reports"][0]
    assert report["time_bases"] == {"/mocap_node/robot/pose": "header", "/mocap_node/object/pose": "header",
                                    "/cmd_vel": "receipt"}
    assert manifest["bags"][0]["sha256"] and manifest["bags"][0]["time_bases"] == report["time_bases"]


@pytest.mark.parametrize("pose", ["PoseWithCovarianceStamped", "Odometry", "TransformStamped", "custom"])
def test_every_pose_message_type(tmp_path, pose):
    _manifest, data = imported(tmp_path, Shape(pose=pose))
    check_push_rows(data)


def test_tf_chains_compose_to_the_world_frame(tmp_path):
    manifest, data = imported(tmp_path, Shape(pose="tf"), topics=TF_TOPICS)
    check_push_rows(data)  # world -> mocap (static, at (1, 2)) -> husky / box
    assert manifest["reports"][0]["sources"]["robot"] == "tf:world->mocap->husky"
    with pytest.raises(BagError, match="no frame ghost.*frames: box, husky, mocap, world"):
        import_bags([tmp_path / "push"], tmp_path / "ds2", ImportConfig(topics=BagTopics(
            robot_frame="ghost", object_frame="box")))
    with pytest.raises(BagError, match="no chain from husky to map"):
        read_bag(tmp_path / "push", ImportConfig(topics=BagTopics(robot_frame="husky", object_frame="box",
                                                                  world_frame="map")))


def test_twist_stamped_commands_and_measured_commands(tmp_path):
    manifest, data = imported(tmp_path / "a", Shape(command="TwistStamped"))
    check_push_rows(data)
    assert manifest["reports"][0]["time_bases"]["/cmd_vel"] == "header"
    manifest, data = imported(tmp_path / "b", Shape(command=None), commands="measured")
    check_push_rows(data, measured=True)
    assert manifest["import"]["commands"] == "measured" and "measured" in manifest["policy"]


def test_simulated_header_time_against_wall_receipt_time_is_aligned_or_refused(tmp_path):
    shape = Shape(receipt_offset=1.7e9)  # poses stamped in simulated time, Twist commands only by receipt
    manifest, data = imported(tmp_path / "a", shape)
    check_push_rows(data)  # every command arrives: nothing looks stale
    offsets = manifest["reports"][0]["clock_offsets_s"]
    assert offsets["/mocap_node/robot/pose"] == pytest.approx(-1.7e9, abs=1e-3)  # header - receipt
    assert any("disagreed" in w for w in manifest["reports"][0]["warnings"])
    bag = write(tmp_path / "b", shape)
    with pytest.raises(BagError, match=r"clocks disagree by 1700000000\.\d+ s.*/mocap_node/robot/pose header"):
        import_bags([bag], tmp_path / "b-ds", ImportConfig(clock="refuse"))
    assert not (tmp_path / "b-ds").exists()


def test_zero_header_stamps_fall_back_to_receipt_time_with_a_warning(tmp_path):
    manifest, data = imported(tmp_path, Shape(zero_stamps=True))
    check_push_rows(data)
    report = manifest["reports"][0]
    assert report["time_bases"]["/mocap_node/robot/pose"] == "receipt"
    assert any("header stamps are 0" in w and "/mocap_node/object/pose" in w for w in report["warnings"])


def test_a_y_up_world_gives_the_z_up_rows(tmp_path):
    _manifest, data = imported(tmp_path, Shape(up="y", y=0.5), up_axis="y")
    check_push_rows(data, y=0.5)
    _m, flat = imported(tmp_path / "as-z", Shape(up="y", y=0.5))  # read as Z-up, the floor's y is lost
    np.testing.assert_allclose(flat["object"][:, 1], 0.0, atol=1e-9)


def test_warnings_for_limits_contact_and_workspace(tmp_path):
    manifest, _ = imported(tmp_path / "fast", Shape(v=0.5, omega=0.6))  # the real profile: 0.3 m/s, 0.3 rad/s
    assert any("leave the real limits" in w and "worst v +0.500" in w and "0.600 rad/s" in w
               for w in manifest["reports"][0]["warnings"])
    manifest, _ = imported(tmp_path / "apart", Shape(object_offset=3.0))
    assert any("never within contact distance" in w for w in manifest["reports"][0]["warnings"])
    manifest, _ = imported(tmp_path / "huge", Shape(scale=200.0, object_offset=0.0033))  # a 100 m span
    assert any("span" in w and "50 m" in w for w in manifest["reports"][0]["warnings"])


def test_report_counts_what_each_step_kept(tmp_path):
    manifest, data = imported(tmp_path, Shape())
    steps = manifest["reports"][0]["steps"]
    assert steps["rows"] == len(data["time"]) and steps["dropped_tracking_gaps"] == 0
    assert steps["passing_filters"] + steps["dropped_no_contact"] + steps["dropped_spikes"] == steps["rows"]
    assert manifest["rows_passing_filters"] == steps["passing_filters"]


# ---------------------------------------------------------------- refused
def test_a_bag_without_actions_is_never_written(tmp_path):
    bag = write(tmp_path / "still", Shape(v=0.0, omega=0.0))
    with pytest.raises(BagError, match="no actions"):
        import_bags([bag], tmp_path / "ds", ImportConfig())
    assert not (tmp_path / "ds").exists()
    bag = write(tmp_path / "late", Shape(receipt_offset=1.7e9))
    with pytest.raises(BagError, match="clocks disagree"):
        import_bags([bag], tmp_path / "ds", ImportConfig(clock="refuse"))


def test_wrong_types_and_same_topic_are_refused_before_reading(tmp_path):
    bag = write(tmp_path / "push", Shape())
    with pytest.raises(BagError, match=r"topic /cmd_vel has type geometry_msgs/msg/Twist.*accepted: "
                                       r"geometry_msgs/PoseStamped"):
        read_bag(bag, BagTopics(robot_pose="/cmd_vel"))
    with pytest.raises(BagError, match=r"topic /mocap_node/robot/pose has type geometry_msgs/msg/PoseStamped; "
                                       r"commands are read from geometry_msgs/Twist or geometry_msgs/TwistStamped"):
        read_bag(bag, BagTopics(cmd_vel="/mocap_node/robot/pose"))
    with pytest.raises(InputError, match="same topic"):
        BagTopics(robot_pose="/a", object_pose="/a")
    with pytest.raises(InputError, match="same TF frame"):
        BagTopics(robot_frame="husky", object_frame="/husky")


def test_cli_refuses_bad_outputs_duplicates_and_truncated_bags(tmp_path):
    bag = write(tmp_path / "push", Shape())
    (tmp_path / "file").write_text("x")
    proc = run_cli("import-bag", str(bag), "--out", str(tmp_path / "file"))
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and "is a file" in proc.stderr
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    proc = run_cli("import-bag", str(bag), "--out", str(tmp_path / "busy"))
    assert proc.returncode == 2 and "other things than a dataset" in proc.stderr
    assert run_cli("import-bag", str(bag), "--out", str(tmp_path / "ds")).returncode == 0
    proc = run_cli("import-bag", str(bag), "--out", str(tmp_path / "ds"))
    assert proc.returncode == 2 and "already in the dataset (episode 0" in proc.stderr and "--allow-duplicate" in proc.stderr
    proc = run_cli("import-bag", str(bag), "--out", str(tmp_path / "ds"), "--allow-duplicate", "--json")
    assert proc.returncode == 0 and json.loads(proc.stdout.splitlines()[-1])["episodes"] == 2
    whole = write(tmp_path / "push.bag", Shape(fmt="ros1"))
    cut = tmp_path / "cut.bag"
    cut.write_bytes(whole.read_bytes()[: len(whole.read_bytes()) * 2 // 3])
    proc = run_cli("import-bag", str(cut), "--out", str(tmp_path / "ds3"))
    assert proc.returncode == 2 and "rosbag reindex" in proc.stderr and not (tmp_path / "ds3").exists()
    proc = run_cli("import-bag", str(bag), "--out", str(tmp_path / "ds4"), "--robot-topic", "/x", "--object-topic", "/x")
    assert proc.returncode == 2 and "same topic" in proc.stderr


def test_custom_types_need_their_definition_in_sqlite_bags(tmp_path):
    from bag_factory import CUSTOM_MSG

    bag = write(tmp_path / "custom", Shape(fmt="sqlite", pose="custom", strip_definitions=True))
    proc = run_cli("import-bag", str(bag), "--out", str(tmp_path / "ds"))
    assert proc.returncode == 2 and "--typedefs" in proc.stderr, proc.stderr
    typedef = tmp_path / "mocap_lab_msgs" / "msg" / "RigidBody.msg"
    typedef.parent.mkdir(parents=True)
    typedef.write_text(CUSTOM_MSG)
    proc = run_cli("import-bag", str(bag), "--out", str(tmp_path / "ds"), "--typedefs", str(typedef), "--json")
    assert proc.returncode == 0, proc.stderr
    check_push_rows(Dataset.open(tmp_path / "ds").arrays())


def test_kalman_form_equals_the_ukf_of_the_preprocessing():
    from mobipush.data.preprocess import kalman_velocities, ukf_velocities

    rng = np.random.default_rng(3)
    t = np.arange(400) * 0.1
    truth = np.column_stack([2 * np.sin(0.05 * t), 0.3 * np.cos(0.07 * t), 3.8 * np.sin(0.02 * t)])  # wraps at pi
    poses = truth + rng.normal(0.0, [0.002, 0.002, 0.0087], truth.shape)
    poses[:, 2] = (poses[:, 2] + np.pi) % (2 * np.pi) - np.pi
    fast, ukf = kalman_velocities(poses, 0.1, 0.002, 0.0087), ukf_velocities(poses, 0.1, 0.002, 0.0087)
    np.testing.assert_allclose(fast, ukf, atol=1e-10)
    assert np.abs(fast[100:, 2] - np.gradient(truth[:, 2], 0.1)[100:]).max() < 0.1  # it tracks the truth


def test_inspect_data_draws_figures_3_6_to_3_8(tmp_path):
    bag = write(tmp_path / "push", Shape())
    assert run_cli("import-bag", str(bag), "--out", str(tmp_path / "ds")).returncode == 0
    proc = run_cli("inspect-data", str(tmp_path / "ds"), "--plot", str(tmp_path / "fig.png"), "--episode", "0",
                   "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.splitlines()[-1])["plot"] == str(tmp_path / "fig.png")
    assert (tmp_path / "fig.png").read_bytes()[:4] == b"\x89PNG" and (tmp_path / "fig.png").stat().st_size > 20_000
    proc = run_cli("inspect-data", str(tmp_path / "ds"), "--plot", str(tmp_path / "x.png"), "--episode", "7")
    assert proc.returncode == 2 and "--episode 7" in proc.stderr and not (tmp_path / "x.png").exists()


def test_old_sqlite_bags_without_definitions_read_with_a_distribution(tmp_path):
    bag = write(tmp_path / "humble", Shape(fmt="sqlite", strip_definitions=True))  # as a Humble bag has none
    manifest = import_bags([bag], tmp_path / "ds", ImportConfig(limits="real", distro="humble"))
    assert manifest["episodes"] == 1
    check_push_rows(Dataset.open(tmp_path / "ds").arrays())
    proc = run_cli("import-bag", str(bag), "--out", str(tmp_path / "ds2"), "--distro", "kinetic")
    assert proc.returncode == 2 and "distro='kinetic' must be one of jazzy, humble" in proc.stderr
