"""Recorded bags into the dataset format, with the ``rosbags`` library (no ROS install needed).

One bag is one episode: a ROS 1 ``.bag``, a ROS 2 bag folder (sqlite3 or MCAP storage), or a bare ``.mcap`` or
``.db3`` file. It holds the two bodies' poses (any source of :mod:`mobipush.ros.bag_sources`: pose messages or
TF chains) and the commands (``Twist``, ``TwistStamped``, or, with ``commands="measured"``, the robot's measured
velocity). :func:`read_bag` reads them onto one clock (:mod:`mobipush.ros.bag_clock`); :func:`bag_rows` samples
them every control period: the latest pose of each body at each tick, velocities by the UKF of section 3.3 (in
its Kalman form, :func:`~mobipush.data.preprocess.kalman_velocities`), the command applied until the next tick
(zero once the last one is older than the base's command timeout), and the bumper contact from the poses as ``in_contact``
(:func:`~mobipush.data.preprocess.bumper_contact`). The spike and contact filters select the training transitions
when the dataset is used (:mod:`mobipush.models.features`); :func:`import_bags` reports how many rows each step
keeps, warns about what looks wrong (never in contact, a workspace over 50 m, commands outside the limit
profile), and refuses what must not become a dataset: no actions, a bag imported before, a folder that is not a
dataset.

:func:`convert_to_mcap` writes a ROS 1 bag again as a ROS 2 bag in MCAP storage (the ROS 1 data saver's second
copy); :class:`Rosbag2Writer` writes one from serialized messages (the ROS 2 data saver's).
"""

from __future__ import annotations

import hashlib
import math
import shutil
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from mobipush.core.state import CONTROL_PERIOD
from mobipush.data.dataset import appended_manifest, episode_table, shard_entries, write_episode, write_manifest
from mobipush.data.preprocess import ContactFilter, bumper_contact, contact_mask, kalman_velocities, spike_mask
from mobipush.data.schema import OBJECT_COLUMNS, ROBOT_COLUMNS
from mobipush.errors import InputError
from mobipush.geometry import wrap_angle
from mobipush.ros.bag_clock import CLOCK_CHOICES, Timing, time_sources
from mobipush.ros.bag_sources import (
    TF_TOPICS,
    TF_TYPE,
    BagError,
    CommandReader,
    PoseReader,
    TfReader,
    check_command_topic,
    check_pose_topic,
    planar,
)
from mobipush.spec.objects import parse_object_spec
from mobipush.spec.robots import HUSKY, parse_robot_spec

__all__ = ["BagError", "BagTopics", "ImportConfig", "BagStreams", "read_bag", "bag_rows", "import_bags",
           "convert_to_mcap", "Rosbag2Writer", "bag_digest"]

DISTROS = ("jazzy", "humble", "iron", "foxy", "noetic")
"""Type stores for ROS 2 bags that do not carry their message definitions (old sqlite3 bags)."""
COMMAND_SOURCES = ("topic", "measured")
WORKSPACE_WARNING_M = 50.0


@dataclass(frozen=True)
class BagTopics:
    """Where the poses and commands are (design.md section 7's defaults). With ``robot_frame`` and
    ``object_frame`` the poses come from TF (``/tf``, ``/tf_static``) instead, composed up to ``world_frame``
    (None: the root of each chain)."""

    robot_pose: str = "/mocap_node/robot/pose"
    object_pose: str = "/mocap_node/object/pose"
    cmd_vel: str = "/cmd_vel"
    robot_frame: str | None = None
    object_frame: str | None = None
    world_frame: str | None = None

    def __post_init__(self) -> None:
        if (self.robot_frame is None) != (self.object_frame is None):
            raise InputError("TF poses need both --robot-frame and --object-frame")
        if self.tf and self.robot_frame.lstrip("/") == self.object_frame.lstrip("/"):
            raise InputError(f"the robot and the object cannot be the same TF frame ({self.robot_frame})")
        if not self.tf and self.robot_pose == self.object_pose:
            raise InputError(f"the robot and the object cannot be on the same topic ({self.robot_pose}); "
                             "name each body's topic with --robot-topic and --object-topic")

    @property
    def tf(self) -> bool:
        return self.robot_frame is not None


@dataclass(frozen=True)
class ImportConfig:
    """Args:
        topics: where the poses and commands are.
        obj: the object spec (the manifest's geometry).
        limits: the limit profile the robot ran under (commands outside it are reported).
        command_timeout: a command older than this is zero (the base's own timeout) [s].
        position_std, angle_std: the mocap's noise, for the UKF.
        max_pose_age: a tick whose latest pose of either body is older than this is a tracking gap: no row, and
            ``step`` skips it (training takes no transition across it) [s].
        contact: the eq 3.16-3.17 test (the training filter, counted in the report).
        commands: ``topic`` (``topics.cmd_vel``) or ``measured`` (the robot's measured velocity, for bags without
            commands; marked in the manifest).
        up_axis: ``z``, or ``y`` for a Y-up world (Motive's streaming default).
        clock: ``align`` or ``refuse`` topics whose clocks disagree (:mod:`mobipush.ros.bag_clock`).
        clock_tolerance: clocks this close agree [s].
        distro: the type store for ROS 2 bags without stored message definitions.
        typedefs: ``.msg`` files of custom types (``.../PACKAGE/msg/TYPE.msg``), registered before reading.
        allow_duplicate: import a bag whose content is already in the dataset.
    """

    topics: BagTopics = field(default_factory=BagTopics)
    obj: str = "box"
    limits: str = "real"
    robot: str = "husky"
    command_timeout: float = 0.5
    position_std: float = 0.002
    angle_std: float = 0.005
    max_pose_age: float = 0.25
    contact: ContactFilter | None = None
    commands: str = "topic"
    up_axis: str = "z"
    clock: str = "align"
    clock_tolerance: float = 0.2
    distro: str = "jazzy"
    typedefs: tuple[str, ...] = ()
    allow_duplicate: bool = False

    def __post_init__(self) -> None:
        parse_object_spec(self.obj)
        robot = parse_robot_spec(self.robot)
        robot.limits(self.limits)
        if self.contact is None:  # eq 3.16-3.17 for this robot's bumper and this object
            object.__setattr__(self, "contact", ContactFilter.for_robot(robot.geometry, parse_object_spec(self.obj))
                               if robot != HUSKY else ContactFilter())
        if not (math.isfinite(self.command_timeout) and self.command_timeout > 0):
            raise InputError(f"command_timeout={self.command_timeout} must be positive")
        for name, value, choices in (("commands", self.commands, COMMAND_SOURCES), ("up_axis", self.up_axis, ("z", "y")),
                                     ("clock", self.clock, CLOCK_CHOICES), ("distro", self.distro, DISTROS)):
            if value not in choices:
                raise InputError(f"{name}={value!r} must be one of {', '.join(choices)}")
        if not (math.isfinite(self.clock_tolerance) and self.clock_tolerance > 0):
            raise InputError(f"clock_tolerance={self.clock_tolerance} must be positive")


@dataclass
class BagStreams:
    """What a bag holds, on one clock: ``robot (N, 4)`` and ``object (M, 4)`` rows ``[t, x, y, yaw]``,
    ``commands (C, 3)`` rows ``[t, v, omega]`` [s, m, rad], and how they were timed."""

    robot: np.ndarray
    object: np.ndarray
    commands: np.ndarray
    timing: Timing = field(default_factory=Timing)
    sources: dict[str, str] = field(default_factory=dict)


def bag_digest(path: str | Path) -> str:
    """SHA-256 of a bag's content (a folder's files in name order), to recognise a bag imported before."""
    path = Path(path)
    digest = hashlib.sha256()
    files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file() and p.name != "metadata.yaml")
    for file in files:
        with open(file, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
    return digest.hexdigest()


def _typestore(config: ImportConfig):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore({"jazzy": Stores.ROS2_JAZZY, "humble": Stores.ROS2_HUMBLE, "iron": Stores.ROS2_IRON,
                           "foxy": Stores.ROS2_FOXY, "noetic": Stores.ROS1_NOETIC}[config.distro])
    for typedef in config.typedefs:
        path = Path(typedef)
        if not path.is_file() or path.suffix != ".msg" or path.parent.name != "msg":
            raise InputError(f"--typedefs {typedef}: give a message definition file .../PACKAGE/msg/TYPE.msg")
        name = f"{path.parent.parent.name}/msg/{path.stem}"
        try:
            store.register(get_types_from_msg(path.read_text(), name))
        except Exception as err:  # rosbags' parser errors
            raise InputError(f"--typedefs {typedef}: not a valid message definition ({err})") from None
    return store


def _open_error(path: Path, err: Exception) -> BagError:
    text = f"{type(err).__name__}: {err}"
    hint = ""
    if path.suffix == ".bag" and ("index" in str(err).lower() or "chunk" in str(err).lower()):
        hint = "; the bag looks truncated (a recording that was not closed): run `rosbag reindex` on it first"
    elif "not found" in str(err).lower() or "unknown" in str(err).lower() or "typ" in str(err).lower():
        hint = ("; a message type the bag does not define: register it with --typedefs PACKAGE/msg/TYPE.msg, or "
                "choose the ROS 2 distribution it was recorded with (--distro)")
    return BagError(f"bag {path} cannot be read: {text}{hint}")


def read_bag(path: str | Path, config: ImportConfig | BagTopics | None = None) -> BagStreams:
    """The poses and commands of one bag, on one clock (see the module and :class:`ImportConfig`)."""
    from rosbags.highlevel import AnyReader

    if isinstance(config, BagTopics):
        config = ImportConfig(topics=config)
    config = config or ImportConfig()
    topics = config.topics
    path = Path(path)
    if not path.exists():
        raise BagError(f"bag {path} does not exist")
    try:
        reader = AnyReader([path], default_typestore=_typestore(config))
        reader.open()
    except InputError:
        raise
    except Exception as err:  # rosbags raises its own reader errors for corrupt or foreign files
        raise _open_error(path, err) from None
    try:
        types = {}
        for c in reader.connections:
            types.setdefault(c.topic, c.msgtype)
        fielddefs = reader.typestore.fielddefs
        readers: dict[str, object] = {}
        wanted = [topics.robot_pose, topics.object_pose] if not topics.tf else list(TF_TOPICS)
        if config.commands == "topic":
            wanted.append(topics.cmd_vel)
        present = sorted(types)
        if topics.tf:
            if "/tf" not in types:
                raise BagError(f"bag {path} has no /tf topic for the TF poses (it has {', '.join(present)})")
            for topic in TF_TOPICS:
                if topic in types and types[topic] != TF_TYPE:
                    raise BagError(f"topic {topic} has type {types[topic]}, not {TF_TYPE}")
            tf = TfReader()
        missing = [t for t in wanted if t not in types and t not in TF_TOPICS]
        if missing:
            raise BagError(f"bag {path} has no topic {', '.join(missing)} (it has {', '.join(present)}); name the "
                           "topics with --robot-topic/--object-topic/--cmd-topic, or TF frames with --robot-frame/"
                           "--object-frame" + (", or --commands measured" if topics.cmd_vel in missing else ""))
        if not topics.tf:
            for name, topic in (("robot", topics.robot_pose), ("object", topics.object_pose)):
                readers[topic] = PoseReader(name, topic, types[topic], check_pose_topic(topic, types[topic], fielddefs))
        if config.commands == "topic":
            check_command_topic(topics.cmd_vel, types[topics.cmd_vel])
            readers[topics.cmd_vel] = CommandReader(topics.cmd_vel, types[topics.cmd_vel])
        connections = [c for c in reader.connections if c.topic in wanted]
        for connection, stamp_ns, raw in reader.messages(connections=connections):
            msg = reader.deserialize(raw, connection.msgtype)
            if topics.tf and connection.topic in TF_TOPICS:
                tf.add(stamp_ns * 1e-9, msg, static=connection.topic == "/tf_static")
            else:
                readers[connection.topic].add(stamp_ns * 1e-9, msg)
    except BagError:
        raise
    except Exception as err:
        raise _open_error(path, err) from None
    finally:
        reader.close()
    if topics.tf:
        poses = [tf.samples("robot", topics.robot_frame, topics.world_frame),
                 tf.samples("object", topics.object_frame, topics.world_frame)]
    else:
        poses = [readers[topics.robot_pose].samples(), readers[topics.object_pose].samples()]
    sources = poses + ([readers[topics.cmd_vel].samples()] if config.commands == "topic" else [])
    for s in sources:
        if len(s) == 0 and s.name != "commands":
            raise BagError(f"bag {path}: {s.source} holds no messages")
    times, timing = time_sources(sources, config.clock, config.clock_tolerance)
    rows = {}
    for s, t in zip(sources, times, strict=True):
        if s.name == "commands":
            rows["commands"] = np.column_stack([t, s.values]).reshape(-1, 3)
        else:
            norms = np.linalg.norm(s.values[:, 3:7], axis=1)
            if np.any(~(norms > 1e-6)):
                raise BagError(f"{s.source}: {int(np.sum(~(norms > 1e-6)))} poses have a zero quaternion")
            rows[s.name] = np.column_stack([t, planar(s.values, config.up_axis)])
    commands = rows.get("commands", np.zeros((0, 3)))
    return BagStreams(rows["robot"], rows["object"], commands, timing,
                      {s.name: s.source for s in sources})


def _latest(samples: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Rows of ``samples (N, 1+k)`` (sorted by their time column) last at or before each of ``times (T,)``."""
    index = np.searchsorted(samples[:, 0], times + 1e-6, side="right") - 1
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
    origin = min(streams.robot[0, 0], streams.object[0, 0])  # small numbers: epoch times lose sub-us precision
    streams = BagStreams(*(np.column_stack([s[:, 0] - origin, s[:, 1:]]) if len(s) else s
                           for s in (streams.robot, streams.object, streams.commands)), streams.timing, streams.sources)
    start = max(streams.robot[0, 0], streams.object[0, 0])
    end = min(streams.robot[-1, 0], streams.object[-1, 0])
    ticks = start + dt * np.arange(max(0, int(math.floor((end - start) / dt + 1e-9)) + 1))
    if len(ticks) < 2:
        spans = {name: (s[0, 0], s[-1, 0]) for name, s in (("robot", streams.robot), ("object", streams.object))}
        raise BagError(f"the bag's poses overlap for {max(0.0, end - start):.2f} s only (robot "
                       f"{spans['robot'][0]:.2f}-{spans['robot'][1]:.2f} s, object {spans['object'][0]:.2f}-"
                       f"{spans['object'][1]:.2f} s); an episode needs {2 * dt:g} s")
    robot_rows, object_rows = _latest(streams.robot, ticks), _latest(streams.object, ticks)
    fresh = (ticks - robot_rows[:, 0] <= config.max_pose_age) & (ticks - object_rows[:, 0] <= config.max_pose_age)
    robot_pose, object_pose = robot_rows[:, 1:4].copy(), object_rows[:, 1:4].copy()
    for pose in (robot_pose, object_pose):
        pose[:, 2] = wrap_angle(pose[:, 2])
    rv, ov = np.zeros((len(ticks), 3)), np.zeros((len(ticks), 3))
    for segment in _runs(fresh):  # the UKF (its Kalman form) over each stretch of fresh poses; a gap restarts it
        rv[segment] = kalman_velocities(robot_pose[segment], dt, config.position_std, config.angle_std)
        ov[segment] = kalman_velocities(object_pose[segment], dt, config.position_std, config.angle_std)
    theta = robot_pose[:, 2]
    robot = np.column_stack([robot_pose, np.cos(theta) * rv[:, 0] + np.sin(theta) * rv[:, 1], rv[:, 2]])
    obj = np.column_stack([object_pose, ov])
    commands = np.zeros((len(ticks), 2))
    if config.commands == "measured":  # what the base did over each period: its velocity at the period's end
        commands[:-1] = robot[1:, 3:5]
    elif len(streams.commands):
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
    geometry = parse_robot_spec(config.robot).geometry
    in_contact = np.array([bumper_contact(r, o, spec, geometry).in_contact for r, o in zip(robot, obj, strict=True)])
    n = len(keep)
    return {
        "step": keep, "time": ticks - ticks[0],
        **{c: robot[:, i] for i, c in enumerate(ROBOT_COLUMNS)},
        **{c: obj[:, i] for i, c in enumerate(OBJECT_COLUMNS)},
        "command_v": commands[:, 0], "command_omega": commands[:, 1], "in_contact": in_contact,
        "touching": in_contact, "contact_gap": np.full(n, np.nan), "contact_angle": np.full(n, np.nan),
        "friction": np.full(n, np.nan), "last": np.arange(n) == n - 1,
    }


def episode_report(bag: Path, streams: BagStreams, rows: dict, config: ImportConfig) -> dict:
    """What one bag gave: its time bases, the rows kept and dropped at each step, and warnings. Raises
    :class:`BagError` for a bag without actions (every command zero or stale), which must not become a dataset."""
    robot = np.column_stack([rows[c] for c in ROBOT_COLUMNS])
    obj = np.column_stack([rows[c] for c in OBJECT_COLUMNS])
    contact, spikes = contact_mask(robot, obj, config.contact), spike_mask(robot, obj)
    commands = np.column_stack([rows["command_v"], rows["command_omega"]])
    moving = np.any(commands != 0.0, axis=1)
    in_contact = rows["in_contact"]
    what = "measured velocities" if config.commands == "measured" else f"commands on {config.topics.cmd_vel}"
    if not moving.any():
        reason = ("the topic holds no messages" if config.commands == "topic" and len(streams.commands) == 0
                  else f"they are zero, or older than the {config.command_timeout:g} s command timeout at every tick "
                       "(check the clocks of the topics: --clock)")
        raise BagError(f"bag {bag}: no actions: the {what} give a zero command in every row ({reason}); "
                       "nothing was written")
    if in_contact.any() and not moving[in_contact].any():
        raise BagError(f"bag {bag}: no actions while in contact: every row with the object on the bumper has a zero "
                       f"command ({what}); nothing was written")
    warnings = list(streams.timing.warnings)
    if not in_contact.any():
        warnings.append("the robot and the object are never within contact distance (wrong topics or frames, an "
                        "up axis other than z: --up-axis, or another object: --obj)")
    xy = np.vstack([robot[:, 0:2], obj[:, 0:2]])
    span = float(np.max(np.ptp(xy, axis=0)))
    if span > WORKSPACE_WARNING_M:
        warnings.append(f"the poses span {span:.1f} m (more than {WORKSPACE_WARNING_M:g} m): a camera frame or "
                        "another unit than metres?")
    limits = parse_robot_spec(config.robot).limits(config.limits)
    source_commands = streams.commands[:, 1:3] if config.commands == "topic" else commands
    outside = ((source_commands[:, 0] > limits.v_max + 1e-6) | (source_commands[:, 0] < limits.v_min - 1e-6)
               | (np.abs(source_commands[:, 1]) > limits.omega_max + 1e-6))
    if outside.any():
        v, w = source_commands[outside, 0], source_commands[outside, 1]
        worst_v = float(v[np.argmax(np.abs(np.clip(v, None, limits.v_min) - limits.v_min) +
                                    np.abs(np.clip(v, limits.v_max, None) - limits.v_max))])
        warnings.append(f"{int(outside.sum())} of {len(source_commands)} commands leave the {limits.name} limits "
                        f"(v in [{limits.v_min:g}, {limits.v_max:g}] m/s, |omega| <= {limits.omega_max:g} rad/s): "
                        f"worst v {worst_v:+.3f} m/s, worst |omega| {float(np.max(np.abs(w))):.3f} rad/s")
    ticks = int(rows["step"][-1]) + 1
    return {"bag": str(bag), "rows": len(rows["step"]), "time_bases": streams.timing.time_bases,
            "clock_offsets_s": streams.timing.offsets, "sources": streams.sources,
            "steps": {"ticks": ticks, "dropped_tracking_gaps": ticks - len(rows["step"]),
                      "rows": len(rows["step"]), "dropped_no_contact": int(np.sum(~contact)),
                      "dropped_spikes": int(np.sum(contact & ~spikes)),
                      "passing_filters": int(np.sum(contact & spikes))},
            "warnings": warnings}


def _checked_out(out: Path) -> list[dict]:
    """The episodes already in ``out`` (empty when it does not exist); a file, or a folder that holds other things
    than a dataset, is refused."""
    if out.is_file():
        raise InputError(f"--out {out} is a file; give a dataset folder (new, empty, or a dataset to append to)")
    if out.is_dir() and any(out.iterdir()) and not (out / "manifest.json").is_file():
        raise InputError(f"--out {out} is a folder that holds other things than a dataset; give a new or empty "
                         "folder, or a dataset to append to")
    return shard_entries(out) if out.is_dir() else []


def import_bags(bags, out: str | Path, config: ImportConfig | None = None) -> dict:
    """Import each bag as one episode into the dataset folder ``out`` (appended after what is there); the manifest,
    with ``reports`` (one per bag: time bases, rows kept and dropped, warnings).

    Every bag is read and checked before anything is written; every shard and the manifest are written atomically,
    the manifest after each bag, so an interrupted import keeps the bags it finished.
    """
    config = config or ImportConfig()
    out = Path(out)
    bags = [Path(b) for b in bags]
    if not bags:
        raise BagError("no bag given")
    existing = _checked_out(out)
    previous = _imported_digests(out)
    digests = [bag_digest(b) if b.exists() else "" for b in bags]
    for bag, digest in zip(bags, digests, strict=True):
        twice = digest in previous or digests.count(digest) > 1
        if digest and twice and not config.allow_duplicate:
            where = previous.get(digest, "this import")
            raise BagError(f"bag {bag} is already in the dataset ({where}: the same content, sha256 {digest[:12]}); "
                           "pass --allow-duplicate to import it again")
    streams = [read_bag(b, config) for b in bags]
    tables = [bag_rows(s, config) for s in streams]
    reports = [episode_report(b, s, r, config) for b, s, r in zip(bags, streams, tables, strict=True)]
    out.mkdir(parents=True, exist_ok=True)
    first = max((e["episode"] for e in existing), default=-1) + 1
    sources = _previous_sources(out)
    for offset, (bag, rows, digest) in enumerate(zip(bags, tables, digests, strict=True)):
        write_episode(out, first + offset, episode_table(first + offset, rows))
        sources.append({"episode": first + offset, "bag": str(bag), "rows": len(rows["step"]), "sha256": digest,
                        "time_bases": reports[offset]["time_bases"],
                        "clock_offsets_s": reports[offset]["clock_offsets_s"]})
        manifest = import_manifest(out, config, sources)
        write_manifest(out, manifest)
    manifest["rows_passing_filters"] = sum(r["steps"]["passing_filters"] for r in reports)
    manifest["reports"] = reports
    return manifest


def _previous_sources(out: Path) -> list[dict]:
    import json

    path = out / "manifest.json"
    if not path.is_file():
        return []
    return list(json.loads(path.read_text()).get("bags", []))


def _imported_digests(out: Path) -> dict[str, str]:
    return {s["sha256"]: f"episode {s['episode']}" for s in _previous_sources(out) if s.get("sha256")}


def import_manifest(out: Path, config: ImportConfig, sources: list[dict]) -> dict:
    settings = {"topics": asdict(config.topics), "command_timeout": config.command_timeout,
                "position_std": config.position_std, "angle_std": config.angle_std, "commands": config.commands,
                "up_axis": config.up_axis, "clock": config.clock}
    robot = parse_robot_spec(config.robot)
    return appended_manifest(out, asdict(parse_object_spec(config.obj)), asdict(robot.geometry),
                             asdict(robot.limits(config.limits)), "bag",
                             "recorded" if config.commands == "topic" else "recorded, measured commands",
                             bags=sources, **{"import": settings})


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
        # a folder of the final name inside a hidden one, so the data file inside gets the final name too
        self._holder = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", dir=self.path.parent))
        self._tmp = self._holder / self.path.name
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
        shutil.rmtree(self._holder, ignore_errors=True)
        return self.path
