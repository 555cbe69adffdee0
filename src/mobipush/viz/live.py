"""A live 3D view of a push in Foxglove (``foxglove-sdk``): robot, bumper, object, goal, planned path, corridor.

:class:`LiveView` logs one ``foxglove.SceneUpdate`` on ``/mobipush/scene`` per state, to a WebSocket server that
the Foxglove app connects to (``ws://HOST:PORT``), to an MCAP file, or both. ``mobipush push --live`` and the ROS
``push_controller`` (``~live_port``) use it; the view never changes what the controller does.

Scene (frame ``world``, metres): the robot's footprint (grey box), its usable bumper arc (orange), the object
(blue box or cylinder), the goal (green sphere), the plan of the last control step (object path, dashed
purple) and the corridor's guide (teal) when there is one.
"""

from __future__ import annotations

import math

import numpy as np

from mobipush.core.state import PushState
from mobipush.spec.objects import ObjectSpec
from mobipush.spec.robot import RobotGeometry

SCENE_TOPIC = "/mobipush/scene"
FRAME = "world"


def _quaternion(yaw: float):
    from foxglove.messages import Quaternion

    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


def _pose(x: float, y: float, z: float, yaw: float):
    from foxglove.messages import Pose, Vector3

    return Pose(position=Vector3(x=float(x), y=float(y), z=float(z)), orientation=_quaternion(float(yaw)))


def _color(r: float, g: float, b: float, a: float = 1.0):
    from foxglove.messages import Color

    return Color(r=r, g=g, b=b, a=a)


def _line(points, color, thickness: float = 0.03, z: float = 0.02):
    from foxglove.messages import LinePrimitive, LinePrimitiveLineType, Point3

    pts = [Point3(x=float(p[0]), y=float(p[1]), z=z) for p in np.asarray(points, dtype=float).reshape(-1, 2)]
    return LinePrimitive(type=LinePrimitiveLineType.LineStrip, pose=_pose(0, 0, 0, 0), thickness=thickness,
                         points=pts, color=color)


class LiveView:
    """Streams pushes to Foxglove.

    Args:
        spec: the object's geometry (box or cylinder).
        robot: the robot's geometry.
        port: serve a Foxglove WebSocket on this port (None: no server).
        host: the server's address (``0.0.0.0`` to be seen from another machine).
        mcap: also record the scene into this MCAP file (None: no file).
    """

    def __init__(self, spec: ObjectSpec, robot: RobotGeometry | None = None, port: int | None = 8765,
                 host: str = "127.0.0.1", mcap: str | None = None):
        import foxglove
        from foxglove.channels import SceneUpdateChannel

        self.spec, self.robot = spec, robot or RobotGeometry()
        self._context = foxglove.Context()
        self._server = foxglove.start_server(name="mobipush", host=host, port=port, context=self._context) \
            if port is not None else None
        self._writer = foxglove.open_mcap(mcap, allow_overwrite=True, context=self._context) if mcap else None
        self._channel = SceneUpdateChannel(SCENE_TOPIC, context=self._context)
        self.frames = 0

    @property
    def port(self) -> int | None:
        return self._server.port if self._server is not None else None

    def show(self, state: PushState, goal, plan: np.ndarray | None = None, guide: np.ndarray | None = None) -> None:
        """One frame: ``state``, the ``goal (2,)``, the object's planned path ``plan (T, 2)`` and the corridor's
        ``guide (G, 2)`` in W."""
        from foxglove.messages import (
            CubePrimitive,
            CylinderPrimitive,
            SceneEntity,
            SceneUpdate,
            SpherePrimitive,
            Timestamp,
            Vector3,
        )

        t = float(state.time)
        stamp = Timestamp(sec=int(t), nsec=int(round((t - int(t)) * 1e9)) % 1_000_000_000)
        rx, ry, rth = (float(v) for v in state.robot[0:3])
        ox, oy, oth = (float(v) for v in state.object[0:3])
        g = self.robot
        arc = np.linspace(-g.bumper_arc, g.bumper_arc, 15) + rth
        bumper = np.stack([rx + g.bumper_radius * np.cos(arc), ry + g.bumper_radius * np.sin(arc)], axis=1)
        height = self.spec.height
        cx, cy = rx - g.chassis_offset * math.cos(rth), ry - g.chassis_offset * math.sin(rth)
        if self.spec.kind == "box":
            obj = {"cubes": [CubePrimitive(pose=_pose(ox, oy, 0.5 * height, oth),
                                           size=Vector3(x=self.spec.width, y=self.spec.length, z=height),
                                           color=_color(0.2, 0.45, 0.85, 0.9))]}
        else:
            d = 2 * self.spec.radius
            obj = {"cylinders": [CylinderPrimitive(pose=_pose(ox, oy, 0.5 * height, oth), size=Vector3(x=d, y=d, z=height),
                                                   bottom_scale=1.0, top_scale=1.0, color=_color(0.2, 0.45, 0.85, 0.9))]}
        entities = [
            SceneEntity(timestamp=stamp, frame_id=FRAME, id="robot",
                        cubes=[CubePrimitive(pose=_pose(cx, cy, 0.2, rth), size=Vector3(x=g.length, y=g.width, z=0.4),
                                             color=_color(0.5, 0.5, 0.5, 0.6))],
                        lines=[_line(bumper, _color(1.0, 0.55, 0.0), 0.05, z=0.25)]),
            SceneEntity(timestamp=stamp, frame_id=FRAME, id="object", **obj),
            SceneEntity(timestamp=stamp, frame_id=FRAME, id="goal",
                        spheres=[SpherePrimitive(pose=_pose(float(goal[0]), float(goal[1]), 0.05, 0.0),
                                                 size=Vector3(x=0.1, y=0.1, z=0.1), color=_color(0.1, 0.75, 0.2))]),
        ]
        if plan is not None and len(plan) > 1:
            entities.append(SceneEntity(timestamp=stamp, frame_id=FRAME, id="plan",
                                        lines=[_line(np.vstack([[ox, oy], plan]), _color(0.6, 0.2, 0.8))]))
        if guide is not None and len(guide) > 1:
            entities.append(SceneEntity(timestamp=stamp, frame_id=FRAME, id="corridor",
                                        lines=[_line(guide, _color(0.0, 0.6, 0.6), 0.04, z=0.01)]))
        self._channel.log(SceneUpdate(entities=entities), log_time=int(round(t * 1e9)))
        self.frames += 1

    def close(self) -> None:
        """Finish the MCAP file and stop the server."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        if self._server is not None:
            self._server.stop()
            self._server = None
