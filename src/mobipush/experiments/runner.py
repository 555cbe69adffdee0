"""Run a suite: every (object, goal, controller, seed) episode in parallel worker processes, resumably.

Output folder layout:

- ``suite.json``: the suite that was run (a rerun with other physics settings is refused);
- ``episodes/<key>.json``: one file per finished episode, written atomically; a rerun skips these, so an
  interrupted run loses at most the episodes in flight. Each keeps the controller's settings
  (:meth:`mobipush.registry.ControllerRegistry.settings`): a rerun after a change of controller
  defaults is refused until those episodes are deleted. Each also keeps its provenance (the commit, the
  library versions and torch's thread count: :mod:`mobipush.experiments.provenance`), and a rerun from another
  checkout is refused in the same way. The first seed's episodes also keep their trajectories, for the figures;
- ``episodes.csv``, ``summary.md``, ``summary.json`` and the figures: written from the episode files by
  :func:`mobipush.experiments.report.write_report`.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import torch

from mobipush.control.batched import PRECISIONS
from mobipush.core.episode import DEFAULT_ARRIVAL_RADIUS
from mobipush.core.io import atomic_write_bytes, remove_temporary_files
from mobipush.core.parallel import parallel_map
from mobipush.errors import InputError
from mobipush.experiments.execution import (
    RUNNER_THREADS,
    ControllerCache,
    EpisodeSpec,
    batch_specs,
    episode_specs,
    run_chunk,
    worker_init,
    worker_run,
)
from mobipush.experiments.provenance import common_provenance, current_provenance, provenance_clash
from mobipush.experiments.ray_backend import ray_map
from mobipush.experiments.report import write_report
from mobipush.experiments.suites import SuiteConfig
from mobipush.viz.experiments import plot_suite_distributions, plot_suite_trajectories, scene_background

BACKENDS = ("local", "ray")
"""Where a suite's episodes run (:func:`run_suite`)."""

EPISODE_DIR = "episodes"
SUITE_FILE = "suite.json"
_PHYSICS_FIELDS = ("first_seed", "limits", "pose_noise", "model", "samples", "scene", "faults",
                   "controller_options", "stop", "robot", "arrival_radius")
"""Suite fields that change an episode's outcome: a resumed run must agree on them."""


def check_output(suite: SuiteConfig, out: str | Path) -> None:
    """Refuse an output folder that holds another suite's results (or a corrupt suite.json), before anything is
    run or written."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"output folder {out} is a file")
    file = out / SUITE_FILE
    if file.is_file():
        try:
            previous = json.loads(file.read_text())
        except json.JSONDecodeError as exc:
            raise InputError(f"{file} is not valid JSON: {exc}") from None
        # suites from before robot specs ran the Husky, those from before the setting arrived at 0.09 m
        before = {"robot": "husky", "arrival_radius": DEFAULT_ARRIVAL_RADIUS, **previous}
        clash = {k: (before.get(k), getattr(suite, k)) for k in _PHYSICS_FIELDS if before.get(k) != getattr(suite, k)}
        if clash:
            raise InputError(f"{out} holds results of a suite with other settings {clash}; use another --out")


def _check_suite_file(suite: SuiteConfig, out: Path) -> None:
    check_output(suite, out)
    atomic_write_bytes(out / SUITE_FILE, json.dumps(suite.to_dict(), indent=2).encode())


def expected_provenance() -> dict:
    """The provenance this checkout's runner writes (with :data:`RUNNER_THREADS`)."""
    return current_provenance() | {"torch_threads": RUNNER_THREADS}


def _check_provenance(out: Path, finished: list[EpisodeSpec]) -> None:
    """Refuse to resume from episodes of another provenance (another commit, a dirty tree, other library versions
    or thread count), or without one: their table would mix the two."""
    records = load_records(out, finished)
    if not records:
        return
    where = str(out / EPISODE_DIR)
    found = common_provenance(records, where)
    expected = expected_provenance()
    if found is None:
        raise InputError(f"{where} holds {len(records)} episode(s) without provenance (from before it was kept); "
                         f"delete them to rerun them, or use another --out")
    clash = provenance_clash(found, expected)
    if clash:
        detail = ", ".join(f"{n} {found.get(n)!r} now {expected.get(n)!r}" for n in clash[:3])
        raise InputError(f"{where} holds episodes of another provenance ({detail}); resume from that checkout, "
                         f"delete them to rerun them, or use another --out")


def check_pose_goals(suite: SuiteConfig) -> None:
    """InputError when ``suite`` has pose goals and a controller that does not take a heading (its registry entry's
    ``takes_heading``): it would be scored on a pose it never aimed for; its tables say not applicable instead."""
    if not any(len(goal) == 3 for goal in suite.goals):
        return
    from mobipush.registry import default_registry

    registry = default_registry()
    unfit = [name for name in suite.controllers if not registry.entry(name).takes_heading]
    if unfit:
        raise InputError(f"suite {suite.name!r} has goals with a heading, which {', '.join(unfit)} does not take "
                         f"(not applicable: run it on the point goals, or leave it out with --controllers)")


def _check_controller_settings(suite: SuiteConfig, out: Path, finished: list[EpisodeSpec]) -> None:
    """Refuse to resume from episodes that were run with other controller settings than the current ones.

    Records written before settings were kept (no ``settings`` field) are accepted as they are, and so is a
    setting added since that a record lacks while its current value is the controller's default (a new setting's
    default keeps the earlier behaviour).
    """
    cache = ControllerCache(suite)
    defaults = ControllerCache(replace(suite, controller_options=None))
    stale = []
    for spec, record in zip(finished, load_records(out, finished), strict=True):
        if "settings" not in record:
            continue
        current = cache.settings(spec.controller, spec.obj)
        if record["settings"] != current:
            default = defaults.settings(spec.controller, spec.obj)
            fields = [f for f in _differing_fields(record["settings"], current)
                      if not (_lookup(record["settings"], f) is _MISSING
                              and _lookup(current, f) == _lookup(default, f))]
            if fields:
                stale.append((spec, fields))
    if stale:
        spec, fields = stale[0]
        raise InputError(
            f"{len(stale)} episode(s) in {out / EPISODE_DIR} were run with other controller settings than "
            f"now (first: {spec.key}.json, differing in {', '.join(fields[:4])}); delete them to rerun them, "
            f"or use another --out")


_MISSING = object()


def _lookup(settings: dict, dotted: str):
    """The value at a dotted field name of nested settings, or ``_MISSING``."""
    value = settings
    for part in dotted.split("."):
        if not isinstance(value, dict) or part not in value:
            return _MISSING
        value = value[part]
    return value


def _differing_fields(old: dict, new: dict, prefix: str = "") -> list[str]:
    """Dotted names of the fields where two nested settings dicts differ."""
    fields = []
    for name in sorted(set(old) | set(new)):
        a, b = old.get(name), new.get(name)
        if isinstance(a, dict) and isinstance(b, dict):
            fields += _differing_fields(a, b, f"{prefix}{name}.")
        elif a != b:
            fields.append(f"{prefix}{name}")
    return fields


def load_records(out: Path, specs: list[EpisodeSpec] | None = None) -> list[dict]:
    """The finished episode records in ``out`` (only those of ``specs`` when given), in spec order.

    Raises:
        InputError: an episode file is not valid JSON (it names the file; delete it to rerun the episode).
    """
    folder = out / EPISODE_DIR
    files = [folder / f"{s.key}.json" for s in specs] if specs is not None else sorted(folder.glob("*.json"))
    records = []
    for file in files:
        if not file.is_file():
            continue
        try:
            records.append(json.loads(file.read_text()))
        except json.JSONDecodeError as exc:
            raise InputError(f"episode file {file} is corrupt ({exc}); delete it to rerun that episode") from None
    return records


def run_suite(suite: SuiteConfig, out: str | Path, workers: int = 1,
              progress: Callable[[int, int, str], None] | None = None, batch: int = 1,
              precision: str = "episode", backend: str = "local", address: str | None = None,
              device: str = "cpu") -> list[dict]:
    """Run every episode of ``suite`` that ``out`` does not hold yet; return all its records.

    Args:
        suite: what to run.
        out: the output folder (see the module docstring).
        workers: worker processes (1 runs in this process).
        progress: called as ``progress(done, total, last_key)`` after each episode.
        batch: run up to this many episodes of a batchable controller (the pushing MPPI) in lockstep, planning
            them with one rollout (:mod:`mobipush.experiments.batched`); 1 runs every episode alone.
        precision: the batched rollout's precision (:class:`~mobipush.control.batched.BatchedPlanner`):
            ``episode`` keeps every record equal to the unbatched one; ``batch`` is faster and marks its records.
        backend: ``local`` (worker processes on this machine) or ``ray`` (Ray workers, on a cluster at
            ``address`` or a local Ray instance).
        device: the controllers' torch device (``cuda`` plans on a GPU; the worlds stay on the CPU).

    An interrupt (Ctrl-C) stops the pool; every finished episode is already on disk.
    """
    out = Path(out)
    (out / EPISODE_DIR).mkdir(parents=True, exist_ok=True)
    _check_suite_file(suite, out)
    check_pose_goals(suite)
    specs = episode_specs(suite)
    todo = [s for s in specs if not (out / EPISODE_DIR / f"{s.key}.json").is_file()]
    pending = set(todo)
    _check_controller_settings(suite, out, [s for s in specs if s not in pending])
    _check_provenance(out, [s for s in specs if s not in pending])
    done = len(specs) - len(todo)
    if progress is not None:
        progress(done, len(specs), "")

    if batch < 1:
        raise InputError(f"batch={batch} must be >= 1")
    if precision not in PRECISIONS:
        raise InputError(f"precision={precision!r}: choose one of {', '.join(PRECISIONS)}")
    if backend not in BACKENDS:
        raise InputError(f"backend={backend!r}: choose one of {', '.join(BACKENDS)}")

    def save(chunk: list[EpisodeSpec], records: list[dict]) -> None:
        nonlocal done
        for spec, record in zip(chunk, records, strict=True):
            atomic_write_bytes(out / EPISODE_DIR / f"{spec.key}.json", json.dumps(record).encode())
            done += 1
            if progress is not None:
                progress(done, len(specs), spec.key)

    try:
        chunks = batch_specs(suite, todo, batch, ControllerCache(suite, device=device)) if todo else []
        if backend == "ray":
            ray_map(suite, chunks, precision, workers, save, address=address, device=device)
        elif workers <= 1:
            previous_threads = torch.get_num_threads()
            torch.set_num_threads(RUNNER_THREADS)  # as in a worker: episodes do not depend on the thread count
            cache = ControllerCache(suite, device=device)
            try:
                for chunk in chunks:
                    save(chunk, run_chunk(suite, chunk, precision, cache))
            finally:
                torch.set_num_threads(previous_threads)
        else:
            parallel_map(worker_run, [(suite, chunk, precision) for chunk in chunks], workers,
                         lambda task, records: save(task[1], records), initializer=worker_init,
                         initargs=(suite, device))
    finally:  # also on Ctrl-C: every finished episode is on disk, no temporary file left
        remove_temporary_files(out / EPISODE_DIR)
    return load_records(out, specs)


def report_suite(suite: SuiteConfig, out: str | Path, figures: bool = True) -> dict:
    """Write the CSV, Markdown and JSON summaries (and the figures) of the finished episodes in ``out``."""
    out = Path(out)
    records = load_records(out, episode_specs(suite))
    if not records:
        raise InputError(f"{out} holds no finished episodes of suite {suite.name!r}")
    summary = write_report(suite.name, records, out)
    if figures:
        if any("trajectory" in r for r in records):
            background = scene_background(suite.scene) if suite.scene is not None else None
            plot_suite_trajectories(records, out / "trajectories.png", background=background)
        plot_suite_distributions(records, out / "distributions.png")
    summary["complete"] = len(records) == len(episode_specs(suite))
    return summary
