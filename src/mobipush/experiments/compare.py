"""Two result folders side by side: their episodes paired on (object, goal, seed), success rates, and accuracy over
the pairs where both succeeded (paired bootstrap 95 % CI of the mean difference, Wilcoxon signed-rank p).
``mobipush compare FIRST SECOND``. Folders made at different commits are paired all the same: the result names
the commits of each side, so say so when you quote it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.stats import wilcoxon

from mobipush.errors import InputError
from mobipush.experiments.report import paired_bootstrap_ci


def folder_records(folder: str | Path, controller: str = "mppi", obj: str | None = None) -> dict[tuple, dict]:
    """The episode records of ``folder/episodes`` for ``controller`` (and ``obj``), keyed by (object, goal, seed).

    Raises:
        InputError: no such episodes there, or a record that is not JSON (it names the file).
    """
    folder = Path(folder)
    records = {}
    for file in sorted((folder / "episodes").glob("*.json")):
        try:
            r = json.loads(file.read_text())
        except json.JSONDecodeError as exc:
            raise InputError(f"episode file {file} is corrupt ({exc})") from None
        if r["controller"] == controller and (obj is None or r["object"] == obj):
            records[(r["object"], tuple(r["goal"]), r["seed"])] = r
    if not records:
        raise InputError(f"{folder} has no {controller} episodes" + (f" of {obj}" if obj else ""))
    return records


def compare_records(first: dict[tuple, dict], second: dict[tuple, dict]) -> dict:
    """Second minus first over their common episodes: success rates and their difference (with its CI), and the
    accuracy difference over the pairs where both succeeded (CI, Wilcoxon p), with each side's commits.

    Raises:
        InputError: the two share no (object, goal, seed).
    """
    keys = sorted(set(first) & set(second))
    if not keys:
        raise InputError("the folders share no (object, goal, seed)")
    success = np.array([second[k]["success"] - first[k]["success"] for k in keys], dtype=float)
    both = [k for k in keys if first[k]["success"] and second[k]["success"]]
    accuracy = np.array([second[k]["accuracy"] - first[k]["accuracy"] for k in both])
    commits = [{r.get("provenance", {}).get("git_commit") for r in side.values()} for side in (first, second)]
    return {"episodes": len(keys),
            "success": [float(np.mean([side[k]["success"] for k in keys])) for side in (first, second)],
            "success_difference": float(success.mean()), "success_ci": paired_bootstrap_ci(success),
            "pairs": len(both), "accuracy_difference": float(accuracy.mean()) if both else float("nan"),
            "accuracy_ci": paired_bootstrap_ci(accuracy),
            "accuracy_p": float(wilcoxon(accuracy).pvalue) if len(both) > 1 and np.any(accuracy) else float("nan"),
            "commits": [sorted(c, key=str) for c in commits]}


def compare_folders(first: str | Path, second: str | Path, controller: str = "mppi", obj: str | None = None) -> dict:
    """:func:`compare_records` of two folders' records (:func:`folder_records`)."""
    return compare_records(folder_records(first, controller, obj), folder_records(second, controller, obj))
