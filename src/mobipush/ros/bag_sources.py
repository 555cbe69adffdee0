"""What a recorded bag's topics hold, as timed samples: poses from any of the message types labs record (or from
TF chains), commands from ``Twist`` or ``TwistStamped``, each with both its header stamps and its receipt times
(the bag's own clock), so that :mod:`mobipush.ros.bag_clock` can choose one time base for all of them.

Accepted pose sources (:data:`POSE_TYPES`): ``geometry_msgs/PoseStamped``, ``PoseWithCovarianceStamped``,
``nav_msgs/Odometry``, ``geometry_msgs/TransformStamped``, a custom message with a ``header`` and a ``pose``
field (a ``geometry_msgs/Pose``, ``PoseStamped`` or ``PoseWithCovariance``), and TF (``/tf``, ``/tf_static``:
``tf2_msgs/TFMessage``) through the chain from a body's frame up to the world frame. Commands
(:data:`COMMAND_TYPES`): ``geometry_msgs/Twist`` and ``TwistStamped``. A topic of another type is refused before
any message is read, with its type and the accepted ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from mobipush.errors import InputError

POSE_TYPES = ("geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/PoseWithCovarianceStamped",
              "nav_msgs/msg/Odometry", "geometry_msgs/msg/TransformStamped")
COMMAND_TYPES = ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped")
TF_TYPE = "tf2_msgs/msg/TFMessage"
TF_TOPICS = ("/tf", "/tf_static")
_POSE_FIELD_TYPES = ("geometry_msgs/msg/Pose", "geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/PoseWithCovariance")

Y_UP_TO_Z_UP = Rotation.from_euler("x", 90, degrees=True)
"""A Y-up world (Motive's default streaming frame) turned Z-up: (x, y, z) -> (x, -z, y)."""


class BagError(InputError):
    """A bag that cannot be read, lacks a topic, or holds something that must not be imported; the message
    names it."""


@dataclass
class Samples:
    """The raw samples of one source.

    Attributes:
        name: ``robot``, ``object`` or ``commands``.
        source: where they came from (a topic, or ``tf:PARENT->...->CHILD``).
        msgtype: the message type.
        receipt: ``(N,)`` bag (receipt) times [s].
        header: ``(N,)`` header stamps [s]; NaN where the type has none.
        values: poses ``(N, 7)`` ``x, y, z, qx, qy, qz, qw``; commands ``(N, 2)`` ``v, omega``.
    """

    name: str
    source: str
    msgtype: str
    receipt: np.ndarray
    header: np.ndarray
    values: np.ndarray

    def __len__(self) -> int:
        return len(self.receipt)

    def sorted(self) -> Samples:
        order = np.argsort(self.receipt, kind="stable")
        return Samples(self.name, self.source, self.msgtype, self.receipt[order], self.header[order],
                       self.values[order])


def pose_path(msgtype: str, fielddefs: dict) -> tuple[str, ...] | None:
    """The attribute path from a message of ``msgtype`` to its ``geometry_msgs/Pose`` (or ``Transform``), or None
    when the type carries no pose this importer understands."""
    known = {"geometry_msgs/msg/PoseStamped": ("pose",), "geometry_msgs/msg/PoseWithCovarianceStamped": ("pose", "pose"),
             "nav_msgs/msg/Odometry": ("pose", "pose"), "geometry_msgs/msg/TransformStamped": ("transform",)}
    if msgtype in known:
        return known[msgtype]
    definition = fielddefs.get(msgtype)
    if definition is None:
        return None
    fields = dict(definition[1])
    kind = fields.get("pose")
    if "header" not in fields or kind is None or kind[1] not in _POSE_FIELD_TYPES:
        return None
    return {"geometry_msgs/msg/Pose": ("pose",), "geometry_msgs/msg/PoseStamped": ("pose", "pose"),
            "geometry_msgs/msg/PoseWithCovariance": ("pose", "pose")}[kind[1]]


def check_pose_topic(topic: str, msgtype: str, fielddefs: dict) -> tuple[str, ...]:
    path = pose_path(msgtype, fielddefs)
    if path is None:
        raise BagError(f"topic {topic} has type {msgtype}, which holds no pose this importer reads; accepted: "
                       f"{', '.join(t.replace('/msg/', '/') for t in POSE_TYPES)}, TF (--robot-frame/--object-frame),"
                       " or a custom message with a header and a geometry_msgs/Pose field 'pose' (--typedefs)")
    return path


def check_command_topic(topic: str, msgtype: str) -> None:
    if msgtype not in COMMAND_TYPES:
        raise BagError(f"topic {topic} has type {msgtype}; commands are read from "
                       f"{' or '.join(t.replace('/msg/', '/') for t in COMMAND_TYPES)} (or --commands measured)")


def stamp_seconds(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def _pose_values(pose) -> tuple[float, ...]:
    p = getattr(pose, "position", None) or pose.translation
    q = getattr(pose, "orientation", None) or pose.rotation
    return (p.x, p.y, p.z, q.x, q.y, q.z, q.w)


@dataclass
class PoseReader:
    """Collects one pose topic's messages into :class:`Samples`."""

    name: str
    topic: str
    msgtype: str
    path: tuple[str, ...]
    rows: list = field(default_factory=list)

    def add(self, receipt: float, msg) -> None:
        pose = msg
        for attr in self.path:
            pose = getattr(pose, attr)
        self.rows.append((receipt, stamp_seconds(msg.header.stamp), *_pose_values(pose)))

    def samples(self) -> Samples:
        rows = np.array(self.rows, dtype=float).reshape(-1, 9)
        return Samples(self.name, self.topic, self.msgtype, rows[:, 0], rows[:, 1], rows[:, 2:]).sorted()


@dataclass
class CommandReader:
    topic: str
    msgtype: str
    rows: list = field(default_factory=list)

    def add(self, receipt: float, msg) -> None:
        twist = msg.twist if self.msgtype.endswith("TwistStamped") else msg
        header = stamp_seconds(msg.header.stamp) if self.msgtype.endswith("TwistStamped") else np.nan
        self.rows.append((receipt, header, twist.linear.x, twist.angular.z))

    def samples(self) -> Samples:
        rows = np.array(self.rows, dtype=float).reshape(-1, 4)
        return Samples("commands", self.topic, self.msgtype, rows[:, 0], rows[:, 1], rows[:, 2:]).sorted()


@dataclass
class TfReader:
    """Every transform of ``/tf`` and ``/tf_static``, by (parent, child) edge."""

    edges: dict = field(default_factory=dict)  # child -> (parent, static, rows)

    def add(self, receipt: float, msg, static: bool) -> None:
        for transform in msg.transforms:
            parent = transform.header.frame_id.lstrip("/")
            child = transform.child_frame_id.lstrip("/")
            entry = self.edges.setdefault(child, (parent, static, []))
            if entry[0] != parent:
                raise BagError(f"TF frame {child} has two parents in the bag: {entry[0]} and {parent}")
            entry[2].append((receipt, stamp_seconds(transform.header.stamp), *_pose_values(transform.transform)))

    def chain(self, frame: str, world: str | None) -> list[str]:
        """``[frame, parent, ..., world]`` (to the tree's root when ``world`` is None)."""
        chain = [frame]
        while chain[-1] != world and chain[-1] in self.edges:
            chain.append(self.edges[chain[-1]][0])
            if len(chain) > 64:
                raise BagError(f"the TF chain from {frame} loops: {' -> '.join(chain[:8])} ...")
        if world is not None and chain[-1] != world:
            frames = sorted(set(self.edges) | {p for p, _, _ in self.edges.values()})
            raise BagError(f"TF has no chain from {frame} to {world} (it reaches {chain[-1]}); the bag's frames: "
                           f"{', '.join(frames)}")
        return chain

    def samples(self, name: str, frame: str, world: str | None) -> Samples:
        """The pose of ``frame`` in ``world``, at the times of the moving transform nearest to ``frame``, composed
        along the chain with each other edge's latest transform (a static one always)."""
        frame, world = frame.lstrip("/"), world.lstrip("/") if world else None
        if frame not in self.edges:
            frames = sorted(set(self.edges) | {p for p, _, _ in self.edges.values()})
            raise BagError(f"TF has no frame {frame}; the bag's frames: {', '.join(frames) or 'none'}")
        chain = self.chain(frame, world)
        links = [(child, np.array(self.edges[child][2], dtype=float), self.edges[child][1]) for child in chain[:-1]]
        links = [(c, rows[np.argsort(rows[:, 0], kind="stable")], static) for c, rows, static in links]
        moving = [rows for _, rows, static in links if not static]
        if not moving:
            raise BagError(f"TF from {frame} to {chain[-1]} is static only: {name} never moves")
        leaf = moving[0]
        times = leaf[:, 0]
        position, rotation = np.zeros((len(times), 3)), Rotation.identity(len(times))
        for _child, rows, static in reversed(links):  # world first: T_world_frame = T_w,1 T_1,2 ... T_n,frame
            picked = np.repeat(rows[-1:], len(times), axis=0) if static else rows[
                np.clip(np.searchsorted(rows[:, 0], times + 1e-9, side="right") - 1, 0, None)]
            local_r = Rotation.from_quat(picked[:, 5:9])
            position = position + rotation.apply(picked[:, 2:5])
            rotation = rotation * local_r
        values = np.column_stack([position, rotation.as_quat()])
        source = "tf:" + "->".join(reversed(chain))
        return Samples(name, source, TF_TYPE, times, leaf[:, 1], values)


def planar(values: np.ndarray, up_axis: str = "z") -> np.ndarray:
    """``(N, 3)`` ``x, y, yaw`` on the floor of ``(N, 7)`` poses in a world whose up axis is ``up_axis``."""
    if up_axis not in ("z", "y"):
        raise InputError(f"up axis {up_axis!r} must be z or y")
    position, rotation = values[:, 0:3], Rotation.from_quat(values[:, 3:7])
    if up_axis == "y":
        position, rotation = Y_UP_TO_Z_UP.apply(position), Y_UP_TO_Z_UP * rotation
    heading = rotation.apply(np.array([1.0, 0.0, 0.0]))  # the body's x axis, projected on the floor
    return np.column_stack([position[:, 0], position[:, 1], np.arctan2(heading[:, 1], heading[:, 0])])
