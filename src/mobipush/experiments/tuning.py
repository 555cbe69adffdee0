"""Tuning a controller on tuning seeds: settings overridden through the registry, episodes as a suite runs them.

``mobipush tune-controller`` runs one controller on goals x tuning seeds with any setting overridden
(``--set SECTION.NAME=VALUE``), in worker processes, and prints per goal the success rate, mean accuracy,
pushing time and "creep" (the seconds of pushing after the object first came within 3 cm of where it ended).
The overrides become the registry's controller options (:data:`SECTIONS`), so a tuned setting is exactly what
a suite's ``controller_options`` would run, and the records carry it in their settings.

Seeds of the development and evaluation blocks (:mod:`mobipush.core.seeds`: 10000-10999 and 100000-100999) are
refused: tuning on them would make the tables tuned.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mobipush.core.episode import DEFAULT_ARRIVAL_RADIUS
from mobipush.core.seeds import refuse_for_tuning
from mobipush.core.state import CONTROL_PERIOD
from mobipush.errors import InputError
from mobipush.experiments.execution import EpisodeSpec, episode_specs, worker_init
from mobipush.experiments.suites import SuiteConfig

SECTIONS: dict[str, str] = {
    "weights": "PushCostWeights fields (mppi)",
    "critics": "cost terms by name, critics.NAME.weight or critics.NAME.enabled (mppi)",
    "pushing": "PushingConfig fields (mppi)",
    "mppi": "MPPIConfig fields (mppi)",
    "corridor": "CorridorWeights fields (mppi, with --scene)",
    "planner": "CorridorPlanner arguments (with --scene)",
    "adaptive": "AdaptiveConfig fields (adaptive)",
    "follower": "follower.lookahead, the corridor follower's (adaptive, with --scene)",
}
"""What ``--set SECTION.NAME=VALUE`` can override, and where it goes."""

CREEP_BAND = 0.03
"""The creep time counts from when the object first came this close [m] to where it ended."""


def parse_overrides(items: list[str]) -> dict[str, dict]:
    """``["weights.c4_angle=20", "critics.variance.enabled=false", ...]`` -> ``{section: {name: value}}`` (values
    are JSON; lists become tuples; a third dotted part nests: ``{"critics": {"variance": {"enabled": False}}}``).

    Raises:
        InputError: an item that is not ``SECTION.NAME=VALUE`` with a known section, or whose value is not JSON.
    """
    out: dict[str, dict] = {}
    for item in items:
        key, sep, text = item.partition("=")
        parts = key.split(".")
        if not sep or len(parts) not in (2, 3) or parts[0] not in SECTIONS or not all(parts):
            raise InputError(f"--set {item!r}: use SECTION.NAME=VALUE with SECTION one of {', '.join(SECTIONS)}")
        try:
            value = json.loads(text)
        except json.JSONDecodeError:
            raise InputError(f"--set {item!r}: {text!r} is not a JSON value (strings need quotes: '\"face\"')") from None
        value = tuple(value) if isinstance(value, list) else value
        table = out.setdefault(parts[0], {})
        if len(parts) == 3:
            table = table.setdefault(parts[1], {})
        table[parts[-1]] = value
    return out


def controller_options(controller: str, overrides: dict[str, dict]) -> dict:
    """The registry options of ``controller`` (``mppi`` or ``adaptive``) for parsed ``overrides``.

    Raises:
        InputError: a section that does not apply to the controller.
    """
    own = {"mppi": ("weights", "critics", "pushing", "mppi", "corridor", "planner"),
           "adaptive": ("adaptive", "follower", "planner")}
    if controller not in own:
        raise InputError(f"tune-controller: controller {controller!r}: choose mppi or adaptive")
    wrong = sorted(set(overrides) - set(own[controller]))
    if wrong:
        raise InputError(f"--set {', '.join(wrong)}.*: not a setting of {controller} (its sections: "
                         f"{', '.join(own[controller])})")
    if controller == "adaptive":
        return {**overrides.get("adaptive", {}), **overrides.get("follower", {}),
                **({"planner": overrides["planner"]} if "planner" in overrides else {})}
    options = dict(overrides.get("pushing", {}))
    for table in ("weights", "critics", "mppi", "corridor", "planner"):
        if table in overrides:
            options[table] = overrides[table]
    return options


def tuning_suite(controller: str, overrides: dict[str, dict], seeds: range, goals=None, scene: str | None = None,
                 obj: str = "box", robot: str = "husky", limits: str | None = None,
                 arrival_radius: float = DEFAULT_ARRIVAL_RADIUS, model: str = "default") -> SuiteConfig:
    """The suite of a tuning run: the scene's protocol, goals and limits (:class:`SuiteConfig` with ``scene``) or
    free space's six thesis goals, the controller with ``overrides``, the MPPI planning with ``model``.

    Raises:
        InputError: development or evaluation seeds, no seeds, or a bad override or suite field.
    """
    refuse_for_tuning(seeds, "tune-controller")
    if len(seeds) == 0 or seeds.step != 1:
        raise InputError("tune-controller: give the seeds as a range A-B with B > A")
    return SuiteConfig(name="tune", goals=tuple(goals) if goals else None, seeds=len(seeds), first_seed=seeds.start,
                       objects=(obj,), controllers=(controller,), limits=limits, scene=scene, robot=robot,
                       arrival_radius=arrival_radius, model=model,
                       controller_options={controller: controller_options(controller, overrides)})


@dataclass(frozen=True)
class CaseResult:
    """One tuning episode: its goal and seed, and what the table shows."""

    goal: tuple[float, ...]
    seed: int
    success: bool
    accuracy: float
    time: float
    creep: float
    stop_reason: str
    yaw_error: float = 0.0


def case_result(record: dict) -> CaseResult:
    """A record's figures, with its creep time from the object's trajectory."""
    goal = tuple(record["goal"])
    path = np.asarray(record["trajectory"]["object"], dtype=float)
    distance = np.hypot(path[:, 0] - goal[0], path[:, 1] - goal[1])
    near = int(np.nonzero(distance < record["accuracy"] + CREEP_BAND)[0][0])  # the state index, 0 the start
    creep = max(0.0, record["time"] - CONTROL_PERIOD * (near + 1))  # pushing time after the step that got there
    return CaseResult(goal, int(record["seed"]), bool(record["success"]), float(record["accuracy"]),
                      float(record["time"]), round(creep, 3), str(record["stop_reason"]),
                      float(record.get("yaw_error", 0.0)))


def run_tuning(suite: SuiteConfig, workers: int = 2, on_case: Callable[[CaseResult], None] | None = None,
               records: list[dict] | None = None) -> list[CaseResult]:
    """Every episode of ``suite`` in ``workers`` spawned processes (one thread each, as suites run them), in suite
    order; ``on_case`` sees each as it finishes; ``records``, when given, receives every episode's record with its
    trajectory, in suite order (for a figure). Ctrl-C stops the workers at once."""
    from mobipush.core.parallel import parallel_map

    specs = episode_specs(suite)
    results: dict[EpisodeSpec, CaseResult] = {}
    kept: dict[EpisodeSpec, dict] = {}

    def done(task, episode_records) -> None:
        result = case_result(episode_records[0])
        results[task[1][0]] = result
        if records is not None:
            kept[task[1][0]] = episode_records[0]
        if on_case is not None:
            on_case(result)

    tasks = [(suite, [spec], "episode") for spec in specs]
    parallel_map(_tuning_worker_run, tasks, workers, on_result=done, initializer=worker_init, initargs=(suite,))
    if records is not None:
        records.extend(kept[spec] for spec in specs)
    return [results[spec] for spec in specs]


def stop_counts(results: list[CaseResult]) -> dict[str, int]:
    """How the episodes stopped: each stop reason and its count, the most frequent first."""
    counts: dict[str, int] = {}
    for r in results:
        counts[r.stop_reason] = counts.get(r.stop_reason, 0) + 1
    return dict(sorted(counts.items(), key=lambda item: (-item[1], item[0])))


def _tuning_worker_run(task: tuple[SuiteConfig, list[EpisodeSpec], str]) -> list[dict]:
    """:func:`~mobipush.experiments.execution.worker_run` with every episode's trajectory kept (for the creep)."""
    from mobipush.experiments.execution import WorkerState, run_one

    suite, chunk, _ = task
    return [run_one(suite, chunk[0], True, WorkerState.cache)]


def summarize(results: list[CaseResult]) -> dict:
    """Per goal (``"(x, y)"``) and over all: success rate, mean accuracy, time and creep (over every episode), and
    with pose goals the mean yaw error [deg]."""
    keys = summary_keys(results)
    out: dict = {}
    for goal in dict.fromkeys(r.goal for r in results):
        rows = [r for r in results if r.goal == goal]
        out[str(goal)] = {k: round(float(np.mean([getattr(r, k) for r in rows])), 3) for k in keys}
    out["all"] = {k: round(float(np.mean([getattr(r, k) for r in results])), 3) if results else math.nan
                  for k in keys}
    return out


def summary_keys(results: list[CaseResult]) -> tuple[str, ...]:
    """The figures :func:`summarize` gives: the yaw error too where a goal has a heading."""
    base = ("success", "accuracy", "time", "creep")
    return (*base, "yaw_error") if any(len(r.goal) == 3 for r in results) else base
