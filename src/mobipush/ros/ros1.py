"""The ROS 1 adapter (rospy, Noetic from Debian's packages): :class:`Ros1Port` and :func:`run_node`.

The legacy path: a node's logic (:mod:`mobipush.ros.nodes`) runs unchanged; parameters are private (``~name``),
QoS ``latched`` is rospy's ``latch``, ``sensor`` an unlatched publisher with a deep queue. Only this module and
:mod:`mobipush.ros.stack` know ROS 1.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import rospy

from mobipush.errors import InputError
from mobipush.ros.nodes import NODES, node_logic
from mobipush.ros.port import QOS_PROFILES, PublisherHandle, message_class


class EpisodeBag:
    """A ROS 1 bag, written under a temporary name and renamed when complete, with an optional ROS 2 copy in
    MCAP storage beside it (``NAME-mcap/``)."""

    def __init__(self, path: Path, mcap_copy: bool):
        import rosbag

        self.path, self.mcap_copy = path, mcap_copy
        self._tmp = path.with_name(f".{path.name}.tmp")
        path.parent.mkdir(parents=True, exist_ok=True)
        self._bag = rosbag.Bag(str(self._tmp), "w")

    def write(self, topic: str, msg, seconds: float) -> None:
        self._bag.write(topic, msg, rospy.Time.from_sec(seconds))

    def close(self) -> list[Path]:
        from mobipush.ros.bags import convert_to_mcap

        self._bag.close()
        os.replace(self._tmp, self.path)
        paths = [self.path]
        if self.mcap_copy:
            try:
                paths.append(convert_to_mcap(self.path, self.path.with_name(self.path.stem + "-mcap")))
            except Exception as err:  # the ROS 1 bag and the dataset are saved; the copy is a convenience
                rospy.logwarn(f"no MCAP copy of {self.path}: {err}")
        return paths


class Ros1Port:
    """:class:`~mobipush.ros.port.RosPort` over rospy (after ``rospy.init_node``)."""

    ros_version = 1

    def msg(self, name: str) -> type:
        return message_class(name)

    def param(self, name: str, default: Any, kind=None) -> Any:
        value = rospy.get_param(f"~{name}", default)
        if kind is None or value is None:
            return value
        try:
            return kind(value)
        except (TypeError, ValueError) as err:
            raise InputError(f"parameter ~{name}={value!r}: {err}") from None

    def publisher(self, topic: str, msg_type: str, qos: str = "reliable", depth: int = 10) -> PublisherHandle:
        _check_qos(qos)
        pub = rospy.Publisher(topic, self.msg(msg_type), queue_size=depth, latch=qos == "latched", tcp_nodelay=True)
        return PublisherHandle(pub.publish, pub.get_num_connections)

    def subscribe(self, topic: str, msg_type: str, callback, qos: str = "reliable", depth: int = 10,
                  raw: bool = False) -> None:
        _check_qos(qos)  # raw: rospy decodes lazily, so the message itself goes to the bag
        rospy.Subscriber(topic, self.msg(msg_type), callback, queue_size=depth, tcp_nodelay=True)

    def timer(self, period: float, callback) -> None:
        rospy.Timer(rospy.Duration(period), lambda _event: callback())

    def now(self) -> float:
        return rospy.get_time()

    def stamp(self, seconds: float):
        return rospy.Time.from_sec(seconds)

    def seconds(self, stamp) -> float:
        return stamp.to_sec()

    def subscriber_count(self, topic: str) -> int:
        import rosgraph

        _pubs, subs, _srvs = rosgraph.Master(rospy.get_name()).getSystemState()
        return {name: len(nodes) for name, nodes in subs}.get(rospy.resolve_name(topic), 0)

    def log(self, level: str, text: str, throttle: float = 0.0) -> None:
        write = {"info": rospy.loginfo, "warn": rospy.logwarn, "error": rospy.logerr}[level]
        if throttle:
            write = {"info": rospy.loginfo_throttle, "warn": rospy.logwarn_throttle,
                     "error": rospy.logerr_throttle}[level]
            write(throttle, text)
        else:
            write(text)

    def shutdown(self, reason: str) -> None:
        rospy.signal_shutdown(reason)

    def ok(self) -> bool:
        return not rospy.is_shutdown()

    def resolve(self, topic: str) -> str:
        return rospy.resolve_name(topic)

    def open_bag(self, path: Path, whole_name: bool = False, mcap_copy: bool = True) -> EpisodeBag:
        return EpisodeBag(path if whole_name else path.with_name(path.name + ".bag"), mcap_copy)


def _check_qos(qos: str) -> None:
    if qos not in QOS_PROFILES:
        raise ValueError(f"QoS {qos!r} is not one of {QOS_PROFILES}")


def run_node(name: str) -> None:
    """Run node ``name``'s logic as a ROS 1 node: configure and activate at start, shutdown when ROS stops; a
    node with a ``run`` method (the simulated lab) runs it in the main thread, the others spin."""
    logic_type = node_logic(name)
    rospy.init_node(name)
    port = Ros1Port()
    logic = logic_type(port)
    logic.configure()
    logic.activate()
    rospy.on_shutdown(logic.shutdown)
    if hasattr(logic, "run"):
        logic.run()
    else:
        rospy.spin()


def main(argv: list[str] | None = None) -> None:
    """``python -m mobipush.ros.ros1 NODE [ROS 1 arguments]`` (the ``mobipush_ros`` package's scripts run this)."""
    argv = list(sys.argv if argv is None else argv)
    if len(argv) < 2 or argv[1] not in NODES:
        print(f"usage: python -m mobipush.ros.ros1 NODE [__name:=... _param:=...]; NODE is one of {', '.join(NODES)}",
              file=sys.stderr)
        raise SystemExit(2)
    sys.argv = [argv[0], *argv[2:]]  # rospy reads remaps and private parameters from sys.argv
    run_node(argv[1])


if __name__ == "__main__":
    main()
