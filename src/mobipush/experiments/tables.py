"""Result tables generated from the committed records, so no figure in the README or a tutorial is typed by hand.

A document marks a generated table with two comments::

    <!-- table:evaluation -->
    | ... the table, rewritten by ``mobipush tables`` ... |
    <!-- /table:evaluation -->

:data:`TABLES` names each table and its rows; every row is one controller in one result folder (optionally one
object), and every cell is computed from that folder's episode records (``episodes/*.json``) by the conventions of
:mod:`mobipush.experiments.report`: success over all episodes; accuracy, time and path lengths means over the
successful ones; the baseline's paired accuracy difference from the MPPI (bootstrap 95 % CI over the seeds both
succeeded on). ``mobipush tables`` rewrites the marked tables of the README and the docs; ``mobipush tables
--check`` (and ``tests/test_tables.py``) fails when one differs from its records.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mobipush.errors import InputError
from mobipush.experiments.groups import THESIS_TABLE_5_3, ThesisRow
from mobipush.experiments.report import REFERENCE, paired_bootstrap_ci
from mobipush.experiments.runner import load_records

THESIS_TABLE_5_6: dict[tuple[float, float], ThesisRow] = {
    (5.5, 0.0): ThesisRow(0.55, 0.35, 16.1, 5.79, 5.89),
    (5.5, 2.0): ThesisRow(0.45, 0.67, 19.7, 6.24, 6.43),
}
"""Table 5.6 of the thesis: the real robot in the lab with its obstacle (11 runs per goal, the MPPI)."""


THESIS_TABLE_5_2: dict[tuple[tuple[float, float], str], tuple[float, float, float]] = {
    ((3.0, 0.0), "mppi"): (1.0, 0.11, 8.9), ((3.0, 0.0), "adaptive"): (1.0, 0.11, 8.3),
    ((3.0, 0.0), "sac"): (1.0, 0.26, 7.4),
    ((2.0, 1.0), "mppi"): (1.0, 0.17, 9.6), ((2.0, 1.0), "adaptive"): (0.90, 0.22, 9.7),
    ((2.0, 1.0), "sac"): (0.77, 0.18, 7.6),
    ((4.0, 2.0), "mppi"): (1.0, 0.12, 13.8), ((4.0, 2.0), "adaptive"): (0.97, 0.08, 16.4),
    ((4.0, 2.0), "sac"): (1.0, 0.34, 13.1),
    ((5.5, 2.0), "mppi"): (1.0, 0.11, 16.0), ((5.5, 2.0), "adaptive"): (1.0, 0.11, 20.1),
    ((5.5, 2.0), "sac"): (1.0, 0.22, 15.2),
    ((3.0, -1.0), "mppi"): (1.0, 0.11, 10.6), ((3.0, -1.0), "adaptive"): (1.0, 0.31, 11.8),
    ((3.0, -1.0), "sac"): (1.0, 0.32, 9.5),
    ((3.0, -1.5), "mppi"): (1.0, 0.12, 12.0), ((3.0, -1.5), "adaptive"): (1.0, 0.13, 14.1),
    ((3.0, -1.5), "sac"): (1.0, 0.16, 11.0),
}
"""Table 5.2 of the thesis per goal and controller (``adaptive``: Krivic et al.): success, accuracy [m], time [s]."""
THESIS_TABLE_5_2_SUCCESS = {"mppi": 1.00, "adaptive": 0.98, "sac": 0.96}
"""Table 5.2's success over all six goals."""


@dataclass(frozen=True)
class GoalTable:
    """Table 5.2's layout: one row per goal, one column per controller, ``success / accuracy / time (thesis)``.

    Args:
        folder: the result folder under ``results/``.
        controllers: the columns, with their headings.
    """

    folder: str
    controllers: tuple[tuple[str, str], ...] = (("mppi", "MPPI"), ("adaptive", "Krivic et al. (adaptive)"),
                                                 ("sac", "SAC"))

    def markdown(self, results: Path) -> str:
        records = load_records(results / self.folder)
        if not records:
            raise InputError(f"table of results/{self.folder}: no episode records there")
        goals = list(dict.fromkeys(tuple(r["goal"]) for r in records))
        suite_file = results / self.folder / "suite.json"
        if suite_file.is_file():  # the suite's own order of its goals
            order = [tuple(g) for g in json.loads(suite_file.read_text()).get("goals", [])]
            goals.sort(key=lambda g: order.index(g) if g in order else len(order))
        lines = ["| goal | " + " | ".join(h for _, h in self.controllers) + " |",
                 "|---|" + "---|" * len(self.controllers)]
        for goal in [*goals, None]:
            cells = []
            for name, _ in self.controllers:
                mine = [r for r in records if r["controller"] == name and (goal is None or tuple(r["goal"]) == goal)]
                won = [r for r in mine if r["success"]]
                ours = f"{len(won) / len(mine):.2f} / {_fmt(_mean(won, 'accuracy'), 3)}"
                if goal is None:
                    thesis = THESIS_TABLE_5_2_SUCCESS.get(name)
                    cells.append(ours + (f" ({thesis:.2f})" if thesis is not None else ""))
                    continue
                ours += f" / {_fmt(_mean(won, 'time'), 1)}"
                thesis = THESIS_TABLE_5_2.get((goal, name))
                cells.append(ours + (f" ({thesis[0]:.2f} / {thesis[1]:.2f} / {thesis[2]:.1f})" if thesis else ""))
            label = "all" if goal is None else f"({goal[0]:g}, {goal[1]:g})"
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        return "\n".join(lines) + "\n"


NOT_APPLICABLE = "n/a: pushes to points (takes no heading)"
"""What a pose table says for a controller that takes no goal heading (it is never scored on the position alone)."""


@dataclass(frozen=True)
class PoseTable:
    """Pose goals (the ``poses`` suite): one row per goal heading and one for all, ``success / position error [m] /
    yaw error [deg]`` (means over every episode), and for each controller that takes no heading
    :data:`NOT_APPLICABLE`.

    Args:
        folder: the result folder under ``results/``.
        controllers: the columns, with their headings.
        applicable: the controllers that take headings (the others' columns say not applicable).
    """

    folder: str
    controllers: tuple[tuple[str, str], ...] = (("mppi", "MPPI"), ("adaptive", "Krivic et al. (adaptive)"),
                                                 ("sac", "SAC"))
    applicable: tuple[str, ...] = ("mppi",)

    def markdown(self, results: Path) -> str:
        records = [r for r in load_records(results / self.folder) if len(r["goal"]) == 3]
        if not records:
            raise InputError(f"pose table of results/{self.folder}: no pose-goal episode records there")
        yaws = sorted({r["goal"][2] for r in records})
        lines = ["| goal heading | " + " | ".join(h for _, h in self.controllers) + " |",
                 "|---|" + "---|" * len(self.controllers)]
        for yaw in [*yaws, None]:
            cells = []
            for name, _ in self.controllers:
                if name not in self.applicable:
                    cells.append(NOT_APPLICABLE)
                    continue
                mine = [r for r in records if r["controller"] == name and (yaw is None or r["goal"][2] == yaw)]
                if not mine:
                    raise InputError(f"pose table of results/{self.folder}: no {name} episodes")
                success = sum(r["success"] for r in mine) / len(mine)
                cells.append(f"{success:.2f} / {_mean(mine, 'accuracy'):.3f} / {_mean(mine, 'yaw_error'):.1f}")
            label = "all" if yaw is None else f"{yaw:+g} deg"
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class MatrixTable:
    """One row per object, one column per (folder, controller): ``success / accuracy m`` in each cell, and the
    thesis's success in a last column where given.

    Args:
        objects: ``(object spec, row label)`` pairs.
        columns: ``(heading, folder, controller)`` triples.
        thesis: the thesis's success per object spec, with its heading (None: no such column).
    """

    objects: tuple[tuple[str, str], ...]
    columns: tuple[tuple[str, str, str], ...]
    thesis: tuple[str, dict[str, float]] | None = None

    def markdown(self, results: Path) -> str:
        cache = {folder: folder_records(results, folder) for _, folder, _ in self.columns}
        headings = [h for h, _, _ in self.columns] + ([self.thesis[0]] if self.thesis else [])
        lines = ["| object | " + " | ".join(headings) + " |", "|---|" + "---|" * len(headings)]
        for obj, label in self.objects:
            cells = []
            for heading, folder, controller in self.columns:
                mine = [r for r in cache[folder] if r["object"] == obj and r["controller"] == controller]
                if not mine:
                    raise InputError(f"table column {heading!r}: no {controller} episodes of {obj} in results/{folder}")
                won = [r for r in mine if r["success"]]
                cells.append(f"{len(won) / len(mine):.2f} / {_fmt(_mean(won, 'accuracy'), 3)} m")
            if self.thesis:
                cells.append(f"{self.thesis[1][obj]:.2f}")
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class BlockChange:
    """The same suite on the development and on the evaluation seeds, per controller: success and accuracy on
    each, and the change in mean accuracy with a bootstrap 95 % CI. The two blocks share no seed, so the CI
    resamples each block's successful episodes on its own (unpaired)."""

    label: str
    development: str
    evaluation: str
    controllers: tuple[str, ...] = ("mppi", "adaptive", "sac")
    obj: str | None = None

    def markdown(self, results: Path) -> str:
        dev, ev = load_records(results / self.development), load_records(results / self.evaluation)
        if self.obj is not None:
            dev, ev = ([r for r in rs if r["object"] == self.obj] for rs in (dev, ev))
        if not dev or not ev:
            raise InputError(f"table {self.label!r}: results/{self.development} and results/{self.evaluation} "
                             "must both hold episode records")
        lines = ["| suite | controller | success (development / evaluation) | accuracy [m] (development / "
                 "evaluation) | change [m] (95 % CI) |", "|---|---|---|---|---|"]
        rng = np.random.default_rng(0)
        for name in self.controllers:
            a = [r for r in dev if r["controller"] == name]
            b = [r for r in ev if r["controller"] == name]
            if not a or not b:
                continue
            acc_a = np.array([r["accuracy"] for r in a if r["success"]])
            acc_b = np.array([r["accuracy"] for r in b if r["success"]])
            draws = (acc_b[rng.integers(0, len(acc_b), (10_000, len(acc_b)))].mean(axis=1)
                     - acc_a[rng.integers(0, len(acc_a), (10_000, len(acc_a)))].mean(axis=1))
            low, high = np.percentile(draws, [2.5, 97.5])
            lines.append(f"| {self.label} | {name} | {len(acc_a) / len(a):.2f} / {len(acc_b) / len(b):.2f} | "
                         f"{acc_a.mean():.3f} / {acc_b.mean():.3f} | {acc_b.mean() - acc_a.mean():+.3f} "
                         f"[{low:+.3f}, {high:+.3f}] |")
        return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class ReleaseChange:
    """One suite's records before and after a change, on the same seeds: per goal and controller, success, timeouts
    and mean accuracy (over the successes) before / after, and the paired change in accuracy over the seeds both
    succeeded on, with its bootstrap 95 % CI (negative: closer after)."""

    label: str
    before: str
    after: str
    controllers: tuple[str, ...] = ("mppi",)
    obj: str | None = None
    """Only this object's records (None: all of them)."""

    def markdown(self, results: Path) -> str:
        before, after = load_records(results / self.before), load_records(results / self.after)
        if self.obj is not None:
            before, after = ([r for r in rs if r["object"] == self.obj] for rs in (before, after))
        if not before or not after:
            raise InputError(f"table {self.label!r}: results/{self.before} and results/{self.after} must both hold "
                             "episode records")
        key = lambda r: (r["object"], tuple(r["goal"]), r["seed"])  # noqa: E731
        lines = ["| suite | goal | controller | success (before / after) | timeouts (before / after) | accuracy [m] "
                 "(before / after) | paired change [m] (95 % CI) |", "|---|---|---|---|---|---|---|"]
        goals = _suite_goals(results / self.after) or list(dict.fromkeys(tuple(r["goal"]) for r in after))
        for name in self.controllers:
            for goal in [*goals, None]:
                a = [r for r in before if r["controller"] == name and (goal is None or tuple(r["goal"]) == goal)]
                b = [r for r in after if r["controller"] == name and (goal is None or tuple(r["goal"]) == goal)]
                if not a or not b:
                    continue
                won_a = {key(r): r["accuracy"] for r in a if r["success"]}
                won_b = {key(r): r["accuracy"] for r in b if r["success"]}
                change = _paired_change(np.array([won_b[k] - won_a[k] for k in won_b if k in won_a]))
                timeouts = [sum(r["stop_reason"] == "timeout" for r in rs) for rs in (a, b)]
                where = "all" if goal is None else f"({goal[0]:g}, {goal[1]:g})"
                lines.append(f"| {self.label} | {where} | {name} | {len(won_a) / len(a):.2f} / {len(won_b) / len(b):.2f}"
                             f" | {timeouts[0]} / {timeouts[1]} | {_fmt(_mean_of(won_a), 3)} / "
                             f"{_fmt(_mean_of(won_b), 3)} | {change} |")
        return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class OverRos:
    """Pushes over ROS beside the same seeds in process (``benchmarks/ros_lab_table.py``'s ``pushes.jsonl``, each
    line a push's ``ros`` metrics): per goal and controller, over ROS the pushes, success, mean accuracy and time
    (over the successes), timeouts, lost boxes and the controller's median step in the node (the median over pushes
    of each push's median); in process on the same seeds success, mean accuracy and collisions; and the paired
    accuracy difference ROS minus in process over the seeds both succeeded on, with its bootstrap 95 % CI. Collisions
    over ROS are counted where the pushes ran with the controller node's collision stop (a push record's
    ``collision_stop``: the estimated poses against the scene's obstacles, :mod:`mobipush.planning.collisions`); before
    it the lab sensed none, a push that would collide went on until it stopped otherwise, and the cell says so."""

    pushes: str
    in_process: str
    controllers: tuple[str, ...] = ("mppi", "adaptive")

    def markdown(self, results: Path) -> str:
        path = results / self.pushes
        if not path.is_file():
            raise InputError(f"results/{self.pushes}: no such record file")
        over = [{**p["ros"], "controller": p["controller"], "goal": tuple(p["goal"]), "seed": p["seed"],
                 "collision_stop": bool(p.get("collision_stop"))}
                for p in map(json.loads, path.read_text().splitlines()) if "ros" in p]
        local = {(r["controller"], tuple(r["goal"]), r["seed"]): r for r in load_records(results / self.in_process)}
        lines = ["| goal | controller | pushes over ROS | success | accuracy [m] | time [s] | timeouts | lost boxes | "
                 "collisions | step in the node [ms] | in process, same seeds: success, accuracy [m], collisions | "
                 "accuracy, ROS minus in process [m] (paired, 95 % CI) |", "|---" * 12 + "|"]
        for name in self.controllers:
            goals = list(dict.fromkeys(r["goal"] for r in over if r["controller"] == name))
            for goal in [*goals, None] if len(goals) > 1 else goals:
                mine = [r for r in over if r["controller"] == name and (goal is None or r["goal"] == goal)]
                if not mine:
                    continue
                twins = [local.get((name, r["goal"], r["seed"])) for r in mine]
                if any(t is None for t in twins):
                    raise InputError(f"results/{self.in_process} lacks in-process records of {name}'s seeds over ROS")
                won = [r for r in mine if r["success"]]
                won_local = [t for t in twins if t["success"]]
                change = _paired_change(np.array([r["accuracy"] - t["accuracy"] for r, t in zip(mine, twins)
                                                  if r["success"] and t["success"]]))
                steps = [r["latency"]["act_median_ms"] for r in mine if r.get("latency", {}).get("act_median_ms")]
                where = "all" if goal is None else f"({goal[0]:g}, {goal[1]:g})"
                scored = sum(r["collision_stop"] for r in mine)
                collisions = (str(sum(r["stop_reason"] == "collision" for r in mine)) if scored == len(mine)
                              else "not scored" if scored == 0 else f"scored in {scored} pushes only")
                lines.append(f"| {where} | {name} | {len(mine)} | {len(won) / len(mine):.2f} | "
                             f"{_fmt(_mean(won, 'accuracy'), 3)} | {_fmt(_mean(won, 'time'), 1)} | "
                             f"{sum(r['stop_reason'] == 'timeout' for r in mine)} | "
                             f"{sum(r['stop_reason'] == 'contact_lost' for r in mine)} | {collisions} | "
                             f"{_fmt(float(np.median(steps)) if steps else math.nan, 0)} | "
                             f"{len(won_local) / len(twins):.2f}, {_fmt(_mean(won_local, 'accuracy'), 3)}, "
                             f"{sum(t['stop_reason'] == 'collision' for t in twins)} | {change} |")
        return "\n".join(lines) + "\n"


def _paired_change(d: np.ndarray) -> str:
    """A paired difference's mean with its bootstrap 95 % CI and pair count, or ``-`` under two pairs."""
    if len(d) < 2:
        return "-"
    low, high = paired_bootstrap_ci(d)
    return f"{d.mean():+.3f} [{low:+.3f}, {high:+.3f}] ({len(d)} pairs)"


def _suite_goals(folder: Path) -> list[tuple[float, ...]]:
    """The goals of the suite run into ``folder``, in its order (its ``suite.json``; [] without one)."""
    file = folder / "suite.json"
    if not file.is_file():
        return []
    return [tuple(float(v) for v in g) for g in json.loads(file.read_text()).get("goals", [])]


def _mean_of(values: dict) -> float:
    return float(np.mean(list(values.values()))) if values else math.nan


@dataclass(frozen=True)
class Row:
    """One row of a generated table.

    Args:
        label: what the first column says (the suite and its conditions).
        folder: the result folder under ``results/`` whose ``episodes/`` it summarises.
        controller: whose episodes.
        obj: only this object's episodes (None: all).
        goal: only this goal's episodes (None: all).
        thesis: the thesis's figures for the same row, written beside ours (None: no thesis row).
        thesis_runs: how many runs the thesis's figures are over.
        not_applicable: the row's controller cannot be run on its suite (pose goals for one that takes no
            heading): the row says this instead of figures.
    """

    label: str
    folder: str
    controller: str
    obj: str | None = None
    goal: tuple[float, ...] | None = None
    thesis: ThesisRow | None = None
    thesis_runs: int = 30
    not_applicable: str | None = None


def _lab(folder: str) -> tuple[Row, ...]:
    """The thesis-lab suite per goal, the MPPI beside Table 5.6 (11 real runs per goal; the thesis ran no baseline)."""
    return tuple(Row(f"thesis-lab, ({g[0]:g}, {g[1]:g}) (Table 5.6 analogue)", folder, c, goal=g,
                     thesis=THESIS_TABLE_5_6[g] if c == "mppi" else None, thesis_runs=11)
                 for g in ((5.5, 0.0), (5.5, 2.0)) for c in ("mppi", "adaptive"))


def _free(folder: str, label: str) -> tuple[Row, ...]:
    return tuple(Row(label, folder, c) for c in ("mppi", "adaptive", "sac"))


def _poses(folder: str, label: str) -> tuple[Row, ...]:
    """The poses suite: the MPPI's figures (success needs the heading within 10 deg), the baselines not applicable."""
    return (Row(label, folder, "mppi"),
            *(Row(label, folder, c, not_applicable=NOT_APPLICABLE) for c in ("adaptive", "sac")))


def _scene(folder: str, label: str, thesis: dict) -> tuple[Row, ...]:
    return tuple(Row(label, folder, c, thesis=thesis.get(c)) for c in ("mppi", "adaptive"))


OBJECTS = (("cylinder", "cylinder (r 0.2 m, 3 kg, mu 0.3)"), ("extra-box", "extra box (0.52 x 0.36 m, 2.5 kg, mu 0.4)"))
THESIS_APPENDIX_B = ("thesis (real robot)", {"cylinder": 0.44, "extra-box": 0.87})

TABLES: dict[str, tuple[Row, ...] | GoalTable | BlockChange | ReleaseChange | MatrixTable | PoseTable | OverRos] = {
    "evaluation": (
        *_free("evaluation/free", "free space, six goals (Table 5.2)"),
        *_free("evaluation/free-arrival-0.03", "free space, six goals, arrival radius 0.03 m"),
        *_free("evaluation/real-profile", "real limits + mocap noise, six goals"),
        *_poses("evaluation/poses", "poses: six goals x yaw -60, -30, 30, 60 deg (heading within 10 deg)"),
        *_scene("evaluation/thesis-detour", "thesis-detour, (5.5, 0) (Table 5.3's hard scene)",
                {c: THESIS_TABLE_5_3[((5.5, 0.0), c)] for c in ("mppi", "adaptive")}),
        *_lab("evaluation/thesis-lab"),
        *_scene("evaluation/clutter-gap", "clutter-gap, (7.5, 3.5) (our harder two-box scene)", {}),
        *_scene("evaluation/obstacles/clutter-turn", "clutter-turn, (7.5, 3.5) (our easier scene)",
                {c: THESIS_TABLE_5_3[((7.5, 3.5), c)] for c in ("mppi", "adaptive")}),
        *_scene("evaluation/obstacles/clutter-detour", "clutter-detour, (5.5, 0) (our easier scene)",
                {c: THESIS_TABLE_5_3[((5.5, 0.0), c)] for c in ("mppi", "adaptive")}),
        *(Row(f"{obj}, six goals (Appendix B)", "evaluation/objects", c, obj=obj) for obj in ("cylinder", "extra-box")
          for c in ("mppi", "adaptive", "sac")),
    ),
    "poses": PoseTable("evaluation/poses"),
    "obstacles-evaluation": (
        *_scene("evaluation/thesis-detour", "thesis-detour, (5.5, 0)",
                {c: THESIS_TABLE_5_3[((5.5, 0.0), c)] for c in ("mppi", "adaptive")}),
        *_lab("evaluation/thesis-lab"),
    ),
    "development": (
        *_free("free", "free space, six goals (Table 5.2)"),
        *_scene("obstacles/clutter-turn", "clutter-turn, (7.5, 3.5) (our easier scene)",
                {c: THESIS_TABLE_5_3[((7.5, 3.5), c)] for c in ("mppi", "adaptive")}),
        *_scene("obstacles/clutter-detour", "clutter-detour, (5.5, 0) (our easier scene)",
                {c: THESIS_TABLE_5_3[((5.5, 0.0), c)] for c in ("mppi", "adaptive")}),
        *(Row(f"{obj}, six goals (Appendix B)", "objects", c, obj=obj) for obj in ("cylinder", "extra-box")
          for c in ("mppi", "adaptive", "sac")),
        *_free("real-profile", "real limits + mocap noise, six goals"),
    ),
    "thesis-lab-ros2": OverRos("ros2/thesis-lab/pushes.jsonl", "evaluation/release-2/thesis-lab"),
    "thesis-lab-ros2-before-collision-stop": OverRos("ros2/thesis-lab/before-collision-stop/pushes.jsonl",
                                                     "evaluation/release-2/thesis-lab", ("adaptive",)),
    "obstacles-development": (
        *_scene("obstacles/clutter-turn", "clutter-turn, (7.5, 3.5)",
                {c: THESIS_TABLE_5_3[((7.5, 3.5), c)] for c in ("mppi", "adaptive")}),
        *_scene("obstacles/clutter-detour", "clutter-detour, (5.5, 0)",
                {c: THESIS_TABLE_5_3[((5.5, 0.0), c)] for c in ("mppi", "adaptive")}),
    ),
    "more-development": (
        *_free("free-100", "free space, six goals, 100 seeds per goal"),
        Row("over ROS 2 Jazzy, simulated lab, real limits (Table 5.5 analogue)", "ros2/lab-workflow/pushes.jsonl",
            "mppi"),
        Row("over ROS 1, simulated lab, real limits", "ros/lab-workflow/pushes.jsonl", "mppi"),
    ),
    "ablations": (
        *(Row(f"ablation: {variant}", f"ablations/{variant}", "mppi") for variant in (
            "default", "no-variance-cost", "trajectory-sampling", "moment-matching", "one-member", "five-member",
            "five-member-first-3", "five-member-first-1", "model-det-mlp", "model-det-ensemble", "model-pnn",
            "model-lstm", "model-mdn")),
        *(Row(f"samples: {variant}", f"ablations-samples/{variant}", "mppi") for variant in (
            "k64", "k150", "default", "k1024", "k1024-no-overshoot")),
        *(Row(f"samples, held out, float32, release 2 cost: {variant}", f"evaluation/ablations-members/{variant}", "mppi")
          for variant in ("default", "k1024")),
        Row("samples, held out, release 3: default (K = 256)", "evaluation/release-3/free", "mppi"),
        Row("samples, held out, release 3: K = 1024", "evaluation/release-3/k1024", "mppi"),
        Row("samples, held out, release 6 (3 s ahead): default (K = 256)", "evaluation/free", "mppi"),
        Row("samples, held out, release 6 (3 s ahead): K = 1024", "evaluation/k1024", "mppi"),
    ),
    "objects-models": MatrixTable(OBJECTS, (
        ("MPPI, learned model (default)", "objects", "mppi"),
        ("MPPI, navigation model", "objects-models/navigation-model", "mppi"),
        ("MPPI, box model", "objects-models/box-model", "mppi"),
        ("adaptive", "objects", "adaptive"), ("SAC (box policy)", "objects", "sac")), THESIS_APPENDIX_B),
    "objects": MatrixTable(OBJECTS, (("MPPI", "objects", "mppi"), ("adaptive", "objects", "adaptive"),
                                     ("SAC", "objects", "sac")), THESIS_APPENDIX_B),
    "free-per-goal": GoalTable("free"),
    "free-per-goal-evaluation": GoalTable("evaluation/free"),
    "block-change-free": BlockChange("free space, six goals", "free", "evaluation/release-2/free"),
    "block-change-real-profile": BlockChange("real limits + mocap noise", "real-profile",
                                             "evaluation/release-1/real-profile"),
    "release-change-real-profile": ReleaseChange("real limits + mocap noise", "evaluation/release-1/real-profile",
                                                 "evaluation/release-2/real-profile", ("mppi", "adaptive", "sac")),
    **{f"release-3-change-{name}": ReleaseChange(label, f"evaluation/release-2/{folder}", f"evaluation/{after}",
                                                 ("mppi", "adaptive", "sac"))
       for name, folder, after, label in (
           ("free", "free", "release-3/free", "free space"),
           ("free-arrival", "free-arrival-0.03", "release-3/free-arrival-0.03", "free space, arrival radius 0.03 m"),
           ("real-profile", "real-profile", "release-3/real-profile", "real limits + mocap noise"))},
    **{f"release-6-change-{name}": ReleaseChange(label, f"evaluation/release-3/{folder}", f"evaluation/{folder}",
                                                 controllers)
       for name, folder, label, controllers in (
           ("free", "free", "free space", ("mppi", "adaptive", "sac")),
           ("free-arrival", "free-arrival-0.03", "free space, arrival radius 0.03 m", ("mppi", "adaptive", "sac")),
           ("k1024", "k1024", "free space, K = 1024", ("mppi",)))},
    "release-5-change-real-profile": ReleaseChange("real limits + mocap noise", "evaluation/release-3/real-profile",
                                                   "evaluation/real-profile", ("mppi", "adaptive", "sac")),
    "release-5-change-thesis-lab": ReleaseChange("thesis-lab", "evaluation/release-2/thesis-lab",
                                                 "evaluation/thesis-lab", ("mppi", "adaptive")),

    "release-change-thesis-lab": ReleaseChange("thesis-lab", "evaluation/release-1/thesis-lab",
                                               "evaluation/release-2/thesis-lab", ("mppi", "adaptive")),
    "block-change-obstacles": BlockChange("clutter-turn", "obstacles/clutter-turn",
                                          "evaluation/release-1/obstacles/clutter-turn", ("mppi", "adaptive")),
    "block-change-obstacles-detour": BlockChange("clutter-detour", "obstacles/clutter-detour",
                                                 "evaluation/release-1/obstacles/clutter-detour", ("mppi", "adaptive")),
    **{f"release-4-change-{name}": ReleaseChange(name, f"evaluation/release-1/{folder}", f"evaluation/{folder}",
                                                 ("mppi", "adaptive"))
       for name, folder in (("thesis-detour", "thesis-detour"), ("clutter-gap", "clutter-gap"),
                            ("clutter-turn", "obstacles/clutter-turn"), ("clutter-detour", "obstacles/clutter-detour"))},
    "block-change-cylinder": BlockChange("cylinder", "objects", "evaluation/release-2/objects", obj="cylinder"),
    "block-change-extra-box": BlockChange("extra box", "objects", "evaluation/release-2/objects", obj="extra-box"),
    **{f"release-3-change-{obj}": ReleaseChange(label, "evaluation/release-2/objects", "evaluation/objects",
                                                ("mppi", "adaptive", "sac"), obj=obj)
       for obj, label in (("cylinder", "cylinder"), ("extra-box", "extra box"))},
}
"""The generated tables: ``evaluation`` (the held-out seeds, 100000 on) and ``development`` (10000 on), one row per
controller and suite; ``free-per-goal`` and ``free-per-goal-evaluation``, Table 5.2's layout; ``block-change-*``
the development against the evaluation block; ``release-change-*`` one suite's held-out records before
(``evaluation/release-1``) and after the MPPI was carried to the real limits (release 2); ``release-3-change-*``
release 2 (``evaluation/release-2``) against release 3, the cost with the push's end (the release cost);
``release-4-change-*`` the obstacle scenes' release 1 (``evaluation/release-1``, which releases 2 and 3 left as they
were) against release 4, the plan between obstacles 3 s ahead; ``release-5-change-*`` the suites under the real
limits before (``evaluation/release-3/real-profile``, ``evaluation/release-2/thesis-lab``) and after the MPPI took
the model of the real limits' data (``models/box-real``); ``release-6-change-*`` the free-space suites under the
simulated limits before (``evaluation/release-3``) and after the plan looked 3 s ahead there too."""

HEADER = ("| suite | seeds | controller | episodes | success | accuracy [m] | time [s] | object path [m] | "
          "robot path [m] | collisions | accuracy vs MPPI [m] (paired, 95 % CI) |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|")
MARK = re.compile(r"(<!-- table:(?P<name>[a-z0-9-]+) -->\n)(?P<body>.*?)(<!-- /table:(?P=name) -->)", re.S)


def folder_records(results: Path, folder: str) -> list[dict]:
    """The episode records of ``results/folder``: its ``episodes/*.json``, or the lines of a ``.jsonl`` file (the ROS
    benchmarks' pushes), each given the box as its object where it names none."""
    path = results / folder
    if path.suffix == ".jsonl":
        if not path.is_file():
            raise InputError(f"results/{folder}: no such record file")
        return [{"object": "box", **json.loads(line)} for line in path.read_text().splitlines() if line.strip()]
    return load_records(path)


def _mean(records: list[dict], field: str) -> float:
    return float(np.mean([r[field] for r in records])) if records else float("nan")


def _fmt(value: float, digits: int) -> str:
    return "-" if not np.isfinite(value) else f"{value:.{digits}f}"


def _seeds(records: list[dict]) -> str:
    seeds = sorted({r["seed"] for r in records})
    return f"{seeds[0]}-{seeds[-1]}" if seeds else "-"


def _paired(records: list[dict], controller: str) -> str:
    """The baseline's accuracy minus the MPPI's on the (object, goal, seed) both succeeded on: mean [low, high]."""
    if controller == REFERENCE:
        return ""
    key = lambda r: (r["object"], tuple(r["goal"]), r["seed"])  # noqa: E731
    reference = {key(r): r for r in records if r["controller"] == REFERENCE and r["success"]}
    d = np.array([r["accuracy"] - reference[key(r)]["accuracy"] for r in records
                  if r["controller"] == controller and r["success"] and key(r) in reference])
    return _paired_change(d)


def row_cells(row: Row, records: list[dict]) -> str:
    """One markdown row for ``row`` from its folder's ``records`` (all controllers, for the paired column)."""
    if row.not_applicable is not None:
        return "| " + " | ".join([row.label, "-", row.controller, "-", row.not_applicable] + ["-"] * 6) + " |"
    if row.obj is not None:
        records = [r for r in records if r["object"] == row.obj]
    if row.goal is not None:
        records = [r for r in records if tuple(r["goal"]) == tuple(row.goal)]
    mine = [r for r in records if r["controller"] == row.controller]
    if not mine:
        raise InputError(f"table row {row.label!r}: no {row.controller} episodes in results/{row.folder}")
    won = [r for r in mine if r["success"]]
    collisions = sum(r["stop_reason"] == "collision" for r in mine)
    cells = [row.label, _seeds(mine), row.controller, str(len(mine)), f"{len(won) / len(mine):.2f}",
             _fmt(_mean(won, "accuracy"), 3), _fmt(_mean(won, "time"), 1), _fmt(_mean(won, "path_length_object"), 2),
             _fmt(_mean(won, "path_length_robot"), 2), str(collisions), _paired(records, row.controller)]
    line = "| " + " | ".join(cells) + " |"
    if row.thesis is not None:
        t = row.thesis
        line += (f"\n| (thesis) | | {row.controller} | {row.thesis_runs} | {t.success:.2f} | {t.accuracy:.2f} | "
                 f"{t.time:.1f} | {t.path_object:.2f} | {t.path_robot:.2f} | | |")
    return line


def table_markdown(name: str, results: Path) -> str:
    """The markdown of table ``name`` (:data:`TABLES`) from the records under ``results``.

    Raises:
        InputError: an unknown table, or a row whose folder has no records of its controller.
    """
    if name not in TABLES:
        raise InputError(f"table {name!r}: choose one of {', '.join(TABLES)}")
    table = TABLES[name]
    if isinstance(table, GoalTable | BlockChange | ReleaseChange | MatrixTable | PoseTable | OverRos):
        return table.markdown(results)
    cache: dict[str, list[dict]] = {}
    lines = [HEADER]
    for row in table:
        if row.folder not in cache:
            cache[row.folder] = folder_records(results, row.folder)
        lines.append(row_cells(row, cache[row.folder]))
    return "\n".join(lines) + "\n"


def render(text: str, results: Path) -> str:
    """``text`` with every marked table rewritten from the records under ``results``."""
    return MARK.sub(lambda m: m.group(1) + table_markdown(m.group("name"), results) + m.group(4), text)


def stale_tables(files: Iterable[Path], results: Path) -> list[str]:
    """``FILE: table NAME`` for every marked table in ``files`` that differs from its records."""
    stale = []
    for file in files:
        text = file.read_text()
        for m in MARK.finditer(text):
            if m.group("body") != table_markdown(m.group("name"), results):
                stale.append(f"{file}: table {m.group('name')}")
    return stale


def documents(root: Path) -> list[Path]:
    """The files whose marked tables are generated: the README, every page under ``docs/`` and the READMEs of the
    result folders."""
    return [root / "README.md", *sorted((root / "docs").glob("**/*.md")),
            *sorted((root / "results").glob("**/README.md"))]
