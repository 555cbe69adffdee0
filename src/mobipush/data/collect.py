"""Data collection (thesis section 3.3.1): episodes in worker processes, each written durably.

Every episode's randomness comes from ``(seed, episode id)`` alone, so the dataset does not depend on
the number of workers or on the order episodes finish: the same seed gives the same bytes. A run that
is interrupted keeps each finished episode; ``resume=True`` validates what is there and collects the
rest.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from mobipush import __version__
from mobipush.data.dataset import (
    DatasetError,
    episode_table,
    file_sha256,
    read_shard,
    write_episode,
    write_manifest,
)
from mobipush.data.policies import make_policy
from mobipush.data.schema import FRAMES, SCHEMA, SCHEMA_VERSION, SHARD_DIR, UNITS, shard_name
from mobipush.errors import InputError
from mobipush.world import FrictionVariability, PushState, Scenario, World

THESIS_EPISODES = 422
"""Section 5.1.1: 422 trajectories, 8440 samples."""


@dataclass(frozen=True)
class CollectionConfig:
    """What to collect.

    Args:
        episodes: number of episodes (422 in the thesis).
        seed: fixes every episode.
        obj: object spec.
        policy: ``navigation``, ``random`` or ``controller:NAME``.
        limits: ``sim`` or ``real``.
        workspace: half extents ``(ws_x, ws_y)`` of Table 3.1's object positions [m].
        min_distance: the object starts at least this far from the origin [m].
        max_steps: episode length cap (0.1 s steps).
        friction: friction variability of the world.
    """

    episodes: int = THESIS_EPISODES
    seed: int = 0
    obj: str = "box"
    policy: str = "navigation"
    limits: str = "sim"
    workspace: tuple[float, float] = (3.0, 2.0)
    min_distance: float = 1.0
    max_steps: int = 300
    friction: FrictionVariability = field(default_factory=FrictionVariability)

    def __post_init__(self) -> None:
        if not (isinstance(self.episodes, int) and self.episodes >= 1):
            raise InputError(f"collection episodes={self.episodes!r} must be a positive integer")
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise InputError(f"collection seed={self.seed!r} must be a non-negative integer")
        if not (self.workspace[0] > 0 and self.workspace[1] > 0):
            raise InputError(f"collection workspace={self.workspace} must be positive half extents")
        if not (0 <= self.min_distance < math.hypot(*self.workspace)):
            raise InputError(f"collection min_distance={self.min_distance} does not fit the workspace")
        if not (isinstance(self.max_steps, int) and self.max_steps >= 1):
            raise InputError(f"collection max_steps={self.max_steps!r} must be a positive integer")
        Scenario(obj=self.obj, limits=self.limits)  # validates both


def episode_seed(seed: int, episode: int) -> int:
    """The seed of one episode, independent of workers and order."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])


def sample_collection_start(rng: np.random.Generator, config: CollectionConfig, face_length: float) -> dict:
    """Table 3.1: object anywhere in the workspace, facing within 30 deg of the origin; robot within 5 deg
    of the object's angle and O_y_r within +-L/2."""
    ws_x, ws_y = config.workspace
    while True:
        pos = np.array([rng.uniform(-ws_x, ws_x), rng.uniform(-ws_y, ws_y)])
        if np.hypot(*pos) >= config.min_distance:
            break
    to_origin = math.atan2(-pos[1], -pos[0])
    object_angle = to_origin + rng.uniform(-math.radians(30), math.radians(30))
    return {
        "object_position": (float(pos[0]), float(pos[1])),
        "object_angle": float(object_angle),
        "robot_angle": float(object_angle + rng.uniform(-math.radians(5), math.radians(5))),
        "contact_offset": float(rng.uniform(-0.5 * face_length, 0.5 * face_length)),
    }


def _record(rows: dict[str, list], step: int, state: PushState, command, last: bool) -> None:
    values = {
        "step": step, "time": state.time,
        "robot_x": state.robot[0], "robot_y": state.robot[1], "robot_theta": state.robot[2],
        "robot_v": state.robot[3], "robot_omega": state.robot[4],
        "object_x": state.object[0], "object_y": state.object[1], "object_theta": state.object[2],
        "object_vx": state.object[3], "object_vy": state.object[4], "object_omega": state.object[5],
        "command_v": command[0], "command_omega": command[1], "in_contact": state.in_contact,
        "touching": state.touching, "contact_gap": state.contact_gap, "contact_angle": state.contact_angle,
        "friction": state.friction, "last": last,
    }
    for key, value in values.items():
        rows.setdefault(key, []).append(value)


def run_episode(config: CollectionConfig, episode: int) -> dict[str, list]:
    """Collect one episode; returns its rows as column lists. Stops when contact is lost."""
    seed = episode_seed(config.seed, episode)
    rng = np.random.default_rng(seed)
    world = World(Scenario(obj=config.obj, seed=seed % 2**31, friction=config.friction, limits=config.limits))
    start = sample_collection_start(rng, config, world.spec.face_length)
    state = world.reset(goal=(0.0, 0.0), seed=seed % 2**31, **start)
    policy = make_policy(config.policy, world.limits)
    policy.reset(state, seed % 2**31)
    rows: dict[str, list] = {}
    for step in range(config.max_steps):
        command = world.limits.clip_command(policy.act(state))
        _record(rows, step, state, command, last=False)
        state = world.step(command)
        if not state.in_contact or policy.done(state):
            break
    _record(rows, len(rows["step"]), state, np.zeros(2), last=True)
    return rows


def _collect_one(config: CollectionConfig, out: str, episode: int) -> tuple[int, int]:
    rows = run_episode(config, episode)
    table = episode_table(episode, {k: np.asarray(v) for k, v in rows.items()})
    write_episode(Path(out), episode, table)
    return episode, table.num_rows


@contextmanager
def _single_torch_thread():
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _worker_init() -> None:
    import torch

    torch.set_num_threads(1)  # one core per worker; also makes reductions independent of thread count


def build_manifest(directory: Path, config: CollectionConfig, complete: bool) -> dict:
    """The manifest of what is in ``directory/shards`` now."""
    scenario = Scenario(obj=config.obj, limits=config.limits, friction=config.friction)
    shards = []
    for episode in range(config.episodes):
        path = directory / SHARD_DIR / shard_name(episode)
        if path.is_file():
            shards.append({"episode": episode, "file": path.name, "rows": read_shard(path).num_rows,
                           "sha256": file_sha256(path)})
    return {
        "format": "mobipush-dataset", "schema_version": SCHEMA_VERSION, "columns": SCHEMA.names,
        "units": UNITS, "frames": FRAMES, "control_period": 0.1,
        "object": asdict(scenario.object_spec), "robot": asdict(scenario.robot),
        "limits": asdict(scenario.limit_profile), "friction": asdict(config.friction),
        "policy": config.policy, "seed": config.seed, "source": "simulation",
        "collection": {**asdict(config), "friction": asdict(config.friction)},
        "episodes": len(shards), "samples": int(sum(s["rows"] for s in shards)),
        "episodes_requested": config.episodes, "complete": complete, "shards": shards,
        "mobipush_version": __version__,
    }


def finished_episodes(directory: Path, episodes: int) -> set[int]:
    """Episode ids whose shards are present and readable; unreadable ones are removed (re-collected)."""
    done = set()
    shard_dir = directory / SHARD_DIR
    if not shard_dir.is_dir():
        return done
    for tmp in shard_dir.glob(".*.tmp"):
        tmp.unlink()
    for episode in range(episodes):
        path = shard_dir / shard_name(episode)
        if not path.is_file():
            continue
        try:
            read_shard(path)
        except DatasetError:
            path.unlink()
            continue
        done.add(episode)
    return done


def collect(config: CollectionConfig, out: str | Path, workers: int | None = None, resume: bool = False,
            progress: Callable[[int, int], None] | None = None) -> dict:
    """Collect ``config.episodes`` episodes into ``out`` and return the manifest.

    Args:
        config: what to collect.
        out: dataset folder.
        workers: worker processes (default: the number of cores).
        resume: keep the finished episodes in ``out`` and collect only the missing ones. Without it,
            a non-empty ``out`` is refused rather than overwritten.
        progress: ``progress(done, total)`` after each episode (the CLI draws a bar with it).
    """
    out = Path(out)
    if out.exists() and any(out.iterdir()) and not resume:
        raise InputError(f"output folder {out} is not empty; pass --resume to continue it")
    out.mkdir(parents=True, exist_ok=True)
    done = finished_episodes(out, config.episodes) if resume else set()
    todo = [e for e in range(config.episodes) if e not in done]
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    if progress:
        progress(len(done), config.episodes)
    try:
        if workers == 1:
            with _single_torch_thread():
                for episode in todo:
                    _collect_one(config, str(out), episode)
                    done.add(episode)
                    if progress:
                        progress(len(done), config.episodes)
        else:
            with ProcessPoolExecutor(workers, mp_context=get_context("spawn"), initializer=_worker_init) as pool:
                futures = [pool.submit(_collect_one, config, str(out), e) for e in todo]
                try:
                    for future in as_completed(futures):
                        episode, _ = future.result()
                        done.add(episode)
                        if progress:
                            progress(len(done), config.episodes)
                except BaseException:
                    for f in futures:
                        f.cancel()
                    raise
    finally:
        manifest = build_manifest(out, config, complete=len(finished_episodes(out, config.episodes)) == config.episodes)
        write_manifest(out, manifest)
    return manifest
