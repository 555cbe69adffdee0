"""``data_saver``: ``push_state`` and ``cmd_vel`` into the dataset format, episode by episode (its logic:
:class:`~mobipush.ros.recorder.EpisodeRecorder`).

An episode starts when the controller's ``push_status`` names a new goal and ends when it says the push is
over (``arrived``, ``stalled`` or ``failed``) and the object has come to rest; its shard, ``episodes.json``
and the manifest are then written atomically into ``out``. Every message of the episode (mocap poses
included) goes into a bag beside it under ``out/bags/``: on ROS 1 ``episode-NNNNNN.bag`` and a ROS 2 copy in
MCAP storage (``episode-NNNNNN-mcap/``; ``mcap`` false turns the copy off), on ROS 2 the MCAP bag alone.
With ``record`` set, the whole session also goes into one MCAP bag at that path (``mobipush ros-lab
--record``). ``~saved`` (JSON, latched) announces each saved episode. On shutdown a running episode is saved as
it stands (``stop_reason`` "aborted"). Parameters: ``out``, ``obj``, ``limits``, ``source``, ``seed``,
``scene`` (stored with the episode), ``exit_when_saved`` (stop the node after one episode), ``mcap``,
``record``, ``cmd_vel_stamped``, ``mocap_type``.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path

from mobipush.ros.messages import POSE_TYPES, command_of, json_msg, push_state_of
from mobipush.ros.port import TOPICS, Bag, NodeLogic
from mobipush.ros.recorder import EpisodeRecorder, RecorderConfig

ENDED = ("arrived", "stalled", "failed")
"""``push_status`` states that end an episode."""


class DataSaverNode(NodeLogic):
    name = "data_saver"

    def __init__(self, port):
        super().__init__(port)
        self.lock = threading.RLock()
        self.bag: Bag | None = None
        self.session: Bag | None = None
        self.recorder: EpisodeRecorder | None = None
        self.goal = None

    def configure(self) -> None:
        port, param = self.port, self.port.param
        self.out = Path(param("out", "ros-data", str)).expanduser()
        self.recorder = EpisodeRecorder(self.out, RecorderConfig(obj=param("obj", "box", str),
                                                                 limits=param("limits", "sim", str),
                                                                 robot=param("robot", "husky", str),
                                                                 source=param("source", "sim-lab", str)))
        self.meta = {"seed": param("seed", 0, int), "scene": param("scene", "", str) or None}
        self.exit_when_saved = param("exit_when_saved", False, bool)
        self.mcap = param("mcap", True, bool)
        self.requested_episode = param("episode", -1, int)
        record = param("record", "", str)
        if record:
            self.session = port.open_bag(Path(record).expanduser(), whole_name=True, mcap_copy=False)
        self.saved_pub = port.publisher("~saved", "std_msgs/String", "latched", 10)
        stamped = param("cmd_vel_stamped", False, bool)
        pose_type = POSE_TYPES[param("mocap_type", "pose", str)]
        port.subscribe(TOPICS["push_status"], "std_msgs/String", self.on_status, "latched", 10)
        port.subscribe(TOPICS["push_state"], "std_msgs/Float64MultiArray", self.on_state, "reliable", 20)
        port.subscribe(TOPICS["cmd_vel"], "geometry_msgs/TwistStamped" if stamped else "geometry_msgs/Twist",
                       self.on_cmd, "reliable", 20)
        port.subscribe(TOPICS["push_goal"], "geometry_msgs/PointStamped", self.on_goal, "reliable", 5)  # any publisher
        port.subscribe(TOPICS["goal_pose"], "geometry_msgs/PoseStamped", self.on_goal_pose, "reliable", 5)
        for key in ("robot_pose", "object_pose"):
            port.subscribe(TOPICS[key], pose_type, self.recording_of(TOPICS[key]), "sensor", 200, raw=True)

    # ------------------------------------------------------------------ bags
    def record(self, topic: str, msg) -> None:
        now = self.port.now()
        name = self.port.resolve(topic)
        if self.bag is not None:
            self.bag.write(name, msg, now)
        if self.session is not None:
            self.session.write(name, msg, now)

    def recording_of(self, topic: str):
        def callback(msg) -> None:
            with self.lock:
                self.record(topic, msg)
        return callback

    def close_episode(self, saved: dict | None) -> None:
        if self.bag is not None:
            try:
                self.bag.close()
            except Exception as err:  # the dataset is saved either way; the bag is a convenience
                self.port.log("warn", f"data_saver: the episode's bag is incomplete: {err}")
            self.bag = None
        if saved is not None:
            self.saved_pub.publish(json_msg(self.port, saved))
            self.port.log("info", f"data_saver: episode {saved['episode']} saved ({saved['rows']} rows, "
                                  f"{saved.get('stop_reason')})")
            if self.exit_when_saved:
                self.port.shutdown("episode saved")

    # ------------------------------------------------------------------ inputs
    def on_status(self, msg) -> None:
        try:
            status = json.loads(msg.data)
        except ValueError:
            self.port.log("error", f"data_saver: push_status is not JSON: {msg.data[:80]!r}", throttle=5.0)
            return
        with self.lock:
            goal = status.get("goal")
            goal = None if not goal else (float(goal[0]), float(goal[1]))
            if goal is not None and goal != self.goal:
                self.goal = goal
                self.start_episode(goal)
            self.record(TOPICS["push_status"], msg)
            if status.get("state") in ENDED:
                self.recorder.finish(status.get("stop_reason") or status["state"])

    def start_episode(self, goal) -> None:
        if self.recorder.recording:
            self.close_episode(self.recorder.abort("new goal"))
        requested = self.requested_episode
        episode = self.recorder.start(goal, None if requested < 0 or self.recorder.saved is not None else requested,
                                      **self.meta)
        self.bag = self.port.open_bag(self.out / "bags" / f"episode-{episode:06d}", mcap_copy=self.mcap)

    def on_goal(self, msg) -> None:
        with self.lock:
            self.record(TOPICS["push_goal"], msg)

    def on_goal_pose(self, msg) -> None:
        with self.lock:
            self.record(TOPICS["goal_pose"], msg)

    def on_state(self, msg) -> None:
        with self.lock:
            try:
                state, _health = push_state_of(msg)
            except ValueError as err:
                self.port.log("error", f"data_saver: {err}", throttle=5.0)
                return
            self.record(TOPICS["push_state"], msg)
            saved = self.recorder.state(state)
            if saved is not None:
                self.close_episode(saved)

    def on_cmd(self, msg) -> None:
        with self.lock:
            self.recorder.command(command_of(msg))
            self.record(TOPICS["cmd_vel"], msg)

    def shutdown(self) -> None:
        with self.lock:
            if self.recorder is not None and self.recorder.recording:
                self.close_episode(self.recorder.abort("aborted"))
            if self.session is not None:
                paths = self.session.close()
                self.session = None
                self.port.log("info", f"data_saver: session recorded in {', '.join(map(str, paths))}")
        super().shutdown()

