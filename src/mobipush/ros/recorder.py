"""The data saver's logic: states and commands at 10 Hz into the dataset format, one shard per episode.

A row is the state at a control period and the command applied from then on (:mod:`mobipush.data.schema`),
``step`` the period's index (periods without a fresh state, in a mocap gap, are missing rather than repeated):
on the robot the command for a state comes a few milliseconds after it, so a row is completed when the
next state arrives, with the last command sent in between. After the controller ends the push the
recorder goes on until the object is at rest (or ``rest_timeout``), as the in-process episode does, then
writes the episode's shard and a new manifest, each atomically: ``mobipush train`` takes the folder as is,
and an interrupt never leaves half an episode.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from mobipush.core.episode import EpisodeProtocol, EpisodeResult, episode_result
from mobipush.core.io import atomic_write_bytes, remove_temporary_files
from mobipush.core.state import CONTROL_PERIOD, PushState
from mobipush.data.dataset import (
    Dataset,
    append_row,
    appended_manifest,
    episode_table,
    shard_entries,
    write_episode,
    write_manifest,
)
from mobipush.data.schema import SHARD_DIR
from mobipush.errors import InputError
from mobipush.spec.objects import parse_object_spec
from mobipush.spec.robots import parse_robot_spec

EPISODES_FILE = "episodes.json"
"""Per-episode metadata beside the manifest: goal, stop reason, seed, source."""


@dataclass(frozen=True)
class RecorderConfig:
    """Args:
        obj: the object spec being pushed (written to the manifest; training reads its geometry).
        limits: the limit profile name the robot runs under (that profile of ``robot``).
        source: where the data comes from (``sim-lab`` for the simulated lab, ``robot`` for the real one).
        rest_speed: after the push, recording stops once the estimated object speed is below this [m/s]
            (mocap velocities are noisy: 1 cm/s, not the simulator's 1 mm/s) ...
        rest_timeout: ... or after this long [s].
    """

    obj: str = "box"
    limits: str = "sim"
    source: str = "sim-lab"
    robot: str = "husky"
    rest_speed: float = 0.01
    rest_timeout: float = 3.0

    def __post_init__(self) -> None:
        parse_object_spec(self.obj)
        parse_robot_spec(self.robot).limits(self.limits)
        if not (math.isfinite(self.rest_speed) and self.rest_speed > 0 and math.isfinite(self.rest_timeout)
                and self.rest_timeout >= 0):
            raise InputError(f"recorder rest_speed={self.rest_speed} and rest_timeout={self.rest_timeout} "
                             "must be positive")


class EpisodeRecorder:
    """Records episodes into a dataset folder.

    Example::

        rec = EpisodeRecorder("data/", RecorderConfig(limits="real", source="robot"))
        rec.start(goal=(3, 0))
        rec.command((0.2, 0.0)); rec.state(s)       # as they arrive
        rec.finish("reached")                       # the controller ended the push
        ...                                         # states until the object rests: rec.saved is set
    """

    def __init__(self, directory: str | Path, config: RecorderConfig | None = None):
        self.directory = Path(directory)
        self.config = config or RecorderConfig()
        self.directory.mkdir(parents=True, exist_ok=True)
        remove_temporary_files(self.directory / SHARD_DIR)
        remove_temporary_files(self.directory)
        self.episode: int | None = None
        self.saved: dict | None = None
        self._rows: dict[str, list] = {}
        self._pending: PushState | None = None
        self._command = np.zeros(2)
        self._goal = np.zeros(2)
        self._meta: dict = {}
        self._finished_at: float | None = None
        self._first_time = 0.0

    @property
    def recording(self) -> bool:
        return self.episode is not None

    def next_episode_id(self) -> int:
        existing = [e["episode"] for e in shard_entries(self.directory)]
        return max(existing) + 1 if existing else 0

    def start(self, goal, episode: int | None = None, **meta) -> int:
        """Begin an episode towards ``goal`` (id: the next free one); ``meta`` (seed, scene, ...) is stored with it."""
        if self.recording:
            raise RuntimeError(f"episode {self.episode} is still being recorded")
        self.episode = self.next_episode_id() if episode is None else int(episode)
        self._goal = np.asarray(goal, dtype=float)
        self._rows, self._pending, self._command = {}, None, np.zeros(2)
        self._meta, self._finished_at, self.saved = dict(meta), None, None
        return self.episode

    def command(self, command) -> None:
        """The command just sent (it applies to the pending state)."""
        if self._finished_at is None:
            self._command = np.asarray(command, dtype=float)

    def state(self, state: PushState) -> dict | None:
        """A new state; returns the saved episode's metadata when this state completed the episode."""
        if not self.recording:
            return None
        if self._pending is not None:
            if state.time <= self._pending.time:
                return None  # a repeated or late state
            self._append(self._pending, self._command, last=False)
        self._pending = state
        if self._finished_at is not None:
            speed = float(np.hypot(state.object[3], state.object[4]))
            if speed < self.config.rest_speed or state.time - self._finished_at >= self.config.rest_timeout - 1e-9:
                return self._save()
        return None

    def finish(self, reason: str) -> None:
        """The push ended (``reason``: a protocol stop reason); from now on commands are zero, and the episode is
        saved once the object rests."""
        if self.recording and self._finished_at is None:
            self._meta["stop_reason"] = reason
            self._finished_at = self._pending.time if self._pending is not None else 0.0
            self._command = np.zeros(2)

    def abort(self, reason: str = "aborted") -> dict | None:
        """Save what was recorded now (shutdown): nothing recorded is lost."""
        if not self.recording or self._pending is None:
            self.episode = None
            return None
        self._meta.setdefault("stop_reason", reason)
        return self._save()

    # ------------------------------------------------------------------ internals
    def _append(self, state: PushState, command, last: bool) -> None:
        """A row numbered by its control period since the episode's first state: states lost to a tracking gap
        leave a gap in ``step``, so training never takes a transition across it."""
        steps = self._rows.get("step", [])
        if not steps:
            self._first_time = state.time
        step = int(round((state.time - self._first_time) / CONTROL_PERIOD))
        append_row(self._rows, state, command, last, step=max(step, steps[-1] + 1) if steps else 0)

    def _save(self) -> dict:
        assert self.episode is not None and self._pending is not None
        self._append(self._pending, np.zeros(2), last=True)
        table = episode_table(self.episode, {k: np.asarray(v) for k, v in self._rows.items()})
        write_episode(self.directory, self.episode, table)
        meta = {"episode": self.episode, "goal": self._goal.tolist(), "rows": table.num_rows,
                "stop_reason": "unknown", **self._meta}
        episodes = read_episode_meta(self.directory)
        episodes[str(self.episode)] = meta
        atomic_write_bytes(self.directory / EPISODES_FILE, (json.dumps(episodes, indent=2, sort_keys=True) + "\n").encode())
        write_manifest(self.directory, self._manifest())
        self.saved, self.episode, self._pending = meta, None, None
        return meta

    def _manifest(self) -> dict:
        robot = parse_robot_spec(self.config.robot)
        return appended_manifest(self.directory, asdict(parse_object_spec(self.config.obj)), asdict(robot.geometry),
                                 asdict(robot.limits(self.config.limits)), self.config.source, "ros",
                                 episode_meta_file=EPISODES_FILE)


def read_episode_meta(directory: str | Path) -> dict[str, dict]:
    """The per-episode metadata a recorder wrote (``{}`` when there is none)."""
    path = Path(directory) / EPISODES_FILE
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise InputError(f"{path} is not valid JSON: {err}") from None
    if not isinstance(data, dict):
        raise InputError(f"{path} is not a mapping of episode ids")
    return data


def recorded_episode_result(directory: str | Path, episode: int, protocol: EpisodeProtocol | None = None,
                            name: str = "controller", collisions=None) -> EpisodeResult:
    """The section 4.3 metrics of a recorded episode, read back from its dataset folder.

    ``collisions``: a scene's :class:`~mobipush.planning.collisions.PoseCollisions`; under a protocol that stops on
    collisions, the episode is scored as ending at its first recorded state where the robot or the object touches
    an obstacle (stop reason ``collision``), as an in-process episode would have ended there: for recordings made
    without the controller's own collision stop (a lab's bag, an older run)."""
    meta = read_episode_meta(directory).get(str(episode))
    if meta is None:
        raise InputError(f"dataset {directory} has no recorded episode {episode}")
    protocol = protocol or EpisodeProtocol()
    arrays = Dataset.open(directory).arrays([episode])
    robot, obj, commands = arrays["robot"], arrays["object"], arrays["command"][:-1]
    reason = meta.get("stop_reason", "unknown")
    if collisions is not None and protocol.stop_on_collision and reason != "collision":
        first = collisions.first_collision(robot, obj)
        if first is not None:
            robot, obj, commands, reason = robot[:first + 1], obj[:first + 1], commands[:first], "collision"
    return episode_result(name, meta["goal"], int(meta.get("seed", 0)), reason, robot, obj, commands, protocol,
                          CONTROL_PERIOD)
