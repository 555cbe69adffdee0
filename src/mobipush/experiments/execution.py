"""How a suite's episodes are executed, wherever they run (this process, worker processes, Ray actors): the
episodes of a suite (:class:`EpisodeSpec`), each worker's controllers built once (:class:`ControllerCache`), and
chunks of episodes run one by one or in lockstep (:func:`run_chunk`) into records. What to run and what is on disk
(resuming, checks, reports) is :mod:`mobipush.experiments.runner`'s.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
import torch

from mobipush.core.episode import DEFAULT_ARRIVAL_RADIUS, pose_goal
from mobipush.core.protocols import BatchesEpisodes, Controller, ReportsEpisode
from mobipush.experiments.batched import BatchJob, batch_controllers, run_batch
from mobipush.experiments.episode import run_episode
from mobipush.experiments.provenance import current_provenance, source_commit
from mobipush.experiments.suites import SuiteConfig
from mobipush.registry import ControllerRegistry, ControllerRequest, default_registry

RUNNER_THREADS = 1
"""torch threads per episode: every backend runs each episode on one thread (an MPPI episode's outcome depends on
the thread count), and records it."""


def file_safe(text: str) -> str:
    """``text`` with every run of characters other than letters, digits, ``.``, ``=`` and ``-`` made one ``-``
    (object and robot specs as parts of file and folder names)."""
    return re.sub(r"[^A-Za-z0-9.=-]+", "-", text)


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode of a suite."""

    obj: str
    goal: tuple[float, float]
    controller: str
    seed: int

    @property
    def key(self) -> str:
        """A file-name-safe unique name, e.g. ``mppi__box__3.00_-1.50__10000``, or for a pose goal with its heading
        [deg], ``mppi__box__3.00_-1.50_yaw-30__10000``."""
        obj = file_safe(self.obj)
        heading = f"_yaw{self.goal[2]:g}" if len(self.goal) == 3 else ""
        return f"{self.controller}__{obj}__{self.goal[0]:.2f}_{self.goal[1]:.2f}{heading}__{self.seed}"


def episode_specs(suite: SuiteConfig) -> list[EpisodeSpec]:
    """The suite's episodes; the same seed list for every object, goal and controller."""
    return [EpisodeSpec(obj, goal, controller, seed)
            for obj in suite.objects for goal in suite.goals for controller in suite.controllers
            for seed in suite.seed_list]


class ControllerCache:
    """The controllers of one worker: each (controller, object) of a suite is built once (its model loaded
    once) and reset with the episode's seed before every episode, which makes it behave as freshly built."""

    def __init__(self, suite: SuiteConfig, registry: ControllerRegistry | None = None, device: str = "cpu"):
        self.suite, self.device = suite, device
        self.registry = registry or default_registry()
        self._controllers: dict[tuple[str, str], Controller] = {}
        self._settings: dict[tuple[str, str], dict] = {}
        self._batches: dict[tuple[str, str], list[Controller]] = {}
        self._commit: tuple[str | None, bool | None] | None = None

    def provenance(self) -> dict:
        """This process's provenance now (:func:`~mobipush.experiments.provenance.current_provenance`; the git
        lookup is done once)."""
        if self._commit is None:
            self._commit = source_commit()
        return current_provenance(self._commit)

    def request(self, controller: str, obj: str, seed: int = 0) -> ControllerRequest:
        suite = self.suite
        options = dict((suite.controller_options or {}).get(controller, {}))
        arrival = suite.arrival_radius if suite.arrival_radius != DEFAULT_ARRIVAL_RADIUS else None
        return ControllerRequest(limits=suite.limits, obj=obj, robot=suite.robot, seed=seed, model=suite.model,
                                 samples=suite.samples, policy=suite.policy, scene=suite.scene, device=self.device,
                                 options=options, arrival_radius=arrival)

    def controller(self, spec: EpisodeSpec) -> Controller:
        key = (spec.controller, spec.obj)
        if key not in self._controllers:
            self._controllers[key] = self.registry.build(spec.controller, self.request(*key, seed=spec.seed))
        return self._controllers[key]

    def batch(self, spec: EpisodeSpec, count: int) -> list[Controller]:
        """``count`` controllers of the spec's (controller, object) for one batch: the cached one and its
        siblings, built once and kept (they share its model)."""
        key = (spec.controller, spec.obj)
        controllers = self._batches.get(key, [])
        if len(controllers) < count:
            controllers = batch_controllers(self.controller(spec), count)
            self._batches[key] = controllers
        return controllers[:count]

    def settings(self, controller: str, obj: str) -> dict:
        key = (controller, obj)
        if key not in self._settings:
            built = self.controller(EpisodeSpec(obj, (0.0, 0.0), controller, self.suite.first_seed))
            self._settings[key] = self.registry.settings(controller, self.request(controller, obj), built)
        return self._settings[key]


def run_one(suite: SuiteConfig, spec: EpisodeSpec, keep_trajectory: bool, cache: ControllerCache | None = None) -> dict:
    """Run one episode in this process and return its record (metrics, and the trajectory if asked)."""
    cache = cache or ControllerCache(suite)
    controller = cache.controller(spec)
    result = run_episode(controller, pose_goal(spec.goal), spec.seed, suite.scenario(spec.obj), suite.protocol(),
                         name=spec.controller)
    return _record(suite, spec, result, keep_trajectory, cache, controller)


def _record(suite: SuiteConfig, spec: EpisodeSpec, result, keep_trajectory: bool, cache: ControllerCache,
            controller: Controller | None = None) -> dict:
    """An episode's record; a controller with an ``episode_report()`` (what it learned during the push, e.g. the
    context an adapting MPPI inferred) adds it as ``controller_report``."""
    faults = suite.fault_config()
    record = {"suite": suite.name, "scene": suite.scene, "object": spec.obj,
              **({"robot": suite.robot} if suite.robot != "husky" else {}),
              "faults": faults.to_dict() if faults is not None else {}, **result.metrics(),
              "settings": cache.settings(spec.controller, spec.obj), "protocol": suite.protocol().to_dict(),
              "provenance": cache.provenance()}
    if isinstance(controller, ReportsEpisode):
        record["controller_report"] = controller.episode_report()
    if keep_trajectory:
        record["trajectory"] = {"robot": np.round(result.robot, 5).tolist(),
                                "object": np.round(result.object, 5).tolist()}
    return record


def batchable(suite: SuiteConfig, controller: str, cache: ControllerCache | None = None) -> bool:
    """Whether a suite's controller can plan episodes together (a :class:`~mobipush.core.protocols.BatchesEpisodes`:
    the pushing MPPI)."""
    cache = cache or ControllerCache(suite)
    return isinstance(cache.controller(EpisodeSpec(suite.objects[0], suite.goals[0], controller, suite.first_seed)),
                      BatchesEpisodes)


def batch_specs(suite: SuiteConfig, specs: list[EpisodeSpec], batch: int,
                cache: ControllerCache | None = None) -> list[list[EpisodeSpec]]:
    """The episodes in chunks to run in lockstep: up to ``batch`` of one (controller, object) for a batchable
    controller, one by one otherwise; in spec order."""
    cache = cache or ControllerCache(suite)
    can = {c: batch > 1 and batchable(suite, c, cache) for c in suite.controllers}
    chunks: list[list[EpisodeSpec]] = []
    open_chunk: dict[tuple[str, str], list[EpisodeSpec]] = {}
    for spec in specs:
        if not can[spec.controller]:
            chunks.append([spec])
            continue
        key = (spec.controller, spec.obj)
        chunk = open_chunk.get(key)
        if chunk is None or len(chunk) >= batch:
            chunk = open_chunk[key] = []
            chunks.append(chunk)
        chunk.append(spec)
    return chunks


def run_chunk(suite: SuiteConfig, chunk: list[EpisodeSpec], precision: str = "episode",
              cache: ControllerCache | None = None) -> list[dict]:
    """Run a chunk of :func:`batch_specs` in this process (one episode alone, several in lockstep)."""
    cache = cache or ControllerCache(suite)
    if len(chunk) == 1:
        spec = chunk[0]
        return [run_one(suite, spec, spec.seed == suite.first_seed, cache)]
    controllers = cache.batch(chunk[0], len(chunk))
    jobs = [BatchJob(c, pose_goal(spec.goal), spec.seed, suite.scenario(spec.obj), suite.protocol(), spec.controller)
            for c, spec in zip(controllers, chunk)]
    results = run_batch(jobs, precision)
    records = []
    for spec, result, controller in zip(chunk, results, controllers, strict=True):
        record = _record(suite, spec, result, spec.seed == suite.first_seed, cache, controller)
        if precision != "episode":
            record["runner"] = {"batch_precision": precision}
        records.append(record)
    return records


class WorkerState:
    """What one suite worker process keeps between episodes: its :class:`ControllerCache`."""

    cache: ControllerCache | None = None


def worker_init(suite: SuiteConfig, device: str = "cpu") -> None:
    torch.set_num_threads(RUNNER_THREADS)  # one core per worker process
    WorkerState.cache = ControllerCache(suite, device=device)


def worker_run(task: tuple[SuiteConfig, list[EpisodeSpec], str]) -> list[dict]:
    suite, chunk, precision = task
    return run_chunk(suite, chunk, precision, WorkerState.cache)
