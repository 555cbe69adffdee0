"""Suite groups: one experiment made of several suites, e.g. ``obstacles`` (Table 5.3) runs the two clutter
scenes, each in its own folder, and reports them together.

Output folder layout: ``<out>/<member>/`` is each member suite's folder (:mod:`mobipush.experiments.runner`),
resumable on its own; ``<out>/episodes.csv``, ``summary.md``, ``summary.json``, ``trajectories.png`` and
``distributions.png`` cover all members. The members' goals must differ (the tables are keyed by goal).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Protocol

from mobipush.core.io import atomic_write_bytes
from mobipush.errors import InputError
from mobipush.experiments.execution import episode_specs
from mobipush.experiments.report import summarise, write_report
from mobipush.experiments.runner import load_records, report_suite, run_suite
from mobipush.experiments.suites import BUILTIN_SUITES, SuiteConfig
from mobipush.viz.experiments import plot_suite_distributions, plot_suite_trajectories, scene_background


@dataclass(frozen=True)
class ThesisRow:
    """One row of a thesis table: success rate, accuracy [m], time [s], path lengths [m] (means)."""

    success: float
    accuracy: float
    time: float
    path_object: float
    path_robot: float


THESIS_TABLE_5_3: dict[tuple[tuple[float, float], str], ThesisRow] = {
    ((7.5, 3.5), "mppi"): ThesisRow(1.0, 0.16, 22.7, 8.79, 9.15),
    ((7.5, 3.5), "adaptive"): ThesisRow(1.0, 0.21, 34.7, 9.10, 9.48),
    ((5.5, 0.0), "mppi"): ThesisRow(0.67, 0.18, 26.2, 7.85, 8.83),
    ((5.5, 0.0), "adaptive"): ThesisRow(0.67, 0.37, 52.7, 8.87, 10.09),
}
"""Table 5.3 of the thesis (30 runs per goal; ``adaptive`` is Krivic et al.)."""


@dataclass(frozen=True)
class SuiteGroup:
    """Several suites run and reported as one experiment.

    Args:
        name: the group's name (default output folder ``results/<name>``).
        members: the suites; their goals must not overlap.
        thesis: the thesis's table for these goals, printed beside ours.
    """

    name: str
    members: tuple[SuiteConfig, ...]
    thesis: dict[tuple[tuple[float, float], str], ThesisRow] | None = None

    def __post_init__(self) -> None:
        if not self.members:
            raise InputError(f"suite group {self.name!r} has no member suites")
        seen: dict[tuple[float, float], str] = {}
        for member in self.members:
            for goal in member.goals:
                if goal in seen:
                    raise InputError(f"suite group {self.name!r}: goal {goal} is in both {seen[goal]!r} and "
                                     f"{member.name!r}; the group's tables are keyed by goal")
                seen[goal] = member.name

    def with_overrides(self, seeds: int | None = None, goals=None, controllers=None,
                       first_seed: int | None = None) -> SuiteGroup:
        """Every member with the CLI's ``--seeds``, ``--controllers`` and ``--block`` (``--goals`` belongs to one
        scene)."""
        if goals is not None:
            raise InputError(f"--goals does not apply to the suite group {self.name!r}: its scenes fix the goals")
        return replace(self, members=tuple(m.with_overrides(seeds=seeds, controllers=controllers, first_seed=first_seed)
                                           for m in self.members))


BUILTIN_GROUPS: dict[str, SuiteGroup] = {
    "obstacles": SuiteGroup("obstacles", (BUILTIN_SUITES["clutter-turn"], BUILTIN_SUITES["clutter-detour"]),
                            THESIS_TABLE_5_3),
}
"""``obstacles``: Table 5.3 (MPPI and the corridor Krivic et al. in both clutter scenes, 30 seeds each)."""


class Members(Protocol):
    """Anything made of member suites run one after the other (a :class:`SuiteGroup`, a fault sweep)."""

    @property
    def members(self) -> tuple[SuiteConfig, ...]: ...


def run_group(group: Members, out: str | Path, workers: int = 1,
              progress: Callable[[int, int, str], None] | None = None, **options) -> list[dict]:
    """Run every member into ``out/<member>`` (resumably, as :func:`run_suite`, which takes the ``options``:
    batch, precision, backend, address); return all records."""
    out = Path(out)
    members = group.members
    sizes = [len(episode_specs(m)) for m in members]
    records: list[dict] = []
    for i, member in enumerate(members):
        def member_progress(done: int, _total: int, key: str, offset: int = sum(sizes[:i]),
                            name: str = member.name) -> None:
            if progress is not None:
                progress(offset + done, sum(sizes), f"{name}: {key}" if key else name)

        records += run_suite(member, out / member.name, workers=workers, progress=member_progress, **options)
    return records


def report_group(group: SuiteGroup, out: str | Path, figures: bool = True) -> dict:
    """Each member's report in its folder, and the group's over all of them in ``out``."""
    out = Path(out)
    records: list[dict] = []
    complete = True
    for member in group.members:
        summary = report_suite(member, out / member.name, figures=figures)
        complete &= summary["complete"]
        records += load_records(out / member.name, episode_specs(member))
    summary = write_report(group.name, records, out)
    if group.thesis:
        text = (out / "summary.md").read_text()
        atomic_write_bytes(out / "summary.md", (thesis_comparison(records, group) + "\n" + text).encode())
    if figures:
        backgrounds = {m.scene: scene_background(m.scene) for m in group.members if m.scene is not None}

        def background(ax, record: dict):
            draw = backgrounds.get(record.get("scene"))
            return draw(ax, record) if draw is not None else ()

        if any("trajectory" in r for r in records):
            plot_suite_trajectories(records, out / "trajectories.png", background=background)
        plot_suite_distributions(records, out / "distributions.png")
    summary["complete"] = complete
    return summary


def thesis_comparison(records: list[dict], group: SuiteGroup) -> str:
    """Our table beside the thesis's, per goal and controller (Markdown)."""
    scene_of = {g: m.scene or m.name for m in group.members for g in m.goals}
    lines = [f"# Suite group `{group.name}` beside the thesis", "",
             "Ours: success over all episodes (and @0.2 m, @0.1 m); accuracy, time and path lengths mean over the "
             "successful ones. Thesis in brackets.", "",
             "| Scene | Goal | Controller | Episodes | Success | @0.2 m | @0.1 m | Accuracy [m] | Time [s] "
             "| Path O [m] | Path R [m] |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    order = {"mppi": 0, "adaptive": 1}
    for s in sorted(summarise(records), key=lambda s: (list(scene_of).index(s.goal) if s.goal in scene_of else 99,
                                                      order.get(s.controller, 9))):
        t = (group.thesis or {}).get((s.goal, s.controller))

        def cell(ours: float, theirs: float | None, digits: int) -> str:
            text = "-" if ours != ours else f"{ours:.{digits}f}"
            return text + (f" ({theirs:.{digits}f})" if theirs is not None else "")

        lines.append(f"| {scene_of.get(s.goal, '')} | ({s.goal[0]:g}, {s.goal[1]:g}) | {s.controller} | {s.episodes} "
                     f"| {cell(s.success, t and t.success, 2)} | {s.success_at_0_2:.2f} | {s.success_at_0_1:.2f} "
                     f"| {cell(s.mean['accuracy'], t and t.accuracy, 3)} | {cell(s.mean['time'], t and t.time, 1)} "
                     f"| {cell(s.mean['path_length_object'], t and t.path_object, 2)} "
                     f"| {cell(s.mean['path_length_robot'], t and t.path_robot, 2)} |")
    return "\n".join(lines) + "\n"
