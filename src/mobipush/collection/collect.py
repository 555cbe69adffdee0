"""Data collection (thesis section 3.3.1): episodes in worker processes, each written durably.

Every episode's randomness comes from ``(seed, episode id)`` alone, so the dataset does not depend on
the number of workers or on the order episodes finish: the same seed gives the same bytes. A run that
is interrupted (Ctrl-C) stops at once and keeps each finished episode, with no temporary file left;
``resume=True`` validates what is there and collects the rest.

Policies (``--policy``): ``navigation`` (MPPI drives the *robot* to the origin; the object rides on the
bumper until it slides off), ``random`` (smooth random commands) and ``controller:NAME`` (any pushing
controller of the registry, pushing to a random goal ahead of the object). Each is a registered
:class:`~mobipush.core.Controller`, run by the one episode loop with the collection protocol below.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from mobipush import __version__
from mobipush.core.episode import OWN_STOP, EpisodeProtocol, run_plant_episode
from mobipush.core.io import remove_temporary_files
from mobipush.core.parallel import parallel_map
from mobipush.core.protocols import Controller
from mobipush.core.state import CONTROL_PERIOD, PushState
from mobipush.data.dataset import (
    DatasetError,
    append_row,
    episode_table,
    file_sha256,
    read_shard,
    write_episode,
    write_manifest,
)
from mobipush.data.schema import FRAMES, SCHEMA, SCHEMA_VERSION, SHARD_DIR, UNITS, shard_name
from mobipush.errors import InputError
from mobipush.registry import ControllerRegistry, ControllerRequest, default_registry
from mobipush.world import FrictionVariability, Scenario, World

THESIS_EPISODES = 422
"""Section 5.1.1: 422 trajectories, 8440 samples."""
POLICIES = ("navigation", "random", "controller:NAME")
CONTROLLER_GOAL_DISTANCE = (2.0, 4.0)
"""``controller:NAME`` pushes to a goal this far ahead of the object [m] ..."""
CONTROLLER_GOAL_SPREAD = 0.6
"""... within this angle of the object's heading [rad]."""


class PolicyError(InputError):
    """An unknown policy name or a bad policy parameter."""


def collection_policy(name: str, registry: ControllerRegistry | None = None) -> str:
    """The registry name of a ``--policy``: ``navigation``, ``random`` or ``controller:NAME`` (a pushing one).

    Raises:
        PolicyError: the name is none of these, or NAME is not a registered pushing controller.
    """
    registry = registry or default_registry()
    if name in ("navigation", "random"):
        return name
    if name.startswith("controller:"):
        controller = name.partition(":")[2]
        pushing = registry.names(pushing=True)
        if controller not in pushing:
            raise PolicyError(f"unknown controller {controller!r} for --policy controller:NAME "
                              f"(available: {', '.join(pushing)})")
        return controller
    raise PolicyError(f"unknown policy {name!r}; choose one of {', '.join(POLICIES)}")


def collection_protocol(policy: str, max_steps: int) -> EpisodeProtocol:
    """The stop rule of collection: the first period without contact, the policy's own stop, or
    ``max_steps``; a pushing controller also stops once the object is within 0.05 m of its goal. No rest, and
    none of the suites' arrival and stall stops (:data:`~mobipush.core.episode.OWN_STOP`)."""
    return EpisodeProtocol(reach_radius=0.05 if policy.startswith("controller:") else None, settle_radius=None,
                           timeout=max_steps * CONTROL_PERIOD, contact_loss_time=0.0, rest_timeout=0.0,
                           stop_on_collision=False, stop_when_done=True, **OWN_STOP)


@dataclass(frozen=True)
class CollectionConfig:
    """What to collect.

    Args:
        episodes: number of episodes (422 in the thesis).
        seed: fixes every episode.
        obj: object spec.
        robot: robot spec (:mod:`mobipush.spec.robots`).
        policy: ``navigation``, ``random`` or ``controller:NAME``.
        limits: ``sim`` or ``real``.
        workspace: half extents ``(ws_x, ws_y)`` of Table 3.1's object positions [m].
        min_distance: the object starts at least this far from the origin [m].
        max_steps: episode length cap (0.1 s steps).
        friction: friction variability of the world.
        model: the dynamics model of a ``controller:mppi`` policy (a spec as ``--model`` takes it).
    """

    episodes: int = THESIS_EPISODES
    seed: int = 0
    obj: str = "box"
    policy: str = "navigation"
    limits: str = "sim"
    robot: str = "husky"
    workspace: tuple[float, float] = (3.0, 2.0)
    min_distance: float = 1.0
    max_steps: int = 300
    friction: FrictionVariability = field(default_factory=FrictionVariability)
    model: str = "default"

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
        Scenario(obj=self.obj, limits=self.limits, robot=self.robot)  # validates all three
        collection_policy(self.policy)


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


def collection_goal(config: CollectionConfig, start: dict, seed: int) -> np.ndarray:
    """The goal ``(2,)`` an episode's policy is given: the origin (navigation: the robot's goal), or a point
    ahead of the object for a pushing controller."""
    if not config.policy.startswith("controller:"):
        return np.zeros(2)
    rng = np.random.default_rng(seed)
    dist = rng.uniform(*CONTROLLER_GOAL_DISTANCE)
    heading = start["object_angle"] + rng.uniform(-CONTROLLER_GOAL_SPREAD, CONTROLLER_GOAL_SPREAD)
    return np.asarray(start["object_position"]) + dist * np.array([math.cos(heading), math.sin(heading)])


def episode_rows(config: CollectionConfig, episode: int, controller: Controller | None = None) -> dict[str, list]:
    """Collect one episode; returns its rows as column lists (the last row: the final state, zero command).

    Args:
        config: what to collect.
        episode: its id (with ``config.seed``, it fixes everything).
        controller: the policy's controller, when the caller keeps one (it is reset with the episode seed).
    """
    seed = episode_seed(config.seed, episode) % 2**31
    rng = np.random.default_rng(episode_seed(config.seed, episode))
    world = World(Scenario(obj=config.obj, seed=seed, friction=config.friction, limits=config.limits,
                           robot=config.robot))
    start = sample_collection_start(rng, config, world.spec.face_length)
    goal = collection_goal(config, start, seed)
    world.reset(goal=tuple(goal), seed=seed, **start)
    if controller is None:
        request = ControllerRequest(limits=config.limits, obj=config.obj, robot=config.robot, seed=seed,
                                    model=config.model)
        controller = default_registry().build(collection_policy(config.policy), request)
    controller.reset(seed)
    rows: dict[str, list] = {}

    def record(state: PushState, command: np.ndarray, _next: PushState) -> None:
        append_row(rows, state, command, last=False)

    run_plant_episode(world, controller, goal, collection_protocol(config.policy, config.max_steps), observer=record)
    append_row(rows, world.state, np.zeros(2), last=True)
    return rows


def collect_episode(config: CollectionConfig, out: str | Path, episode: int) -> tuple[int, int]:
    """Collect one episode into the dataset folder ``out`` (its shard, written atomically); ``(episode, rows)``."""
    rows = episode_rows(config, episode)
    table = episode_table(episode, {k: np.asarray(v) for k, v in rows.items()})
    write_episode(Path(out), episode, table)
    return episode, table.num_rows


def _collect_one(task: tuple[CollectionConfig, str, int]) -> tuple[int, int]:
    return collect_episode(*task)


@contextmanager
def _single_torch_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _worker_init() -> None:
    torch.set_num_threads(1)  # one core per worker; also makes reductions independent of thread count


def build_manifest(directory: Path, config: CollectionConfig, complete: bool) -> dict:
    """The manifest of what is in ``directory/shards`` now."""
    scenario = Scenario(obj=config.obj, limits=config.limits, friction=config.friction, robot=config.robot)
    shards = []
    for episode in range(config.episodes):
        path = directory / SHARD_DIR / shard_name(episode)
        if path.is_file():
            shards.append({"episode": episode, "file": path.name, "rows": read_shard(path).num_rows,
                           "sha256": file_sha256(path)})
    return {
        "format": "mobipush-dataset", "schema_version": SCHEMA_VERSION, "columns": SCHEMA.names,
        "units": UNITS, "frames": FRAMES, "control_period": CONTROL_PERIOD,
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
    remove_temporary_files(shard_dir)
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


def check_output_folder(out: str | Path, resume: bool) -> Path:
    """``out`` as a Path; InputError when it is a file, or a non-empty folder and ``resume`` is off."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"output folder {out} is a file")
    if out.exists() and any(out.iterdir()) and not resume:
        raise InputError(f"output folder {out} is not empty; pass --resume to continue it")
    return out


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
    out = check_output_folder(out, resume)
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
                    _collect_one((config, str(out), episode))
                    done.add(episode)
                    if progress:
                        progress(len(done), config.episodes)
        else:
            def finished(_task, result: tuple[int, int]) -> None:
                done.add(result[0])
                if progress:
                    progress(len(done), config.episodes)

            parallel_map(_collect_one, [(config, str(out), e) for e in todo], workers, finished,
                         initializer=_worker_init)
    finally:  # also on Ctrl-C: no temporary shard left, a manifest of what is there
        remove_temporary_files(out / SHARD_DIR)
        manifest = build_manifest(out, config, complete=len(finished_episodes(out, config.episodes)) == config.episodes)
        write_manifest(out, manifest)
    return manifest
