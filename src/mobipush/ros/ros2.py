"""The ROS 2 adapter (rclpy, Jazzy from the Python package registry: the ``ros2`` extra): :class:`Ros2Port`
and :func:`run_node`.

``mobipush-ros2 NODE --ros-args ...`` (or ``python -m mobipush.ros.ros2 NODE``) runs one node of
:data:`~mobipush.ros.nodes.NODES`. The managed nodes (``state_estimator``, ``push_controller``) are lifecycle
nodes as nav2's servers are: they come up unconfigured and follow ``configure`` / ``activate`` /
``deactivate`` / ``cleanup`` / ``shutdown`` on ``NODE/change_state``; with the parameter ``autostart`` (true
in the shipped profiles, as nav2's lifecycle manager's) they configure and activate themselves. Every other
node configures and activates at start.

QoS (design.md section 7): ``sensor`` is best effort and volatile, ``reliable`` reliable and volatile,
``latched`` reliable and transient local. Callbacks run one at a time on a single-threaded executor (rclpy's
multi-threaded one tripled the controller's step on two cores); the watchdog waits at most one step. SIGINT and
SIGTERM stop a node cleanly: its logic's ``shutdown`` runs while the middleware is still up (a controller's last
zero command goes out), then the process exits 0.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from array import array
from pathlib import Path
from typing import Any

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message

from mobipush.errors import InputError
from mobipush.ros.nodes import NODES, node_logic
from mobipush.ros.port import QOS_PROFILES, NodeLogic, PublisherHandle, SerializedMessage, message_class

FLUSH_S = 0.2
"""How long a stopping node waits for its last messages (the zero command) to leave [s]."""


def qos_profile(qos: str, depth: int) -> QoSProfile:
    if qos not in QOS_PROFILES:
        raise ValueError(f"QoS {qos!r} is not one of {QOS_PROFILES}")
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.BEST_EFFORT if qos == "sensor" else ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if qos == "latched" else DurabilityPolicy.VOLATILE)


def private(topic: str) -> str:
    """ROS 1's ``~name`` is ``~/name`` on ROS 2."""
    return "~/" + topic[1:].lstrip("/") if topic.startswith("~") else topic


def type_name(msg: Any) -> str:
    """``package/msg/Type`` of a message instance."""
    return f"{type(msg).__module__.split('.')[0]}/msg/{type(msg).__name__}"


class Ros2Bag:
    """A node's messages into a rosbag2 in MCAP storage (:class:`~mobipush.ros.bags.Rosbag2Writer`)."""

    def __init__(self, path: Path):
        from mobipush.ros.bags import Rosbag2Writer

        self._writer = Rosbag2Writer(path)

    def write(self, topic: str, msg, seconds: float) -> None:
        if isinstance(msg, SerializedMessage):
            self._writer.write(topic, msg.type_name, msg.data, int(round(seconds * 1e9)))
        else:
            self._writer.write(topic, type_name(msg), serialize_message(msg), int(round(seconds * 1e9)))

    def close(self) -> list[Path]:
        return [self._writer.close()]


class Ros2Port:
    """:class:`~mobipush.ros.port.RosPort` over one rclpy node."""

    ros_version = 2

    def __init__(self, node: Node, stop: threading.Event):
        self.node, self._stop = node, stop
        self._entities: list[tuple[str, Any]] = []
        self._logged: dict[tuple[str, int, str], float] = {}  # throttled call sites: when they last logged

    def msg(self, name: str) -> type:
        return message_class(name)

    def param(self, name: str, default: Any, kind=None) -> Any:
        value = self.node.get_parameter(name).value if self.node.has_parameter(name) else default
        if isinstance(value, array | tuple):
            value = list(value)
        if kind is None or value is None:
            return value
        try:
            if kind is bool and isinstance(value, str):
                if value.lower() not in ("true", "false"):
                    raise ValueError("not true or false")
                return value.lower() == "true"
            return kind(value)
        except (TypeError, ValueError) as err:
            raise InputError(f"parameter {self.node.get_name()}.{name}={value!r}: {err}") from None

    def publisher(self, topic: str, msg_type: str, qos: str = "reliable", depth: int = 10) -> PublisherHandle:
        pub = self.node.create_publisher(self.msg(msg_type), private(topic), qos_profile(qos, depth))
        self._entities.append(("publisher", pub))
        return PublisherHandle(pub.publish, pub.get_subscription_count)

    def subscribe(self, topic: str, msg_type: str, callback, qos: str = "reliable", depth: int = 10,
                  raw: bool = False) -> None:
        if raw:
            package, _, kind = msg_type.partition("/")
            name = f"{package}/msg/{kind}"
            deliver = callback

            def callback(data: bytes) -> None:
                deliver(SerializedMessage(name, data))
        sub = self.node.create_subscription(self.msg(msg_type), private(topic), callback, qos_profile(qos, depth),
                                            raw=raw)
        self._entities.append(("subscription", sub))

    def timer(self, period: float, callback) -> None:
        timer = self.node.create_timer(period, callback)
        self._entities.append(("timer", timer))

    def release(self) -> None:
        """Destroy what the logic created (lifecycle ``cleanup``)."""
        for kind, entity in reversed(self._entities):
            getattr(self.node, f"destroy_{kind}")(entity)
        self._entities.clear()

    def now(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9

    def stamp(self, seconds: float):
        from builtin_interfaces.msg import Time

        nanoseconds = int(round(seconds * 1e9))
        return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)

    def seconds(self, stamp) -> float:
        return stamp.sec + 1e-9 * stamp.nanosec

    def resolve(self, topic: str) -> str:
        return self.node.resolve_topic_name(private(topic))

    def subscriber_count(self, topic: str) -> int:
        return self.node.count_subscribers(self.resolve(topic))

    def log(self, level: str, text: str, throttle: float = 0.0) -> None:
        """rclpy keys a log call's severity and filters by its call site (this method's lines) and refuses a change,
        so each severity has a line of its own and throttling is done here, per call site of the caller."""
        if level not in ("info", "warn", "error"):
            raise ValueError(f"log level {level!r}: one of info, warn, error")
        if throttle:
            caller = sys._getframe(1)
            site = (caller.f_code.co_filename, caller.f_lineno, level)
            now = time.monotonic()
            if now - self._logged.get(site, -math.inf) < throttle:
                return
            self._logged[site] = now
        logger = self.node.get_logger()
        if level == "info":
            logger.info(text)
        elif level == "warn":
            logger.warning(text)
        else:
            logger.error(text)

    def shutdown(self, reason: str) -> None:
        self.log("info", f"stopping: {reason}")
        self._stop.set()

    def ok(self) -> bool:
        return not self._stop.is_set() and rclpy.ok()

    def open_bag(self, path: Path, whole_name: bool = False, mcap_copy: bool = True) -> Ros2Bag:
        return Ros2Bag(path if whole_name else path.with_name(path.name + "-mcap"))


def _transition(node, step) -> TransitionCallbackReturn:
    try:
        step()
    except Exception as err:  # a bad parameter or model: the transition fails, the node says why
        node.get_logger().error(f"{type(err).__name__}: {err}")
        return TransitionCallbackReturn.FAILURE
    return TransitionCallbackReturn.SUCCESS


class ManagedNode(LifecycleNode):
    """A lifecycle node whose transitions drive a :class:`~mobipush.ros.port.NodeLogic`."""

    logic: NodeLogic
    port: Ros2Port
    stop: threading.Event

    def on_configure(self, state) -> TransitionCallbackReturn:
        return _transition(self, self.logic.configure)

    def on_activate(self, state) -> TransitionCallbackReturn:
        return _transition(self, self.logic.activate)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        return _transition(self, self.logic.deactivate)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        def cleanup() -> None:
            self.logic.cleanup()
            self.port.release()
        return _transition(self, cleanup)

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        result = _transition(self, self.logic.shutdown)
        self.stop.set()
        return result


def run_node(name: str, args: list[str] | None = None) -> int:
    """Run node ``name`` until SIGINT/SIGTERM, its own stop, or (lifecycle) its shutdown transition; the exit code."""
    logic_type = node_logic(name)
    stop = threading.Event()
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    options = {"automatically_declare_parameters_from_overrides": True, "allow_undeclared_parameters": True}
    node = ManagedNode(name, **options) if logic_type.managed else Node(name, **options)
    port = Ros2Port(node, stop)
    logic = logic_type(port)
    if isinstance(node, ManagedNode):
        node.logic, node.port, node.stop = logic, port, stop
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    code = 0
    try:
        if isinstance(node, ManagedNode):
            if port.param("autostart", False, bool):
                if node.trigger_configure() != TransitionCallbackReturn.SUCCESS or \
                        node.trigger_activate() != TransitionCallbackReturn.SUCCESS:
                    code = 1
                    stop.set()
        else:
            logic.configure()
            logic.activate()
        if hasattr(logic, "run") and not stop.is_set():
            logic.run()
        else:
            while not stop.wait(0.1):
                pass
    except InputError as err:
        node.get_logger().error(str(err))
        code = 2
    finally:
        try:
            logic.shutdown()
        except Exception as err:  # stopping must go on
            node.get_logger().error(f"shutdown: {type(err).__name__}: {err}")
        time.sleep(FLUSH_S)
        executor.shutdown(timeout_sec=1.0)
        spinner.join(timeout=2.0)  # the spin thread leaves before the node goes: no C++ teardown under a live thread
        node.destroy_node()
        rclpy.try_shutdown()
    return code


def main(argv: list[str] | None = None) -> None:
    """``mobipush-ros2 NODE [--ros-args ...]``."""
    argv = list(sys.argv if argv is None else argv)
    if len(argv) < 2 or argv[1] not in NODES:
        print(f"usage: mobipush-ros2 NODE [--ros-args ...]; NODE is one of {', '.join(NODES)}", file=sys.stderr)
        raise SystemExit(2)
    raise SystemExit(run_node(argv[1], [argv[0], *argv[2:]]))


if __name__ == "__main__":
    main()
