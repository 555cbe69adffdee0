"""What a node's logic needs from ROS, and nothing more: the seam between one logic and two middlewares.

Every node of Figure 4.8 (:mod:`mobipush.ros.nodes`) is written once against :class:`RosPort`; the adapters
:mod:`mobipush.ros.ros1` (rospy, ROS 1 Noetic) and :mod:`mobipush.ros.ros2` (rclpy, ROS 2 Jazzy) implement it.
Message classes are looked up by their ROS name (``"geometry_msgs/Twist"``): both ROS versions generate the
same Python attributes, and only time stamps differ, which the port converts (:meth:`RosPort.stamp`,
:meth:`RosPort.seconds`).

Topics are given as the node sees them: ``"cmd_vel"`` (relative, remappable), ``"/clock"`` (absolute) or
``"~diagnostics"`` (the node's own; ``~/diagnostics`` on ROS 2).
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

QOS_PROFILES = ("sensor", "reliable", "latched")
"""The three QoS classes of design.md section 7: ``sensor`` (best effort, shallow; mocap, scans), ``reliable``
(goals, commands, states) and ``latched`` (reliable and transient local, as a map server's; ROS 1: ``latch``)."""

TOPICS = {
    "robot_pose": "/mocap_node/robot/pose", "object_pose": "/mocap_node/object/pose", "cmd_vel": "cmd_vel",
    "push_state": "push_state", "push_goal": "push_goal", "goal_pose": "goal_pose", "push_status": "push_status",
    "scan": "scan", "map": "map", "costmap": "costmap", "corridor": "corridor", "push_path": "push_path",
    "planned_path": "planned_path", "diagnostics": "/diagnostics", "markers": "push_markers",
}
"""design.md section 7's default names; remap them (ROS 2: ``--ros-args -r from:=to``; ROS 1: ``<remap>``)."""


class Publisher(Protocol):
    def publish(self, msg: Any) -> None: ...

    def subscribers(self) -> int:
        """How many subscriptions this publisher reaches now."""


@functools.cache
def message_class(name: str) -> type:
    """The message class ``package/Type`` of whichever ROS this process runs (both import as ``package.msg``)."""
    package, _, kind = name.partition("/")
    return getattr(importlib.import_module(f"{package}.msg"), kind)


class PublisherHandle:
    """A middleware's publisher as a :class:`Publisher`: its ``publish`` and its subscription count."""

    def __init__(self, publish: Callable[[Any], None], subscribers: Callable[[], int]):
        self.publish, self._subscribers = publish, subscribers

    def subscribers(self) -> int:
        return int(self._subscribers())


@dataclass(frozen=True)
class SerializedMessage:
    """A message as the middleware carried it (a ``raw`` subscription's delivery on ROS 2): for a bag, not for
    reading. ``type_name`` is ``package/msg/Type``, ``data`` the CDR bytes."""

    type_name: str
    data: bytes


class RosPort(Protocol):
    """One node's handle on the middleware (the adapters implement it; tests use a fake)."""

    ros_version: int
    """1 or 2."""

    def msg(self, name: str) -> type:
        """The message class ``package/Type`` (``"geometry_msgs/Twist"``)."""

    def param(self, name: str, default: Any, kind: Callable | None = None) -> Any:
        """The node's parameter ``name`` (``default`` when unset), converted by ``kind``; a bad value raises
        :class:`~mobipush.errors.InputError` naming it."""

    def publisher(self, topic: str, msg_type: str, qos: str = "reliable", depth: int = 10) -> Publisher: ...

    def subscribe(self, topic: str, msg_type: str, callback: Callable[[Any], None], qos: str = "reliable",
                  depth: int = 10, raw: bool = False) -> None:
        """``callback(msg)`` for each message on ``topic``. With ``raw`` the callback may get the message
        undeserialized (a :class:`SerializedMessage`, on ROS 2) and should only pass it to :meth:`Bag.write`: a
        recorder of 250 mocap poses a second saves their decoding and re-encoding."""

    def timer(self, period: float, callback: Callable[[], None]) -> None:
        """``callback()`` every ``period`` seconds of ROS time (simulated time under a ``/clock``)."""

    def now(self) -> float:
        """ROS time [s]."""

    def stamp(self, seconds: float) -> Any:
        """A header stamp for ``seconds``."""

    def seconds(self, stamp: Any) -> float:
        """Seconds of a header stamp."""

    def subscriber_count(self, topic: str) -> int:
        """How many subscribers ``topic`` has (the simulated lab waits for them before its clock starts)."""

    def log(self, level: str, text: str, throttle: float = 0.0) -> None:
        """``level`` ``info``, ``warn`` or ``error``; with ``throttle`` at most once per that many seconds."""

    def shutdown(self, reason: str) -> None:
        """Ask the process to stop (the node's :meth:`~NodeLogic.shutdown` still runs)."""

    def ok(self) -> bool:
        """False once the process is stopping."""

    def resolve(self, topic: str) -> str:
        """The full name ``topic`` has after namespaces and remaps (what a bag records)."""

    def open_bag(self, path: Path, whole_name: bool = False, mcap_copy: bool = True) -> Bag:
        """A bag of this ROS's kind: ROS 1 ``path.bag`` (and, with ``mcap_copy``, a ROS 2 copy ``path-mcap/``),
        ROS 2 the MCAP bag folder ``path-mcap/``; with ``whole_name`` exactly ``path``."""


class Bag(Protocol):
    def write(self, topic: str, msg: Any, seconds: float) -> None:
        """Record ``msg`` (a message, or a :class:`SerializedMessage` of this ROS) on ``topic`` at ``seconds``."""

    def close(self) -> list[Path]:
        """Finish the bag (complete files only appear now); the paths written."""


class NodeLogic:
    """A node of Figure 4.8, written once. The adapters call, in order: ``configure`` (parameters, publishers,
    subscriptions, timers), ``activate`` (start acting), then any of ``deactivate`` / ``activate`` again,
    ``cleanup`` (back to unconfigured) and finally ``shutdown``. On ROS 2 the managed nodes (:attr:`managed`)
    take these as lifecycle transitions; every other node, and every node on ROS 1, goes through configure and
    activate at start and shutdown at exit.
    """

    name = "node"
    managed = False

    def __init__(self, port: RosPort):
        self.port = port
        self.active = False

    def configure(self) -> None:
        """Read parameters and create publishers, subscriptions and timers."""

    def activate(self) -> None:
        self.active = True

    def deactivate(self) -> None:
        self.active = False

    def cleanup(self) -> None:
        """Forget what ``configure`` set up (the adapter drops the publishers and subscriptions)."""

    def shutdown(self) -> None:
        """The process is stopping: leave the robot safe and nothing half-written."""
        if self.active:
            self.deactivate()
