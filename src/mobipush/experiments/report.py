"""Tables and statistics of a suite's episodes: Table 5.2 style summaries, the thesis's relative differences,
and paired tests across controllers on the same seeds (section 6.2 asked for these).

Conventions (README, "Experiments"):

- success, success@0.2 m and success@0.1 m are rates over all episodes;
- accuracy, time and path lengths are mean +- std over the successful episodes, as in Table 5.2;
- the paired tests compare the reference controller (``mppi``) with each baseline on the seeds where
  both succeeded (a failed episode has no meaningful accuracy), with a Wilcoxon signed-rank test and a
  paired bootstrap 95% confidence interval of the mean difference. The p-values are Holm-corrected
  over all the comparisons of one table.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.stats import wilcoxon

from mobipush.core.episode import goal_label
from mobipush.core.io import atomic_write_bytes
from mobipush.experiments.provenance import common_provenance, describe_provenance

CSV_FIELDS = ("suite", "scene", "object", "goal_x", "goal_y", "goal_yaw", "controller", "seed", "success",
              "success_at_0_2", "success_at_0_1", "accuracy", "yaw_error", "time", "path_length_object",
              "path_length_robot", "stop_reason")
METRICS = ("accuracy", "time", "path_length_object", "path_length_robot")
REFERENCE = "mppi"
BOOTSTRAP_RESAMPLES = 10_000


def flat_row(record: dict) -> dict:
    """One CSV row (:data:`CSV_FIELDS`) from an episode record."""
    row = {k: record[k] for k in CSV_FIELDS if k in record}
    row["goal_x"], row["goal_y"] = record["goal"][0:2]
    row["goal_yaw"] = record["goal"][2] if len(record["goal"]) == 3 else ""
    return row


def write_csv(records: Sequence[dict], path: Path) -> None:
    """All episodes, one row each, sorted by object, goal, controller and seed."""
    rows = sorted((flat_row(r) for r in records),
                  key=lambda r: (r["object"], r["goal_x"], r["goal_y"], r["controller"], r["seed"]))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=CSV_FIELDS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (round(v, 4) if isinstance(v, float) else v) for k, v in row.items()})
    atomic_write_bytes(path, buffer.getvalue().encode())


@dataclass
class GroupSummary:
    """Table 5.2 entries of one (object, goal, controller)."""

    object: str
    goal: tuple[float, float]
    controller: str
    episodes: int
    success: float
    success_at_0_2: float
    success_at_0_1: float
    mean: dict[str, float]
    std: dict[str, float]


def _groups(records: Sequence[dict]) -> dict[tuple, list[dict]]:
    groups: dict[tuple, list[dict]] = {}
    for r in records:
        groups.setdefault((r["object"], tuple(r["goal"]), r["controller"]), []).append(r)
    return groups


def summarise(records: Sequence[dict]) -> list[GroupSummary]:
    """Per (object, goal, controller): rates over all episodes, metrics over the successful ones."""
    out = []
    for (obj, goal, controller), rs in _groups(records).items():
        ok = [r for r in rs if r["success"]]
        mean = {m: float(np.mean([r[m] for r in ok])) if ok else float("nan") for m in METRICS}
        std = {m: float(np.std([r[m] for r in ok])) if ok else float("nan") for m in METRICS}
        out.append(GroupSummary(obj, goal, controller, len(rs), float(np.mean([r["success"] for r in rs])),
                                float(np.mean([r["success_at_0_2"] for r in rs])),
                                float(np.mean([r["success_at_0_1"] for r in rs])), mean, std))
    return out


def relative_differences(summary: Sequence[GroupSummary], reference: str = REFERENCE) -> dict[str, dict[str, float]]:
    """The thesis's "x% better than" figures: per baseline and metric, the mean over objects and goals of
    ``(baseline - reference) / baseline`` (positive: the reference is lower, i.e. better)."""
    by_key = {(s.object, s.goal, s.controller): s for s in summary}
    if not any(s.controller == reference for s in summary):
        return {}
    baselines = sorted({s.controller for s in summary} - {reference})
    result: dict[str, dict[str, float]] = {}
    for base in baselines:
        ratios: dict[str, list[float]] = {m: [] for m in METRICS}
        for (obj, goal, ctrl), s in by_key.items():
            ref = by_key.get((obj, goal, reference))
            if ctrl != base or ref is None:
                continue
            for m in METRICS:
                if np.isfinite(s.mean[m]) and np.isfinite(ref.mean[m]) and s.mean[m] > 0:
                    ratios[m].append((s.mean[m] - ref.mean[m]) / s.mean[m])
        result[base] = {m: float(np.mean(v)) if v else float("nan") for m, v in ratios.items()}
    return result


@dataclass
class PairedTest:
    """Reference vs one baseline on the seeds where both succeeded."""

    object: str
    goal: tuple[float, float] | None  # None: all goals pooled
    baseline: str
    metric: str
    pairs: int
    mean_difference: float  # baseline - reference
    ci_low: float
    ci_high: float
    p_value: float
    p_holm: float = float("nan")

    @property
    def significant(self) -> bool:
        return bool(np.isfinite(self.p_holm) and self.p_holm < 0.05)


def paired_bootstrap_ci(differences: np.ndarray, seed: int = 0, resamples: int = BOOTSTRAP_RESAMPLES,
                        level: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap CI of the mean of paired differences ``(n,)`` (resampling the pairs)."""
    d = np.asarray(differences, dtype=float)
    if len(d) < 2:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    means = d[rng.integers(0, len(d), size=(resamples, len(d)))].mean(axis=1)
    tail = 50.0 * (1.0 - level)
    return float(np.percentile(means, tail)), float(np.percentile(means, 100.0 - tail))


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values (nan stays nan)."""
    p = np.asarray(p_values, dtype=float)
    finite = np.flatnonzero(np.isfinite(p))
    adjusted = np.full_like(p, np.nan)
    order = finite[np.argsort(p[finite])]
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(order) - rank) * p[i]))
        adjusted[i] = running
    return adjusted.tolist()


def paired_tests(records: Sequence[dict], metric: str = "accuracy", reference: str = REFERENCE) -> list[PairedTest]:
    """Wilcoxon signed-rank + paired bootstrap, per (object, goal, baseline) and pooled per object."""
    index = {(r["object"], tuple(r["goal"]), r["controller"], r["seed"]): r for r in records}
    objects = sorted({r["object"] for r in records})
    goals = list(dict.fromkeys(tuple(r["goal"]) for r in records))
    baselines = sorted({r["controller"] for r in records} - {reference})
    tests: list[PairedTest] = []
    for obj in objects:
        for base in baselines:
            pooled: list[float] = []
            for goal in [*goals, None]:
                if goal is None:
                    d = np.array(pooled)
                else:
                    d = np.array([index[(obj, goal, base, s)][metric] - ref[metric]
                                  for (o, g, c, s), ref in index.items()
                                  if o == obj and g == goal and c == reference and ref["success"]
                                  and (obj, goal, base, s) in index and index[(obj, goal, base, s)]["success"]])
                    pooled.extend(d.tolist())
                if len(d) == 0:
                    continue
                p = float(wilcoxon(d).pvalue) if len(d) >= 6 and np.any(d != 0) else float("nan")
                low, high = paired_bootstrap_ci(d)
                tests.append(PairedTest(obj, goal, base, metric, len(d), float(d.mean()), low, high, p))
    for test, adjusted in zip(tests, holm([t.p_value for t in tests])):
        test.p_holm = adjusted
    return tests


def _pm(mean: float, std: float, digits: int) -> str:
    return "-" if not np.isfinite(mean) else f"{mean:.{digits}f} ± {std:.{digits}f}"


def pose_lines(records: Sequence[dict]) -> list[str]:
    """The report's pose-goal section (empty without pose goals): per goal and controller the success (the heading
    within the protocol's tolerance) and the mean position and yaw errors over every episode."""
    poses = [r for r in records if len(r["goal"]) == 3]
    if not poses:
        return []
    lines = ["## Pose goals", "", "Success needs the heading within the protocol's tolerance as well; position and "
             "yaw errors are means over every episode.", "",
             "| Object | Goal | Controller | Episodes | Success | Position error [m] | Yaw error [deg] |",
             "|---|---|---|---|---|---|---|"]
    for (obj, goal, controller), rs in _groups(poses).items():
        lines.append(f"| {obj} | {goal_label(goal)} | {controller} | {len(rs)} | "
                     f"{np.mean([r['success'] for r in rs]):.2f} | {np.mean([r['accuracy'] for r in rs]):.3f} | "
                     f"{np.mean([r['yaw_error'] for r in rs]):.1f} |")
    return [*lines, ""]


def markdown_report(suite_name: str, records: Sequence[dict], reference: str = REFERENCE) -> str:
    """The suite's Markdown report: Table 5.2 style table, relative differences, paired tests."""
    summary = summarise(records)
    lines = [f"# Suite `{suite_name}`", "",
             f"{len(records)} episodes. Success rates over all episodes; accuracy, time and path lengths "
             "mean ± std over the successful ones.", ""]
    order = {c: i for i, c in enumerate((reference, "adaptive", "sac"))}
    for obj in sorted({s.object for s in summary}):
        lines += [f"## Object `{obj}`", "",
                  "| Goal | Controller | Success | @0.2 m | @0.1 m | Accuracy [m] | Time [s] | Path O [m] | Path R [m] |",
                  "|---|---|---|---|---|---|---|---|---|"]
        goal_order = {g: i for i, g in enumerate(dict.fromkeys(tuple(r["goal"]) for r in records))}
        rows = sorted((s for s in summary if s.object == obj),
                      key=lambda s: (goal_order[s.goal], order.get(s.controller, 99), s.controller))
        for s in rows:
            lines.append(f"| {goal_label(s.goal)} | {s.controller} | {s.success:.2f} | {s.success_at_0_2:.2f} "
                         f"| {s.success_at_0_1:.2f} | {_pm(s.mean['accuracy'], s.std['accuracy'], 3)} "
                         f"| {_pm(s.mean['time'], s.std['time'], 1)} "
                         f"| {_pm(s.mean['path_length_object'], s.std['path_length_object'], 2)} "
                         f"| {_pm(s.mean['path_length_robot'], s.std['path_length_robot'], 2)} |")
        totals = _overall(records, obj)
        lines += ["", "Over all goals: " + "; ".join(
            f"{c} success {100 * v['success']:.1f} %, " + (f"mean accuracy {v['accuracy']:.3f} m" if math.isfinite(
                v["accuracy"]) else "no successful episode") for c, v in sorted(
                totals.items(), key=lambda kv: order.get(kv[0], 99))), ""]
    lines += pose_lines(records)
    objects = sorted({s.object for s in summary})
    rel = {obj: relative_differences([s for s in summary if s.object == obj], reference) for obj in objects}
    if any(rel.values()):
        lines += ["## Relative differences", "",
                  f"`(baseline - {reference}) / baseline` per object, averaged over goals (positive: {reference} is lower).",
                  "", "| Object | Baseline | Accuracy | Time | Path O | Path R |", "|---|---|---|---|---|---|"]
        for obj, per_base in rel.items():
            for base, v in per_base.items():
                lines.append(f"| {obj} | {base} | " + " | ".join(f"{100 * v[m]:+.0f}%" for m in METRICS) + " |")
        lines.append("")
    for metric in ("accuracy", "time"):
        tests = paired_tests(records, metric, reference)
        if not tests:
            continue
        lines += [f"## Paired comparison of {metric} ({reference} vs baseline, same seeds)", "",
                  f"Difference = baseline - {reference} over seeds where both succeeded; Wilcoxon signed-rank "
                  "p-value, Holm-corrected; 95% paired bootstrap CI of the mean difference.", "",
                  "| Object | Goal | Baseline | Pairs | Mean diff | 95% CI | p (Holm) | Significant |",
                  "|---|---|---|---|---|---|---|---|"]
        for t in tests:
            goal = "all" if t.goal is None else goal_label(t.goal)
            p = "-" if not np.isfinite(t.p_holm) else f"{t.p_holm:.2g}"
            lines.append(f"| {t.object} | {goal} | {t.baseline} | {t.pairs} | {t.mean_difference:+.3f} | "
                         f"[{t.ci_low:+.3f}, {t.ci_high:+.3f}] | {p} | {'yes' if t.significant else 'no'} |")
        lines.append("")
    provenance = common_provenance(list(records), f"suite {suite_name!r}")
    lines += ["## Provenance", "", describe_provenance(provenance), ""]
    return "\n".join(lines)


def _overall(records: Sequence[dict], obj: str) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for c in sorted({r["controller"] for r in records if r["object"] == obj}):
        rs = [r for r in records if r["object"] == obj and r["controller"] == c]
        ok = [r["accuracy"] for r in rs if r["success"]]
        out[c] = {"success": float(np.mean([r["success"] for r in rs])),
                  "accuracy": float(np.mean(ok)) if ok else float("nan"), "episodes": len(rs)}
    return out


def summary_object(suite_name: str, records: Sequence[dict], reference: str = REFERENCE) -> dict:
    """The JSON summary: overall success and accuracy per object and controller, relative differences, and
    the pooled paired accuracy tests."""
    objects = sorted({r["object"] for r in records})
    pooled = [t for t in paired_tests(records, "accuracy", reference) if t.goal is None]
    return json_safe({"suite": suite_name, "episodes": len(records),
                      "overall": {obj: _overall(records, obj) for obj in objects},
                      "relative_differences": {obj: relative_differences(
                          [s for s in summarise(records) if s.object == obj], reference) for obj in objects},
                      "paired_accuracy": [{**asdict(t), "significant": t.significant} for t in pooled]})


def json_safe(value):
    """``value`` with every non-finite float replaced by None (strict JSON has no NaN)."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, float | np.floating):
        return float(value) if np.isfinite(value) else None
    return value


def write_report(suite_name: str, records: Sequence[dict], out: Path) -> dict:
    """Write ``episodes.csv``, ``summary.md`` and ``summary.json`` to ``out``; return the summary object.

    Raises:
        InputError: the records mix provenances (:func:`~mobipush.experiments.provenance.common_provenance`);
            nothing is written then.
    """
    provenance = common_provenance(list(records), str(out))
    write_csv(records, out / "episodes.csv")
    atomic_write_bytes(out / "summary.md", markdown_report(suite_name, records).encode())
    summary = summary_object(suite_name, records) | {"provenance": provenance}
    atomic_write_bytes(out / "summary.json", json.dumps(summary, indent=2, default=float).encode())
    return summary
