"""benchmarks/search_adaptive.py: the distance to the thesis's Krivic row by hand, and a tiny resumable search."""

import json
import math
import signal
from pathlib import Path

import pytest
from conftest import load_benchmark

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def search():
    return load_benchmark("search_adaptive")


def test_distance_to_the_krivic_row_by_hand(search):
    meets = {g: {"success": s, "accuracy": a, "time": t} for g, (s, a, t) in search.THESIS_KRIVIC.items()}
    assert search.distance_to_row(meets) == 0.0  # the thesis's own row (0.90 success at (2, 1))
    meets[(2.0, 1.0)] = {"success": 1.0, "accuracy": 0.1, "time": 5.0}  # better than the row counts 0 too
    assert search.distance_to_row(meets) == 0.0
    worse = dict(meets)
    # (3, 0): accuracy 0.22 is 100 % over 0.11, time 8.3 * 1.5 is 50 % over, half the episodes fail (1.0 - 0.5)
    worse[(3.0, 0.0)] = {"success": 0.5, "accuracy": 0.22, "time": 8.3 * 1.5}
    worse[(4.0, 2.0)] = {"success": 0.0, "accuracy": math.nan, "time": math.nan}  # none: 2 * 0.97 + 2 + 2
    assert search.distance_to_row(worse) == pytest.approx(1.0 + 0.5 + 1.0 + 1.94 + 4.0)
    options = search.adaptive_options(search.DEFAULTS)
    from mobipush.control.adaptive import HAND_TUNED, AdaptiveConfig

    assert AdaptiveConfig(**options) == AdaptiveConfig(**HAND_TUNED)  # trial 0 is the controller before the search


def test_the_shipped_adaptive_defaults_are_the_searchs_best_trial(search):
    from mobipush.control.adaptive import AdaptiveConfig

    record = json.loads((ROOT / "results" / "adaptive-search" / "search.json").read_text())
    best = search.adaptive_options(record["best"]["settings"])
    shipped = AdaptiveConfig()
    for name, value in best.items():
        if name == "prior":
            assert shipped.prior.kappa0 == pytest.approx(value.kappa0, rel=5e-3)
            assert shipped.prior.strength == pytest.approx(value.strength, rel=5e-3)
        else:  # three significant digits
            assert getattr(shipped, name) == pytest.approx(value, rel=5e-3), name


def test_a_tiny_search_scores_trials_and_resumes(search, tmp_path):
    args = ["--out", str(tmp_path), "--goals", "3,0", "--seeds", "3000-3001", "--workers", "1"]
    handler = signal.getsignal(signal.SIGTERM)
    first = search.main([*args, "--trials", "1"])
    assert signal.getsignal(signal.SIGTERM) is handler  # main() leaves the caller's signal handlers alone
    (trial,) = first["trials"]
    assert trial["state"] == "COMPLETE" and trial["settings"]["k_contact"] == 0.0  # the defaults go first
    figures = trial["figures"]["[3.0, 0.0]"]
    assert figures["success"] in (0.0, 1.0) and trial["score"] >= 0.0
    again = search.main([*args, "--trials", "2"])
    assert len(again["trials"]) == 2 and again["trials"][0] == first["trials"][0]
    assert json.loads((tmp_path / "search.json").read_text())["best"]["score"] <= trial["score"]
