"""One suite, several robots: a suite file with ``robots = ["husky", "husky-flat", "jackal"]`` runs the suite once per
robot, each in its own folder ``<out>/<robot>/`` (a suite of its own: resumable, with its records, summary and
figures, the MPPI on that robot's own model), and reports the robots side by side.

Output folder layout: ``<out>/<robot>/`` per robot (:mod:`mobipush.experiments.runner`); ``<out>/summary.md`` and
``summary.json`` (per robot and controller: success, accuracy, time over all goals, and per goal), and
``trajectories.png`` (each robot's first-seed pushes to every goal, one panel per robot and controller).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from mobipush.core.io import atomic_write_bytes
from mobipush.errors import InputError
from mobipush.experiments.execution import episode_specs, file_safe
from mobipush.experiments.provenance import common_provenance
from mobipush.experiments.report import summarise
from mobipush.experiments.runner import load_records, report_suite
from mobipush.experiments.suites import BUILTIN_SUITES, SuiteConfig, load_suite, read_suite_file, suite_from_fields
from mobipush.spec.robots import parse_robot_spec
from mobipush.viz.experiments import plot_robot_trajectories


def robot_folder(robot: str) -> str:
    """A file-name-safe folder name for a robot spec (``jackal``; ``robot-length=0.8-...`` for a custom one)."""
    return file_safe(robot).strip("-")


@dataclass(frozen=True)
class RobotGroup:
    """A suite run with each of several robots.

    Args:
        name: the group's name (default output folder ``results/<name>``).
        members: one suite per robot, the same in everything but the robot (and its name, the robot's folder).
    """

    name: str
    members: tuple[SuiteConfig, ...]

    def __post_init__(self) -> None:
        if not self.members:
            raise InputError(f"robot group {self.name!r}: robots must not be empty")
        robots = [m.robot for m in self.members]
        if len(set(robots)) < len(robots):
            raise InputError(f"robot group {self.name!r}: robots {robots} name one robot twice")

    @classmethod
    def of(cls, suite: SuiteConfig, robots) -> RobotGroup:
        """``suite`` once per robot spec in ``robots`` (each checked: a bad spec names its field)."""
        robots = [str(r) for r in robots] if isinstance(robots, list | tuple) else None
        if not robots:
            raise InputError(f"suite {suite.name!r}: robots must be a non-empty list of robot specs")
        for robot in robots:
            parse_robot_spec(robot)
        return cls(suite.name, tuple(replace(suite, robot=r, name=robot_folder(r)) for r in robots))

    def with_overrides(self, seeds: int | None = None, goals=None, controllers=None,
                       first_seed: int | None = None) -> RobotGroup:
        """Every robot's suite with the CLI's ``--seeds``, ``--goals`` and ``--controllers``."""
        return replace(self, members=tuple(m.with_overrides(seeds=seeds, goals=goals, controllers=controllers,
                                                             first_seed=first_seed)
                                           for m in self.members))


def load_suite_or_robots(name_or_path: str | Path) -> SuiteConfig | RobotGroup:
    """A built-in suite, or a suite file; one with ``robots = [...]`` is a :class:`RobotGroup` (``robot`` and
    ``robots`` exclude each other)."""
    if str(name_or_path) in BUILTIN_SUITES:
        return load_suite(name_or_path)
    data = read_suite_file(name_or_path)
    if "robots" not in data:
        return suite_from_fields(data, name_or_path)
    robots = data.pop("robots")
    if "robot" in data:
        raise InputError(f"suite file {name_or_path}: give robot or robots, not both")
    return RobotGroup.of(suite_from_fields(data, name_or_path), robots)


def _row(robot: str, s) -> dict:
    return {"robot": robot, "controller": s.controller, "object": s.object,
            "goal": None if s.goal is None else list(s.goal), "episodes": s.episodes, "success": s.success,
            "accuracy": s.mean["accuracy"], "time": s.mean["time"]}


def robot_rows(records_by_robot: dict[str, list[dict]]) -> list[dict]:
    """Per robot and controller: success over all episodes, accuracy and time over the successful ones, pooled over
    the goals (``goal`` None) and per goal."""
    rows = []
    for robot, records in records_by_robot.items():
        for controller in dict.fromkeys(r["controller"] for r in records):
            mine = [r for r in records if r["controller"] == controller]
            ok = [r for r in mine if r["success"]]
            rows.append({"robot": robot, "controller": controller, "object": mine[0]["object"], "goal": None,
                         "episodes": len(mine), "success": float(np.mean([r["success"] for r in mine])),
                         "accuracy": float(np.mean([r["accuracy"] for r in ok])) if ok else float("nan"),
                         "time": float(np.mean([r["time"] for r in ok])) if ok else float("nan")})
        rows += [_row(robot, s) for s in summarise(records)]
    return rows


def robots_table(rows: list[dict]) -> str:
    """The robots side by side (Markdown): pooled rows first, then per goal."""
    def fmt(value: float, digits: int) -> str:
        return "-" if value != value else f"{value:.{digits}f}"

    lines = ["| Robot | Controller | Goal | Episodes | Success | Accuracy [m] | Time [s] |",
             "|---|---|---|---|---|---|---|"]
    for row in sorted(rows, key=lambda r: (r["goal"] is not None, r["goal"] or [], r["robot"], r["controller"])):
        goal = "all" if row["goal"] is None else f"({row['goal'][0]:g}, {row['goal'][1]:g})"
        lines.append(f"| {row['robot']} | {row['controller']} | {goal} | {row['episodes']} | {row['success']:.2f} "
                     f"| {fmt(row['accuracy'], 3)} | {fmt(row['time'], 1)} |")
    return "\n".join(lines) + "\n"


def pooled_table(summary: dict) -> str:
    """The pooled rows of a robots summary (``summary.json`` of :func:`report_robot_group`) as Markdown: the
    README's robots table is this, made from the committed records."""
    return robots_table([row for row in summary["rows"] if row["goal"] is None])


def report_robot_group(group: RobotGroup, out: str | Path, figures: bool = True) -> dict:
    """Each robot's report in its folder, and the robots side by side in ``out``."""
    out = Path(out)
    records_by_robot: dict[str, list[dict]] = {}
    complete = True
    for member in group.members:
        summary = report_suite(member, out / member.name, figures=figures)
        complete &= summary["complete"]
        records_by_robot[member.robot] = load_records(out / member.name, episode_specs(member))
    rows = robot_rows({robot: records for robot, records in records_by_robot.items() if records})
    text = (f"# Robots `{group.name}`\n\nEach robot with its own limits and, for the MPPI, its own model; success over "
            "all episodes, accuracy and time over the successful ones. Per robot: its folder.\n\n" + robots_table(rows))
    atomic_write_bytes(out / "summary.md", text.encode())
    every = [r for records in records_by_robot.values() for r in records]
    summary = {"name": group.name, "robots": [m.robot for m in group.members], "rows": rows, "complete": complete,
               "provenance": common_provenance(every, str(out))}
    atomic_write_bytes(out / "summary.json", (json.dumps(summary, indent=2) + "\n").encode())
    if figures and any("trajectory" in r for records in records_by_robot.values() for r in records):
        plot_robot_trajectories(records_by_robot, out / "trajectories.png")
    return summary
