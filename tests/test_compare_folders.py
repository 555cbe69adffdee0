"""`mobipush compare`: pairing two suite folders on (object, goal, seed), by hand-made records."""

import json

import pytest
from _cli import run_cli

from mobipush.errors import InputError
from mobipush.experiments.compare import compare_folders


def _folder(root, name, rows):
    folder = root / name
    (folder / "episodes").mkdir(parents=True)
    for seed, (success, accuracy) in enumerate(rows):
        record = {"controller": "mppi", "object": "cylinder", "goal": [3.0, 0.0], "seed": seed, "success": success,
                  "accuracy": accuracy, "provenance": {"git_commit": name}}
        (folder / "episodes" / f"{seed}.json").write_text(json.dumps(record))
    return folder


def test_pairs_on_seeds_and_counts_accuracy_where_both_succeeded(tmp_path):
    first = _folder(tmp_path, "a", [(True, 0.10), (False, 2.0), (True, 0.20), (True, 0.30)])
    second = _folder(tmp_path, "b", [(True, 0.08), (True, 0.12), (True, 0.15), (False, 1.5)])
    result = compare_folders(first, second, obj="cylinder")
    assert result["episodes"] == 4 and result["success"] == [0.75, 0.75] and result["success_difference"] == 0.0
    assert result["pairs"] == 2  # seeds 0 and 2
    assert result["accuracy_difference"] == pytest.approx(((0.08 - 0.10) + (0.15 - 0.20)) / 2)
    assert result["commits"] == [["a"], ["b"]]
    with pytest.raises(InputError, match="no mppi episodes of box"):
        compare_folders(first, second, obj="box")
    proc = run_cli("compare", str(first), str(second), "--obj", "cylinder", "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["pairs"] == 2
    (second / "episodes" / "9.json").write_text("{not json")
    refused = run_cli("compare", str(first), str(second))
    assert refused.returncode == 2 and "9.json is corrupt" in refused.stderr
