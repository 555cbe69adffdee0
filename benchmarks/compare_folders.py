"""Pair the episodes of two suite folders on (object, goal, seed) and compare them: success rates, and accuracy
over the pairs where both succeeded (paired bootstrap 95% CI of the mean difference, Wilcoxon signed-rank p).

For results made at different commits (a study pairs its variants only within one provenance): say so when
you quote the figures.

    python benchmarks/compare_folders.py results/objects-models/default results/learning/cylinder-suite \
        --controller mppi --obj cylinder
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy.stats import wilcoxon

from mobipush.experiments.report import paired_bootstrap_ci


def load(folder: Path, controller: str, obj: str | None) -> dict[tuple, dict]:
    """The records of ``folder/episodes`` for ``controller`` (and ``obj``), keyed by (object, goal, seed)."""
    records = {}
    for file in sorted((folder / "episodes").glob("*.json")):
        r = json.loads(file.read_text())
        if r["controller"] == controller and (obj is None or r["object"] == obj):
            records[(r["object"], tuple(r["goal"]), r["seed"])] = r
    if not records:
        raise SystemExit(f"error: {folder} has no {controller} episodes" + (f" of {obj}" if obj else ""))
    return records


def compare(first: dict, second: dict) -> dict:
    """Second minus first, over their common episodes."""
    keys = sorted(set(first) & set(second))
    if not keys:
        raise SystemExit("error: the folders share no (object, goal, seed)")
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


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("first", type=Path)
    parser.add_argument("second", type=Path)
    parser.add_argument("--controller", default="mppi")
    parser.add_argument("--obj", default=None, help="only this object spec")
    args = parser.parse_args(argv)
    result = compare(load(args.first, args.controller, args.obj), load(args.second, args.controller, args.obj))
    print(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
