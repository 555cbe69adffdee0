"""The ``faults`` experiment: every fault of :mod:`mobipush.faults` at three severities, with the clean run on the
same seeds, for every controller; degradation curves (success and accuracy against severity).

Output folder layout: ``<out>/<condition>/`` is one suite folder per condition (:mod:`mobipush.experiments.runner`,
resumable on its own), ``clean`` among them; ``<out>/summary.md``, ``summary.json``, ``degradation.csv`` and
``degradation.png`` cover them all. Every condition runs the same goals and seeds, so each faulty episode has
a clean twin, and the tables give paired differences against it.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from mobipush.core.io import atomic_write_bytes
from mobipush.errors import InputError
from mobipush.experiments.execution import episode_specs
from mobipush.experiments.groups import run_group
from mobipush.experiments.provenance import common_provenance
from mobipush.experiments.report import paired_bootstrap_ci
from mobipush.experiments.runner import load_records
from mobipush.experiments.suites import SuiteConfig
from mobipush.faults import FaultConfig
from mobipush.viz.experiments import plot_degradation

SEVERITIES = ("mild", "moderate", "severe")


@dataclass(frozen=True)
class FaultFamily:
    """One fault swept over :data:`SEVERITIES`: its key, a name for the curve, and a value per severity."""

    name: str
    key: str
    values: tuple
    labels: tuple[str, str, str]

    def condition(self, severity: str) -> FaultConfig:
        return FaultConfig.from_mapping({self.key: self.values[SEVERITIES.index(severity)]})

    def value_label(self, severity: str) -> str:
        """The value at ``severity``, readable (``5 mm, 1 deg``)."""
        return self.labels[SEVERITIES.index(severity)]


FAULT_FAMILIES: tuple[FaultFamily, ...] = (
    FaultFamily("pose noise", "pose_noise", ((0.002, 0.5), (0.005, 1.0), (0.01, 2.0)),
                ("2 mm, 0.5 deg", "5 mm, 1 deg", "10 mm, 2 deg")),
    FaultFamily("dropout", "dropout", ((0.05, 0.2), (0.1, 0.3), (0.2, 0.6)), ("5 %, 0.2 s", "10 %, 0.3 s", "20 %, 0.6 s")),
    FaultFamily("latency", "latency", (0.05, 0.1, 0.2), ("50 ms", "100 ms", "200 ms")),
    FaultFamily("slippery patch", "friction_patch", (0.85, 0.7, 0.4), ("x0.85", "x0.7", "x0.4")),
    FaultFamily("sticky patch", "friction_patch", (1.15, 1.3, 1.6), ("x1.15", "x1.3", "x1.6")),
    FaultFamily("lighter object", "mass", (0.75, 0.5, 0.25), ("x0.75", "x0.5", "x0.25")),
    FaultFamily("heavier object", "mass", (1.25, 1.5, 2.0), ("x1.25", "x1.5", "x2")),
    FaultFamily("shove", "shove", (1.0, 2.0, 4.0), ("1 N s", "2 N s", "4 N s")),
)
"""The sweep. Moderate is the issue's target severity: 5 mm / 1 deg noise, 10 % dropouts in bursts up to 0.3 s,
100 ms latency, a +-30 % friction patch, +-50 % mass; a 2 N s shove moves the 4 kg box at 0.5 m/s."""


@dataclass(frozen=True)
class FaultSweep:
    """The clean suite and one suite per (fault family, severity), on the same goals and seeds.

    Args:
        name: the experiment's name (default output folder ``results/<name>``).
        base: the clean suite: goals, seeds, objects, controllers, limits.
        families: the faults swept.
    """

    name: str
    base: SuiteConfig
    families: tuple[FaultFamily, ...] = FAULT_FAMILIES

    def __post_init__(self) -> None:
        if self.base.faults:
            raise InputError(f"fault sweep {self.name!r}: its base suite must be clean (it has faults {self.base.faults})")
        names = [f.name for f in self.families]
        if len(set(names)) != len(names):
            raise InputError(f"fault sweep {self.name!r}: family names repeat: {names}")

    @property
    def severities(self) -> tuple[str, ...]:
        """The severities each family is swept over (:data:`SEVERITIES`), mildest first."""
        return SEVERITIES

    @property
    def members(self) -> tuple[SuiteConfig, ...]:
        """The clean suite first, then each family at each severity."""
        out = [replace(self.base, name="clean")]
        for family in self.families:
            for severity in SEVERITIES:
                out.append(replace(self.base, name=condition_name(family, severity),
                                   faults=family.condition(severity).to_dict()))
        return tuple(out)

    def with_overrides(self, seeds: int | None = None, goals=None, controllers=None,
                       first_seed: int | None = None) -> FaultSweep:
        return replace(self, base=self.base.with_overrides(seeds=seeds, goals=goals, controllers=controllers,
                                                                 first_seed=first_seed))


def condition_name(family: FaultFamily, severity: str) -> str:
    """The folder of a condition, e.g. ``latency-moderate``."""
    return f"{family.name.replace(' ', '-')}-{severity}"


BUILTIN_SWEEPS: dict[str, FaultSweep] = {
    "faults": FaultSweep("faults", SuiteConfig(name="faults", goals=((3.0, 0.0), (4.0, 2.0), (3.0, -1.5)), seeds=20)),
}
"""``faults``: every fault at three severities, MPPI and both baselines, 20 seeds x 3 goals (issue 17)."""


def run_sweep(sweep: FaultSweep, out: str | Path, workers: int = 1,
              progress: Callable[[int, int, str], None] | None = None, **options) -> list[dict]:
    """Run every condition into ``out/<condition>`` (resumably, as :func:`run_suite`, which takes the
    ``options``); return all records. The sweep's members run as a suite group's do."""
    return run_group(sweep, out, workers, progress, **options)


@dataclass
class ConditionRow:
    """One (condition, controller) of the degradation table."""

    family: str
    severity: str
    value: str
    controller: str
    episodes: int
    success: float
    success_at_0_2: float
    accuracy: float
    accuracy_std: float
    time: float
    paired_accuracy_change: float
    paired_low: float
    paired_high: float
    paired_pairs: int


def _rate(records: list[dict], key: str) -> float:
    return float(np.mean([bool(r[key]) for r in records])) if records else math.nan


def _mean(values: list[float]) -> tuple[float, float]:
    return (float(np.mean(values)), float(np.std(values))) if values else (math.nan, math.nan)


def _key(record: dict) -> tuple:
    return record["object"], tuple(record["goal"]), record["controller"], record["seed"]


def condition_rows(sweep: FaultSweep, out: Path) -> list[ConditionRow]:
    """The table: per condition (clean first) and controller, success over all episodes, accuracy and time over
    the successful ones, and the paired accuracy change against the clean twin (seeds where both succeeded)."""
    members = {m.name: m for m in sweep.members}
    loaded = {name: load_records(out / name, episode_specs(m)) for name, m in members.items()}
    clean = {_key(r): r for r in loaded["clean"]}
    rows = []
    conditions = [("clean", "clean", "none", "clean")] + [
        (f.name, s, f.value_label(s), condition_name(f, s)) for f in sweep.families for s in SEVERITIES]
    for family, severity, value, folder in conditions:
        for controller in sweep.base.controllers:
            rs = [r for r in loaded[folder] if r["controller"] == controller]
            if not rs:
                continue
            ok = [r for r in rs if r["success"]]
            accuracy, accuracy_std = _mean([r["accuracy"] for r in ok])
            time, _ = _mean([r["time"] for r in ok])
            pairs = [(r["accuracy"], clean[_key(r)]["accuracy"]) for r in ok
                     if _key(r) in clean and clean[_key(r)]["success"]]
            if folder != "clean" and len(pairs) >= 2:
                faulty, base = np.array(pairs).T
                change = float(np.mean(faulty - base))
                low, high = paired_bootstrap_ci(faulty - base)
            else:
                change = low = high = math.nan
            rows.append(ConditionRow(family, severity, value, controller, len(rs), _rate(rs, "success"),
                                     _rate(rs, "success_at_0_2"), accuracy, accuracy_std, time, change, low, high,
                                     len(pairs)))
    return rows


def report_sweep(sweep: FaultSweep, out: str | Path, figures: bool = True) -> dict:
    """Write ``summary.md``, ``summary.json``, ``degradation.csv`` (and ``degradation.png``) for the finished
    episodes in ``out``."""
    out = Path(out)
    rows = condition_rows(sweep, out)
    if not rows:
        raise InputError(f"{out} holds no finished episodes of the fault sweep {sweep.name!r}")
    total = sum(len(episode_specs(m)) for m in sweep.members)
    done = sum(len(load_records(out / m.name, episode_specs(m))) for m in sweep.members)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(ConditionRow.__dataclass_fields__), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (round(v, 4) if isinstance(v, float) else v) for k, v in row.__dict__.items()})
    atomic_write_bytes(out / "degradation.csv", buffer.getvalue().encode())
    atomic_write_bytes(out / "summary.md", degradation_markdown(sweep, rows, done, total).encode())
    records = [r for m in sweep.members for r in load_records(out / m.name, episode_specs(m))]
    summary = {"sweep": sweep.name, "episodes": done, "complete": done == total,
               "suite": sweep.base.to_dict(), "rows": [row.__dict__ for row in rows],
               "provenance": common_provenance(records, str(out))}
    atomic_write_bytes(out / "summary.json", json.dumps(summary, indent=2, default=float).encode())
    if figures:
        plot_degradation(rows, sweep, out / "degradation.png")
    return summary


def degradation_markdown(sweep: FaultSweep, rows: list[ConditionRow], done: int, total: int) -> str:
    """The degradation table (Markdown)."""
    base = sweep.base
    goals = ", ".join(f"({x:g}, {y:g})" for x, y in base.goals)
    lines = [f"# Fault sweep `{sweep.name}`", "",
             f"{len(base.seed_list)} seeds from {base.first_seed} x goals {goals}"
             f" per condition and controller; limits {base.limits}; {done} of {total} episodes. Success over all "
             "episodes; accuracy and time over the successful ones; the accuracy change is paired with the clean "
             "run of the same seed (both successful), mean and bootstrap 95 % interval.", "",
             "| Fault | Severity | Value | Controller | Episodes | Success | @0.2 m | Accuracy [m] | Time [s] "
             "| Change vs clean [m] |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        change = ("-" if r.paired_accuracy_change != r.paired_accuracy_change else
                  f"{r.paired_accuracy_change:+.3f} [{r.paired_low:+.3f}, {r.paired_high:+.3f}]")
        accuracy = "-" if r.accuracy != r.accuracy else f"{r.accuracy:.3f} +- {r.accuracy_std:.3f}"
        time = "-" if r.time != r.time else f"{r.time:.1f}"
        lines.append(f"| {r.family} | {r.severity} | {r.value} | {r.controller} | {r.episodes} | {r.success:.2f} "
                     f"| {r.success_at_0_2:.2f} | {accuracy} | {time} | {change} |")
    return "\n".join(lines) + "\n"
