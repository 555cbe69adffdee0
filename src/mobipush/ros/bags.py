"""Recorded bags into the dataset format, with the ``rosbags`` library (no ROS install needed).

A bag of one episode (ROS 1 ``.bag``, or a ROS 2 bag folder in sqlite3 or MCAP storage) holds the two mocap
poses (``geometry_msgs/PoseStamped``) and the commands (``geometry_msgs/Twist``). :func:`bag_rows` samples it
every control period: the latest pose of each body at each tick, velocities by the UKF of section 3.3
(:func:`~mobipush.data.preprocess.ukf_velocities`), the command applied until the next tick (zero once the
last one is older than the base's command timeout), and the bumper contact from the poses as ``in_contact``
(:func:`~mobipush.data.preprocess.bumper_contact`).
The spike filter and the contact filter select the training transitions when the dataset is used
(:mod:`mobipush.models.features`), as for every other dataset; :func:`import_bags` reports how many rows pass.

:func:`convert_to_mcap` writes a ROS 1 bag again as a ROS 2 bag in MCAP storage (the data saver's second copy,
for ROS 2 users and Foxglove); :func:`import_bags` reads those back as well.
"""

from __future__ import annotations

import math
import shutil
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from mobipush.core.state import CONTROL_PERIOD
from mobipush.data.dataset import appended_manifest, episode_table, shard_entries, write_episode, write_manifest
from mobipush.data.preprocess import ContactFilter, bumper_contact, contact_mask, spike_mask, ukf_velocities
from mobipush.data.schema import OBJECT_COLUMNS, ROBOT_COLUMNS
from mobipush.errors import InputError
from mobipush.geometry import wrap_angle
from mobipush.objects import parse_object_spec
from mobipush.robot import RobotGeometry, limit_profile


class BagError(InputError):
    """A bag that cannot be read or lacks a topic; the message names it."""


@dataclass(frozen=True)
class BagTopics:
    """Topic names in the bag (design.md section 7's defaults)."""

    robot_pose: str = "/mocap_node/robot/pose"
    object_pose: str = "/mocap_node/object/pose"
    cmd_vel: str = "/cmd_vel"


@dataclass(frozen=True)
class ImportConfig:
    """Args:
        topics: where the poses and commands are.
        obj: the object spec (the manifest's geometry).
        limits: the limit profile the robot ran under.
        command_timeout: a command older than this is zero (the base's own timeout) [s].
        position_std, angle_std: the mocap's noise, for the UKF.
        max_pose_age: a tick whose latest pose of either body is older than this is a tracking gap: no row, and
            ``step`` skips it (training takes no transition across it) [s].
        contact: the eq 3.16-3.17 test (the training filter, counted in the report).
    """

    topics: BagTopics = field(default_factory=BagTopics)
    obj: str = "box"
    limits: str = "real"
    command_timeout: float = 0.5
    position_std: float = 0.002
    angle_std: float = 0.005
    max_pose_age: float = 0.25
    contact: ContactFilter = field(default_factory=ContactFilter)

    def __post_init__(self) -> None:
        parse_object_spec(self.obj)
        limit_profile(self.limits)
        if not (math.isfinite(self.command_timeout) and self.command_timeout > 0):
            raise InputError(f"command_timeout={self.command_timeout} must be positive")


@dataclass
class BagStreams:
    """What a bag holds: ``robot (N, 4)`` and ``object (M, 4)`` rows ``[t, x, y, yaw]``, ``commands (C, 3)``
    rows ``[t, v, omega]`` (t in seconds, header stamps for poses, receipt times for commands)."""

    robot: np.ndarray
    object: np.ndarray
    commands: np.ndarray


def _yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def read_bag(path: str | Path, topics: BagTopics | None = None) -> BagStreams:
    """The poses and commands of a ROS 1 or ROS 2 bag."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    topics = topics or BagTopics()
    path = Path(path)
    if not path.exists():
        raise BagError(f"bag {path} does not exist")
    wanted = {topics.robot_pose: "robot", topics.object_pose: "object", topics.cmd_vel: "cmd"}
    rows: dict[str, list] = {"robot": [], "object": [], "cmd": []}
    try:
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            present = {c.topic for c in reader.connections}
            missing = [t for t in wanted if t not in present]
            if missing:
                raise BagError(f"bag {path} has no topic {', '.join(missing)} (it has {', '.join(sorted(present))}); "
                               "name the topics with --robot-topic/--object-topic/--cmd-topic")
            connections = [c for c in reader.connections if c.topic in wanted]
            for connection, stamp_ns, raw in reader.messages(connections=connections):
                msg = reader.deserialize(raw, connection.msgtype)
                kind = wanted[connection.topic]
                if kind == "cmd":
                    rows["cmd"].append((stamp_ns * 1e-9, msg.linear.x, msg.angular.z))
                else:
                    stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
                    p = msg.pose.position
                    rows[kind].append((stamp, p.x, p.y, _yaw(msg.pose.orientation)))
    except BagError:
        raise
    except Exception as err:  # rosbags raises its own reader errors for corrupt or foreign files
        raise BagError(f"bag {path} cannot be read: {type(err).__name__}: {err}") from None
    as_array = {k: np.array(sorted(v), dtype=float).reshape(-1, 4 if k != "cmd" else 3) for k, v in rows.items()}
    return BagStreams(as_array["robot"], as_array["object"], as_array["cmd"])


def _latest(samples: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Rows of ``samples (N, 1+k)`` (sorted by their time column) last at or before each of ``times (T,)``."""
    index = np.searchsorted(samples[:, 0], times + 1e-9, side="right") - 1
    return samples[np.clip(index, 0, None)]


def _runs(mask: np.ndarray) -> list[slice]:
    """The slices of consecutive True entries of ``mask``."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return [slice(a, b) for a, b in zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0], strict=True)]


def bag_rows(streams: BagStreams, config: ImportConfig | None = None, dt: float = CONTROL_PERIOD) -> dict[str, np.ndarray]:
    """The dataset rows of one episode: a tick every ``dt`` from when both bodies are tracked to the last pose,
    ``step`` the tick's index (ticks in a tracking gap left out)."""
    config = config or ImportConfig()
    if len(streams.robot) < 2 or len(streams.object) < 2:
        raise BagError(f"a bag needs poses of both bodies; it has {len(streams.robot)} robot and "
                       f"{len(streams.object)} object poses")
    start = max(streams.robot[0, 0], streams.object[0, 0])
    end = min(streams.robot[-1, 0], streams.object[-1, 0])
    ticks = start + dt * np.arange(int(math.floor((end - start) / dt + 1e-9)) + 1)
    if len(ticks) < 2:
        raise BagError(f"the bag's poses overlap for {end - start:.2f} s only; an episode needs {2 * dt:g} s")
    robot_rows, object_rows = _latest(streams.robot, ticks), _latest(streams.object, ticks)
    fresh = (ticks - robot_rows[:, 0] <= config.max_pose_age) & (ticks - object_rows[:, 0] <= config.max_pose_age)
    robot_pose, object_pose = robot_rows[:, 1:4].copy(), object_rows[:, 1:4].copy()
    for pose in (robot_pose, object_pose):
        pose[:, 2] = wrap_angle(pose[:, 2])
    rv, ov = np.zeros((len(ticks), 3)), np.zeros((len(ticks), 3))
    for segment in _runs(fresh):  # the UKF runs over each stretch of fresh poses; a tracking gap restarts it
        rv[segment] = ukf_velocities(robot_pose[segment], dt, config.position_std, config.angle_std)
        ov[segment] = ukf_velocities(object_pose[segment], dt, config.position_std, config.angle_std)
    theta = robot_pose[:, 2]
    robot = np.column_stack([robot_pose, np.cos(theta) * rv[:, 0] + np.sin(theta) * rv[:, 1], rv[:, 2]])
    obj = np.column_stack([object_pose, ov])
    commands = np.zeros((len(ticks), 2))
    if len(streams.commands):
        until = ticks + dt - 1e-9
        last = _latest(streams.commands, until)
        current = (streams.commands[0, 0] <= until) & (until - last[:, 0] <= config.command_timeout)
        commands[current] = last[current, 1:3]
    keep = np.nonzero(fresh)[0]
    if len(keep) < 2:
        raise BagError(f"the bag has fewer than two ticks with fresh poses of both bodies (max age {config.max_pose_age} s)")
    ticks, robot, obj, commands = ticks[keep], robot[keep], obj[keep], commands[keep]
    commands[-1] = 0.0  # the last row holds the final state
    spec = parse_object_spec(config.obj)
    in_contact = np.array([bumper_contact(r, o, spec).in_contact for r, o in zip(robot, obj, strict=True)])
    n = len(keep)
    return {
        "step": keep, "time": ticks - ticks[0],
        **{c: robot[:, i] for i, c in enumerate(ROBOT_COLUMNS)},
        **{c: obj[:, i] for i, c in enumerate(OBJECT_COLUMNS)},
        "command_v": commands[:, 0], "command_omega": commands[:, 1], "in_contact": in_contact,
        "touching": in_contact, "contact_gap": np.full(n, np.nan), "contact_angle": np.full(n, np.nan),
        "friction": np.full(n, np.nan), "last": np.arange(n) == n - 1,
    }


def import_bags(bags, out: str | Path, config: ImportConfig | None = None) -> dict:
    """Import each bag as one episode into the dataset folder ``out`` (appended after what is there); the manifest.

    Every shard and the manifest are written atomically, the manifest after each bag, so an interrupted import
    keeps the bags it finished.
    """
    config = config or ImportConfig()
    out = Path(out)
    bags = [Path(b) for b in bags]
    if not bags:
        raise BagError("no bag given")
    streams = [read_bag(b, config.topics) for b in bags]  # every bag readable before anything is written
    tables = [bag_rows(s, config) for s in streams]
    out.mkdir(parents=True, exist_ok=True)
    existing = shard_entries(out)
    first = max((e["episode"] for e in existing), default=-1) + 1
    kept = 0
    sources = []
    for offset, (bag, rows) in enumerate(zip(bags, tables, strict=True)):
        robot = np.column_stack([rows[c] for c in ROBOT_COLUMNS])
        obj = np.column_stack([rows[c] for c in OBJECT_COLUMNS])
        kept += int(np.sum(contact_mask(robot, obj, config.contact) & spike_mask(robot, obj)))
        write_episode(out, first + offset, episode_table(first + offset, rows))
        sources.append({"episode": first + offset, "bag": str(bag), "rows": len(rows["step"])})
        manifest = import_manifest(out, config, sources)
        write_manifest(out, manifest)
    manifest["rows_passing_filters"] = kept
    return manifest


def import_manifest(out: Path, config: ImportConfig, sources: list[dict]) -> dict:
    return appended_manifest(out, asdict(parse_object_spec(config.obj)), asdict(RobotGeometry()),
                             asdict(limit_profile(config.limits)), "bag", "recorded", bags=sources,
                             **{"import": {"topics": asdict(config.topics), "command_timeout": config.command_timeout,
                                           "position_std": config.position_std, "angle_std": config.angle_std}})


def convert_to_mcap(bag: str | Path, dst: str | Path) -> Path:
    """Write the ROS 1 ``bag`` again as a ROS 2 bag folder ``dst`` in MCAP storage (atomically: a temporary folder
    renamed when complete)."""
    from rosbags.convert import convert
    from rosbags.typesys import Stores, get_typestore

    dst = Path(dst)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dst.name}.", dir=dst.parent)) / dst.name
    try:
        convert([Path(bag)], tmp, "mcap", 9, None, "file", get_typestore(Stores.ROS1_NOETIC),
                get_typestore(Stores.ROS2_HUMBLE), [], [], [], [])
        if dst.exists():
            shutil.rmtree(dst)
        tmp.rename(dst)
    finally:
        shutil.rmtree(tmp.parent, ignore_errors=True)
    return dst


class Rosbag2Writer:
    """A ROS 2 bag folder in MCAP storage, written from serialized (CDR) messages: the ROS 2 data saver's bags.
    It is written under a temporary name and renamed when complete, so a bag that exists is whole.

    Example::

        bag = Rosbag2Writer("episode-000000-mcap")
        bag.write("/cmd_vel", "geometry_msgs/Twist", cdr_bytes, stamp_ns)
        bag.close()
    """

    def __init__(self, path: str | Path):
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(f".{self.path.name}.tmp")
        if self._tmp.exists():
            shutil.rmtree(self._tmp)
        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        self._writer = Writer(self._tmp, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections: dict[str, object] = {}
        self.messages = 0

    def write(self, topic: str, msgtype: str, data: bytes, stamp_ns: int) -> None:
        """``data``: one message of ``msgtype`` (``package/Type`` or ``package/msg/Type``) in CDR."""
        connection = self._connections.get(topic)
        if connection is None:
            package, _, name = msgtype.replace("/msg/", "/").partition("/")
            connection = self._writer.add_connection(topic, f"{package}/msg/{name}", typestore=self._typestore)
            self._connections[topic] = connection
        self._writer.write(connection, int(stamp_ns), data)
        self.messages += 1

    def close(self) -> Path:
        self._writer.close()
        if self.path.exists():
            shutil.rmtree(self.path)
        self._tmp.rename(self.path)
        return self.path
