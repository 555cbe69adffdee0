"""Compare the episode records of two suite folders: which episodes are identical, which differ and by how much.

    python benchmarks/compare_records.py NEW_DIR results/free

Used to show that a restructuring keeps results: rerun a subset of a committed suite into NEW_DIR
(``mobipush bench --suite free --seeds 5 --out NEW_DIR``) and compare it with the committed records.
Exit status 1 when any shared episode differs.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

METRICS = ("success", "accuracy", "time", "stop_reason", "steps", "path_length_object", "path_length_robot")


def compare(new: Path, reference: Path) -> dict:
    same, differ, missing, worst = 0, [], 0, 0.0
    for file in sorted((new / "episodes").glob("*.json")):
        other = reference / "episodes" / file.name
        if not other.is_file():
            missing += 1
            continue
        a, b = json.loads(file.read_text()), json.loads(other.read_text())
        changed = {k: (a[k], b[k]) for k in METRICS if a[k] != b[k]}
        if changed:
            differ.append((file.stem, changed))
            worst = max(worst, abs(a["accuracy"] - b["accuracy"]))
        else:
            same += 1
    return {"identical": same, "different": len(differ), "not_in_reference": missing,
            "worst_accuracy_difference_m": worst, "first_differences": differ[:5]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("new", type=Path)
    parser.add_argument("reference", type=Path)
    args = parser.parse_args()
    result = compare(args.new, args.reference)
    print(json.dumps(result, indent=2))
    sys.exit(1 if result["different"] else 0)


if __name__ == "__main__":
    main()
