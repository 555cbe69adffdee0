"""``corridor_planner``: a map or a laser scan -> costmap -> pushing corridor (its logic:
:class:`~mobipush.ros.corridor_service.CorridorService`).

Subscribes ``map`` (nav_msgs/OccupancyGrid) or, with ``~source`` ``scan``, ``scan`` (sensor_msgs/LaserScan, the
scanner at the robot's centre, its pose from ``push_state``), and ``push_goal`` and ``push_state``. Publishes
``costmap`` (the inflated costmap, costmap_2d's values), ``corridor`` (``round(50 M)``: 0 on the path, 50 at the
corridor's edge) and ``push_path`` (nav_msgs/Path of the corridor's guide), all latched, whenever it plans.
With ``~source`` ``scene`` it serves the map of ``~scene`` itself (a map server for the simulated lab).

The corridor MPPI keeps replanning inside the control loop (reroutes every second, replans on leaving the
corridor): give ``push_controller`` ``~costmap_topic: costmap`` and it plans on this node's costmap.
Parameters: ``~source`` (map | scan | scene), ``~scene``, ``~bounds`` [x0, x1, y0, y1] and ``~resolution`` (the
scan's grid), ``~scan_period`` (s between scans used, 1.0), ``~replan_margin``.
"""

from __future__ import annotations

import threading

import numpy as np
import rospy
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import OccupancyGrid, Path
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Float64MultiArray

from mobipush.planning import scene_costmap
from mobipush.planning.corridor import scene_grid
from mobipush.planning.costmap import Costmap, to_occupancy_grid
from mobipush.ros.corridor_service import CorridorService, corridor_grid_values, costmap_from_map
from mobipush.ros.nodes.common import TOPICS, grid_msg, grid_of, param, path_msg, push_state_of
from mobipush.scenes import load_scene


def main() -> None:
    rospy.init_node("corridor_planner")
    source = param("source", "map", str)
    if source not in ("map", "scan", "scene"):
        raise SystemExit(f"corridor_planner: ~source={source!r} must be map, scan or scene")
    service = CorridorService(param("replan_margin", 1.0, float))
    lock = threading.RLock()
    costmap_pub = rospy.Publisher("costmap", OccupancyGrid, queue_size=1, latch=True)
    corridor_pub = rospy.Publisher(TOPICS["corridor"], OccupancyGrid, queue_size=1, latch=True)
    path_pub = rospy.Publisher(TOPICS["push_path"], Path, queue_size=1, latch=True)
    robot = {"pose": None, "object": None, "scan_at": -np.inf}

    def take(costmap: Costmap) -> None:
        if service.set_costmap(costmap):
            costmap_pub.publish(grid_msg(to_occupancy_grid(costmap.costs), costmap.grid, rospy.get_time()))
        plan()

    def plan() -> None:
        if robot["object"] is None:
            return
        corridor = service.update(robot["object"][0:2], robot["object"][2])
        if corridor is not None:
            now = rospy.get_time()
            corridor_pub.publish(grid_msg(corridor_grid_values(corridor), corridor.grid, now))
            path_pub.publish(path_msg(corridor.guide, now))
        elif service.last_error:
            rospy.logwarn_throttle(5.0, f"corridor_planner: {service.last_error}")

    def on_state(msg: Float64MultiArray) -> None:
        state, _ = push_state_of(msg)
        with lock:
            robot["pose"], robot["object"] = state.robot[0:3].copy(), state.object[0:3].copy()
            plan()

    def on_goal(msg: PointStamped) -> None:
        with lock:
            service.set_goal((msg.point.x, msg.point.y))
            plan()

    def on_map(msg: OccupancyGrid) -> None:
        values, grid = grid_of(msg)
        with lock:
            take(costmap_from_map(values, grid))

    scan_grid = None
    if source == "scan":
        x0, x1, y0, y1 = (float(v) for v in param("bounds", [-2.0, 10.0, -4.0, 6.0]))
        scan_grid = scene_grid((x0, x1, y0, y1), param("resolution", 0.05, float), margin=0.0)
    scan_period = param("scan_period", 1.0, float)

    def on_scan(msg: LaserScan) -> None:
        with lock:
            now = rospy.get_time()
            if robot["pose"] is None or now - robot["scan_at"] < scan_period:
                return
            robot["scan_at"] = now
            angles = msg.angle_min + msg.angle_increment * np.arange(len(msg.ranges))
            costmap, _unknown = Costmap.from_scan(scan_grid, robot["pose"], angles, np.asarray(msg.ranges),
                                                  msg.range_max)
            take(costmap)

    rospy.Subscriber(TOPICS["push_state"], Float64MultiArray, on_state, queue_size=1)
    rospy.Subscriber(TOPICS["push_goal"], PointStamped, on_goal, queue_size=1)
    if source == "map":
        rospy.Subscriber(TOPICS["map"], OccupancyGrid, on_map, queue_size=1)
    elif source == "scan":
        rospy.Subscriber(TOPICS["scan"], LaserScan, on_scan, queue_size=1)
    else:
        with lock:
            take(scene_costmap(load_scene(param("scene", "", str))))
    rospy.spin()


if __name__ == "__main__":
    main()
