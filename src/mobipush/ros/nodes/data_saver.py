"""``data_saver``: ``push_state``, ``cmd_vel`` and ``push_goal`` into the dataset format (its logic:
:class:`~mobipush.ros.recorder.EpisodeRecorder`).

An episode starts with a goal on ``push_goal`` and ends when ``push_status`` says the push finished and the
object has come to rest; its shard, ``episodes.json`` and the manifest are then written atomically into
``~out``. Every message of the episode (mocap poses included) goes into ``~out/bags/episode-NNNNNN.bag``
beside it, and again as a ROS 2 bag in MCAP storage (``episode-NNNNNN-mcap/``, for ROS 2 tools and
Foxglove; ``~mcap`` false turns that off). ``~saved`` (JSON, latched) announces each saved episode. On
shutdown a running episode is saved as it stands (``stop_reason`` "aborted"). Parameters: ``~out``,
``~obj``, ``~limits``, ``~source``, ``~seed``, ``~scene`` (stored with the episode), ``~exit_when_saved``
(stop the node after one episode), ``~mcap``.
"""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path

import rosbag
import rospy
from geometry_msgs.msg import PointStamped, PoseStamped, Twist
from std_msgs.msg import Float64MultiArray, String

from mobipush.ros.bags import convert_to_mcap
from mobipush.ros.nodes.common import TOPICS, command_of, json_msg, param, push_state_of
from mobipush.ros.recorder import EpisodeRecorder, RecorderConfig


class EpisodeBag:
    """A ROS 1 bag of one episode, written under a temporary name and renamed when complete."""

    def __init__(self, path: Path):
        self.path = path
        self._tmp = path.with_name(f".{path.name}.tmp")
        path.parent.mkdir(parents=True, exist_ok=True)
        self._bag = rosbag.Bag(str(self._tmp), "w")

    def write(self, topic: str, msg, stamp) -> None:
        self._bag.write(topic, msg, stamp)

    def close(self, mcap: bool = True) -> None:
        """Finish the bag; with ``mcap`` also write it as a ROS 2 bag in MCAP storage beside it (``NAME-mcap/``)."""
        self._bag.close()
        os.replace(self._tmp, self.path)
        if mcap:
            try:
                convert_to_mcap(self.path, self.path.with_name(self.path.stem + "-mcap"))
            except Exception as err:  # the ROS 1 bag and the dataset are saved; the copy is a convenience
                rospy.logwarn(f"data_saver: no MCAP copy of {self.path}: {err}")


def main() -> None:
    rospy.init_node("data_saver")
    out = Path(param("out", "ros-data", str)).expanduser()
    recorder = EpisodeRecorder(out, RecorderConfig(obj=param("obj", "box", str), limits=param("limits", "sim", str),
                                                   source=param("source", "sim-lab", str)))
    meta = {"seed": param("seed", 0, int), "scene": param("scene", "", str) or None}
    exit_when_saved = param("exit_when_saved", False, bool)
    mcap = param("mcap", True, bool)
    lock = threading.RLock()
    saved_pub = rospy.Publisher("~saved", String, queue_size=10, latch=True)
    bag: list[EpisodeBag | None] = [None]

    def record(topic: str, msg) -> None:
        if bag[0] is not None:
            bag[0].write(rospy.resolve_name(topic), msg, rospy.Time.from_sec(rospy.get_time()))

    def close_episode(saved: dict | None) -> None:
        if bag[0] is not None:
            bag[0].close(mcap)
            bag[0] = None
        if saved is not None:
            saved_pub.publish(json_msg(saved))
            rospy.loginfo("data_saver: episode %d saved (%d rows, %s)", saved["episode"], saved["rows"],
                          saved.get("stop_reason"))
            if exit_when_saved:
                rospy.signal_shutdown("episode saved")

    def on_goal(msg: PointStamped) -> None:
        with lock:
            goal = (msg.point.x, msg.point.y)
            if recorder.recording:
                close_episode(recorder.abort("new goal"))
            requested = param("episode", -1, int)
            episode = recorder.start(goal, None if requested < 0 or recorder.saved is not None else requested, **meta)
            bag[0] = EpisodeBag(out / "bags" / f"episode-{episode:06d}.bag")
            record(TOPICS["push_goal"], msg)

    def on_state(msg: Float64MultiArray) -> None:
        with lock:
            try:
                state, _health = push_state_of(msg)
            except ValueError as err:
                rospy.logerr_throttle(5.0, f"data_saver: {err}")
                return
            record(TOPICS["push_state"], msg)
            saved = recorder.state(state)
            if saved is not None:
                close_episode(saved)

    def on_cmd(msg: Twist) -> None:
        with lock:
            recorder.command(command_of(msg))
            record(TOPICS["cmd_vel"], msg)

    def on_status(msg: String) -> None:
        with lock:
            record(TOPICS["push_status"], msg)
            status = json.loads(msg.data)
            if status.get("status") == "finished":
                recorder.finish(status.get("reason") or "finished")

    def on_pose(topic: str):
        def callback(msg: PoseStamped) -> None:
            with lock:
                record(topic, msg)
        return callback

    def on_shutdown() -> None:
        with lock:
            if recorder.recording:
                close_episode(recorder.abort("aborted"))

    rospy.on_shutdown(on_shutdown)
    rospy.Subscriber(TOPICS["push_goal"], PointStamped, on_goal, queue_size=5)
    rospy.Subscriber(TOPICS["push_state"], Float64MultiArray, on_state, queue_size=20)
    rospy.Subscriber(TOPICS["cmd_vel"], Twist, on_cmd, queue_size=20)
    rospy.Subscriber(TOPICS["push_status"], String, on_status, queue_size=10)
    for key in ("robot_pose", "object_pose"):
        rospy.Subscriber(TOPICS[key], PoseStamped, on_pose(TOPICS[key]), queue_size=200)
    rospy.spin()


if __name__ == "__main__":
    main()
