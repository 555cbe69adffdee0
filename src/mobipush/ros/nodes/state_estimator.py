"""``state_estimator``: the two mocap poses -> ``push_state`` at 10 Hz (its logic:
:class:`~mobipush.ros.estimator.MocapStateEstimator`).

Publishes ``push_state`` (std_msgs/Float64MultiArray, layout in :mod:`mobipush.ros.codec`) at ``~rate`` Hz of
ROS time, and its health as JSON on ``~health`` once a second. Parameters: ``~rate`` (10), ``~stale_after``
(0.25 s), ``~position_std`` and ``~angle_std`` (the mocap's noise), ``~outlier_sigma``, ``~max_jump``.
"""

from __future__ import annotations

import threading
from dataclasses import asdict, replace

import numpy as np
import rospy
from geometry_msgs.msg import PoseStamped
from std_msgs.msg import Float64MultiArray, String

from mobipush.data.pose_filter import PoseFilter
from mobipush.ros.estimator import LIVE_POSE_FILTER, EstimatorConfig, MocapStateEstimator
from mobipush.ros.nodes.common import TOPICS, json_msg, param, pose_of, push_state_msg


def main() -> None:
    rospy.init_node("state_estimator")
    flt = replace(LIVE_POSE_FILTER, position_std=param("position_std", LIVE_POSE_FILTER.position_std, float),
                  angle_std=param("angle_std", LIVE_POSE_FILTER.angle_std, float))
    config = EstimatorConfig(pose_filter=flt, stale_after=param("stale_after", 0.25, float),
                             outlier_sigma=param("outlier_sigma", 8.0, float), max_jump=param("max_jump", 0.25, float),
                             obj=param("obj", "box", str))
    estimator = MocapStateEstimator(config)
    PoseFilter(np.zeros(3), flt).predict(0.01)  # load filterpy/scipy now, not inside the first pose's callback
    lock = threading.RLock()
    state_pub = rospy.Publisher(TOPICS["push_state"], Float64MultiArray, queue_size=10, tcp_nodelay=True)
    health_pub = rospy.Publisher("~health", String, queue_size=2, latch=True)

    def on_robot(msg: PoseStamped) -> None:
        with lock:
            estimator.robot_pose(*pose_of(msg))

    def on_object(msg: PoseStamped) -> None:
        with lock:
            estimator.object_pose(*pose_of(msg))

    rospy.Subscriber(TOPICS["robot_pose"], PoseStamped, on_robot, queue_size=50, tcp_nodelay=True)
    rospy.Subscriber(TOPICS["object_pose"], PoseStamped, on_object, queue_size=50, tcp_nodelay=True)
    ticks = [0]

    def publish(_event) -> None:
        with lock:
            state, health = estimator.estimate(rospy.get_time())
        if state is not None:
            state_pub.publish(push_state_msg(state, health))
        ticks[0] += 1
        if ticks[0] % 10 == 0:
            health_pub.publish(json_msg({"published": state is not None, **asdict(health)}))

    rospy.Timer(rospy.Duration(1.0 / param("rate", 10.0, float)), publish)
    rospy.spin()


if __name__ == "__main__":
    main()
