"""``corridor_planner``: a map or a laser scan -> costmap -> pushing corridor (its logic:
:class:`~mobipush.ros.corridor_service.CorridorService`).

Subscribes ``map`` (nav_msgs/OccupancyGrid, latched) or, with ``source`` ``scan``, ``scan``
(sensor_msgs/LaserScan, the scanner at the robot's centre, its pose from ``push_state``), ``push_state`` and
the controller's ``push_status`` (the goal it accepted). Publishes ``costmap`` (the inflated costmap,
costmap_2d's values), ``corridor`` (``round(50 M)``: 0 on the path, 50 at the corridor's edge) and
``push_path`` (nav_msgs/Path of the corridor's guide), all latched (transient local on ROS 2), whenever it
plans. With ``source`` ``scene`` it serves the map of ``scene`` itself (a map server for the simulated lab).

The corridor MPPI keeps replanning inside the control loop (reroutes every second, replans on leaving the
corridor): give ``push_controller`` ``costmap_topic: costmap`` and it plans on this node's costmap.
Parameters: ``source`` (map | scan | scene), ``scene``, ``bounds`` [x0, x1, y0, y1] and ``resolution`` (the
scan's grid), ``scan_period`` (s between scans used, 1.0), ``replan_margin``.
"""

from __future__ import annotations

import json
import threading

import numpy as np

from mobipush.errors import InputError
from mobipush.ros.corridor_service import CorridorService, corridor_grid_values, costmap_from_map
from mobipush.ros.messages import grid_msg, grid_of, path_msg, push_state_of
from mobipush.ros.port import TOPICS, NodeLogic

SOURCES = ("map", "scan", "scene")


def goal_of_status(msg) -> tuple[float, float] | None:
    """The goal a ``push_status`` message names (None: none, or not a status)."""
    try:
        goal = json.loads(msg.data).get("goal")
    except (ValueError, AttributeError):
        return None
    return (float(goal[0]), float(goal[1])) if goal else None


class CorridorPlannerNode(NodeLogic):
    name = "corridor_planner"

    def __init__(self, port):
        super().__init__(port)
        self.lock = threading.RLock()
        self.pose = self.object = None
        self.scan_at = -np.inf
        self.goal = None

    def configure(self) -> None:
        from mobipush.planning import scene_costmap
        from mobipush.planning.corridor import scene_grid
        from mobipush.spec.scenes import load_scene

        port, param = self.port, self.port.param
        self.source = param("source", "map", str)
        if self.source not in SOURCES:
            raise InputError(f"corridor_planner: parameter source={self.source!r} must be map, scan or scene")
        self.service = CorridorService(param("replan_margin", 1.0, float))
        self.costmap_pub = port.publisher(TOPICS["costmap"], "nav_msgs/OccupancyGrid", "latched", 1)
        self.corridor_pub = port.publisher(TOPICS["corridor"], "nav_msgs/OccupancyGrid", "latched", 1)
        self.path_pub = port.publisher(TOPICS["push_path"], "nav_msgs/Path", "latched", 1)
        port.subscribe(TOPICS["push_state"], "std_msgs/Float64MultiArray", self.on_state, "reliable", 1)
        port.subscribe(TOPICS["push_status"], "std_msgs/String", self.on_status, "latched", 10)
        if self.source == "scan":
            x0, x1, y0, y1 = (float(v) for v in param("bounds", [-2.0, 10.0, -4.0, 6.0]))
            self.scan_grid = scene_grid((x0, x1, y0, y1), param("resolution", 0.05, float), margin=0.0)
            self.scan_period = param("scan_period", 1.0, float)
            port.subscribe(TOPICS["scan"], "sensor_msgs/LaserScan", self.on_scan, "sensor", 1)
        elif self.source == "map":
            port.subscribe(TOPICS["map"], "nav_msgs/OccupancyGrid", self.on_map, "latched", 1)
        else:
            with self.lock:
                self.take(scene_costmap(load_scene(param("scene", "", str))))

    def take(self, costmap) -> None:
        from mobipush.planning.costmap import to_occupancy_grid

        if self.service.set_costmap(costmap):
            self.costmap_pub.publish(grid_msg(self.port, to_occupancy_grid(costmap.costs), costmap.grid,
                                              self.port.now()))
        self.plan()

    def plan(self) -> None:
        if self.object is None:
            return
        corridor = self.service.update(self.object[0:2], self.object[2])
        if corridor is not None:
            now = self.port.now()
            self.corridor_pub.publish(grid_msg(self.port, corridor_grid_values(corridor), corridor.grid, now))
            self.path_pub.publish(path_msg(self.port, corridor.guide, now))
        elif self.service.last_error:
            self.port.log("warn", f"corridor_planner: {self.service.last_error}", throttle=5.0)

    def on_state(self, msg) -> None:
        state, _ = push_state_of(msg)
        with self.lock:
            self.pose, self.object = state.robot[0:3].copy(), state.object[0:3].copy()
            self.plan()

    def on_status(self, msg) -> None:
        goal = goal_of_status(msg)
        with self.lock:
            if goal is not None and goal != self.goal:
                self.goal = goal
                self.service.set_goal(goal)
                self.plan()

    def on_map(self, msg) -> None:
        values, grid = grid_of(msg)
        with self.lock:
            self.take(costmap_from_map(values, grid))

    def on_scan(self, msg) -> None:
        from mobipush.planning.costmap import Costmap

        with self.lock:
            now = self.port.now()
            if self.pose is None or now - self.scan_at < self.scan_period:
                return
            self.scan_at = now
            angles = msg.angle_min + msg.angle_increment * np.arange(len(msg.ranges))
            costmap, _unknown = Costmap.from_scan(self.scan_grid, self.pose, angles, np.asarray(msg.ranges),
                                                  msg.range_max)
            self.take(costmap)

