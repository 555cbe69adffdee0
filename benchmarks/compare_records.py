"""Compare the episode records of two suite folders: which episodes are identical, which differ and by how much.

    python benchmarks/compare_records.py NEW_DIR results/free
    python benchmarks/compare_records.py NEW_DIR OLD_DIR --all-fields   # every field but provenance and report

Used to show that a restructuring keeps results: rerun a subset of a committed suite into NEW_DIR
(``mobipush bench --suite free --seeds 5 --out NEW_DIR``) and compare it with the committed records (a group's
member folders too: every ``episodes/`` below the folder). ``--all-fields`` compares whole records, trajectories and
controller settings included, all but the provenance (commit, dirty tree) and the ``controller_report``.
Exit status 1 when any shared episode differs.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

METRICS = ("success", "accuracy", "time", "stop_reason", "steps", "path_length_object", "path_length_robot")


IGNORED = ("provenance", "controller_report")
"""What ``--all-fields`` leaves out: who made a record, and what its controller reported about the push."""


def compare(new: Path, reference: Path, all_fields: bool = False) -> dict:
    same, differ, missing, worst = 0, [], 0, 0.0
    for file in sorted(new.rglob("episodes/*.json")):
        other = reference / file.relative_to(new)
        if not other.is_file():
            missing += 1
            continue
        a, b = json.loads(file.read_text()), json.loads(other.read_text())
        keys = sorted((set(a) | set(b)) - set(IGNORED)) if all_fields else METRICS
        changed = {k: (a.get(k), b.get(k)) for k in keys if a.get(k) != b.get(k)}
        if changed:
            differ.append((file.stem, changed))
            worst = max(worst, abs(a["accuracy"] - b["accuracy"]))
            changed = {k: v if k in METRICS else "differs" for k, v in changed.items()}
        else:
            same += 1
    return {"identical": same, "different": len(differ), "not_in_reference": missing,
            "worst_accuracy_difference_m": worst, "first_differences": differ[:5]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("new", type=Path)
    parser.add_argument("reference", type=Path)
    parser.add_argument("--all-fields", action="store_true", help="compare whole records (see above)")
    args = parser.parse_args()
    result = compare(args.new, args.reference, args.all_fields)
    print(json.dumps(result, indent=2))
    sys.exit(1 if result["different"] else 0)


if __name__ == "__main__":
    main()
