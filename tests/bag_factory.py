"""Small bags of every shape labs record, written with rosbags for the import tests: a straight push at ``v``
along +x (the object 0.66 m ahead of the robot's centre), poses at 125 Hz, commands at 10 Hz."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

T0 = 100.0  # the header clock's start [s]
RATE = 125.0
START = 0.5  # the bodies start moving after this [s]


@dataclass
class Shape:
    """What to write.

    fmt: ``ros1``, ``sqlite``, ``mcap``, ``bare-mcap`` (the file inside an MCAP folder), ``bare-db3``.
    pose: ``PoseStamped``, ``PoseWithCovarianceStamped``, ``Odometry``, ``TransformStamped``, ``tf`` or ``custom``.
    command: ``Twist``, ``TwistStamped`` or None (no command topic).
    receipt_offset: receipt time - header stamp [s] (1.7e9: a use_sim_time recording; header in simulated time).
    zero_stamps: header stamps left at 0.
    up: ``z`` or ``y`` (a Y-up world as Motive streams it).
    """

    fmt: str = "mcap"
    pose: str = "PoseStamped"
    command: str | None = "Twist"
    receipt_offset: float = 0.0
    zero_stamps: bool = False
    up: str = "z"
    duration: float = 3.0
    v: float = 0.2
    omega: float = 0.1
    object_offset: float = 0.66
    scale: float = 1.0  # the poses' positions times this (a wrong unit)
    y: float = 0.0  # both bodies' lateral position [m]
    version: int = 9
    strip_definitions: bool = False  # sqlite: drop the stored message definitions (as bags before Iron have none)


CUSTOM_MSG = "std_msgs/Header header\ngeometry_msgs/Pose pose\nfloat64 mean_error\n"
"""A mocap driver's own message (as mocap_optitrack's or a lab's): ``mocap_lab_msgs/msg/RigidBody``."""


def _store(ros1: bool, custom: bool):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_JAZZY)
    if custom:
        store.register(get_types_from_msg(CUSTOM_MSG, "mocap_lab_msgs/msg/RigidBody"))
    return store


def x_at(t: float, v: float = 0.2) -> float:
    """The robot's and object's displacement along x at ``t`` seconds after the first pose."""
    return v * max(0.0, t - START)


def write(path: Path, shape: Shape) -> Path:
    """Write ``shape`` at ``path`` (a ``.bag`` file or a bag folder); the path to hand to import-bag."""
    ros1 = shape.fmt == "ros1"
    store = _store(ros1, shape.pose == "custom")
    T = store.types
    header_kw = {"seq": 0} if ros1 else {}

    def stamp(t: float):
        if shape.zero_stamps:
            return T["builtin_interfaces/msg/Time"](sec=0, nanosec=0)
        return T["builtin_interfaces/msg/Time"](sec=int(t), nanosec=int(round((t - int(t)) * 1e9)))

    def header(t: float, frame: str = "world"):
        return T["std_msgs/msg/Header"](stamp=stamp(t), frame_id=frame, **header_kw)

    def quat(yaw: float):
        q = [0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)]
        if shape.up == "y":  # the Z-up yaw turned into a Y-up world: rotation about +y by yaw, after x -90 deg
            from scipy.spatial.transform import Rotation

            rot = Rotation.from_euler("x", -90, degrees=True) * Rotation.from_euler("z", yaw)
            q = list(rot.as_quat())
        return T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3])

    def position(x: float, y: float):
        x, y = x * shape.scale, y * shape.scale
        if shape.up == "y":  # (x, y, z)_zup -> (x, z, -y)_yup
            return x, 0.0, -y
        return x, y, 0.0

    def pose(x: float, y: float, yaw: float):
        px, py, pz = position(x, y)
        return T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=px, y=py, z=pz), orientation=quat(yaw))

    def transform(x: float, y: float, yaw: float):
        px, py, pz = position(x, y)
        return T["geometry_msgs/msg/Transform"](translation=T["geometry_msgs/msg/Vector3"](x=px, y=py, z=pz),
                                                rotation=quat(yaw))

    def pose_message(t: float, x: float, child: str):
        kind = shape.pose
        if kind == "PoseStamped":
            return T["geometry_msgs/msg/PoseStamped"](header=header(t), pose=pose(x, shape.y, 0.0))
        cov = T["geometry_msgs/msg/PoseWithCovariance"](pose=pose(x, shape.y, 0.0),
                                                         covariance=__import__("numpy").zeros(36))
        if kind == "PoseWithCovarianceStamped":
            return T["geometry_msgs/msg/PoseWithCovarianceStamped"](header=header(t), pose=cov)
        if kind == "Odometry":
            import numpy as np

            twist = T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=0, y=0, z=0),
                                                   angular=T["geometry_msgs/msg/Vector3"](x=0, y=0, z=0)),
                covariance=np.zeros(36))
            return T["nav_msgs/msg/Odometry"](header=header(t, "odom"), child_frame_id=child, pose=cov, twist=twist)
        if kind == "TransformStamped":
            return T["geometry_msgs/msg/TransformStamped"](header=header(t), child_frame_id=child,
                                                           transform=transform(x, shape.y, 0.0))
        if kind == "custom":
            return T["mocap_lab_msgs/msg/RigidBody"](header=header(t), pose=pose(x, shape.y, 0.0), mean_error=0.001)
        raise ValueError(kind)

    pose_type = {"PoseStamped": "geometry_msgs/msg/PoseStamped",
                 "PoseWithCovarianceStamped": "geometry_msgs/msg/PoseWithCovarianceStamped",
                 "Odometry": "nav_msgs/msg/Odometry", "TransformStamped": "geometry_msgs/msg/TransformStamped",
                 "custom": "mocap_lab_msgs/msg/RigidBody", "tf": "tf2_msgs/msg/TFMessage"}[shape.pose]
    folder = path if shape.fmt != "ros1" else None
    if ros1:
        from rosbags.rosbag1 import Writer

        writer, serialize = Writer(path), store.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        plugin = StoragePlugin.SQLITE3 if shape.fmt in ("sqlite", "bare-db3") else StoragePlugin.MCAP
        writer, serialize = Writer(path, version=shape.version, storage_plugin=plugin), store.serialize_cdr
    with writer:
        def connection(topic, msgtype):
            return writer.add_connection(topic, msgtype, typestore=store)

        if shape.pose == "tf":
            tf = connection("/tf", pose_type)
            tf_static = connection("/tf_static", pose_type)
            world_to_mocap = T["geometry_msgs/msg/TransformStamped"](
                header=header(T0, "world"), child_frame_id="mocap", transform=transform(1.0, 2.0, 0.0))
            writer.write(tf_static, int((T0 + shape.receipt_offset) * 1e9),
                         serialize(T["tf2_msgs/msg/TFMessage"](transforms=[world_to_mocap]), pose_type))
        else:
            robot_c = connection("/mocap_node/robot/pose", pose_type)
            object_c = connection("/mocap_node/object/pose", pose_type)
        cmd_type = {"Twist": "geometry_msgs/msg/Twist", "TwistStamped": "geometry_msgs/msg/TwistStamped"}.get(
            shape.command)
        cmd_c = connection("/cmd_vel", cmd_type) if cmd_type else None
        for k in range(int(shape.duration * RATE)):
            t = T0 + k / RATE
            receipt = int(round((t + shape.receipt_offset) * 1e9))
            x = x_at(t - T0, shape.v)
            robot_x, object_x = x - shape.object_offset, x
            if shape.pose == "tf":  # the bodies in the mocap frame, which is (1, 2) in the world
                transforms = [T["geometry_msgs/msg/TransformStamped"](header=header(t, "mocap"), child_frame_id=child,
                                                                      transform=transform(bx - 1.0, shape.y - 2.0, 0.0))
                              for child, bx in (("husky", robot_x), ("box", object_x))]
                writer.write(tf, receipt, serialize(T["tf2_msgs/msg/TFMessage"](transforms=transforms), pose_type))
            else:
                writer.write(robot_c, receipt, serialize(pose_message(t, robot_x, "husky"), pose_type))
                writer.write(object_c, receipt, serialize(pose_message(t, object_x, "box"), pose_type))
            if cmd_c is not None and k % 12 == 6 and t - T0 >= 0.4:
                twist = T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=shape.v, y=0.0, z=0.0),
                                                     angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=shape.omega))
                when = t + 0.02
                msg = twist if cmd_type.endswith("/Twist") else T["geometry_msgs/msg/TwistStamped"](
                    header=header(when, "base_link"), twist=twist)
                writer.write(cmd_c, int(round((when + shape.receipt_offset) * 1e9)), serialize(msg, cmd_type))
    if shape.strip_definitions:
        import sqlite3

        with sqlite3.connect(next(folder.glob("*.db3"))) as db:
            db.execute("DELETE FROM message_definitions")
    if shape.fmt == "bare-mcap":
        return next(folder.glob("*.mcap"))
    if shape.fmt == "bare-db3":
        return next(folder.glob("*.db3"))
    return path
