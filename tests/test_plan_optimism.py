"""benchmarks/plan_optimism.py: the plan-optimism bookkeeping by hand, and its checks of bad input."""

import pytest
from conftest import load_benchmark

optimism = load_benchmark("plan_optimism")


def test_optimism_by_band_by_hand():
    now = [0.30, 0.25, 0.15, 0.10, 0.05]
    predicted = [0.20, 0.20, 0.10, 0.05, 0.02]
    realized = [0.30, 0.25, 0.15, 0.10, 0.05, 0.04, 0.03]
    rows = optimism.optimism_by_band(now, predicted, realized, ahead=2)
    assert [r["band"] for r in rows] == [[0.2, 0.4], [0.09, 0.2], [0.0, 0.09]]
    assert [r["plans"] for r in rows] == [2, 2, 1]
    # plan 0 predicted 0.20 two steps on, the object was at 0.15: 5 cm better than promised (negative optimism)
    assert [r["optimism"] for r in rows] == pytest.approx([-0.075, -0.03, 0.01])
    assert [r["progress"] for r in rows] == pytest.approx([0.15, 0.08, 0.02])
    # plans too close to the push's end to be checked are left out
    later = optimism.optimism_by_band(now, predicted, realized, ahead=3)
    assert [r["plans"] for r in later] == [2, 2]


def test_summary_pools_pushes_weighted_by_their_plans():
    one = {"now": [0.3], "predicted": [0.2], "realized": [0.3, 0.25], "accuracy": 0.05, "stop_reason": "arrived"}
    two = {"now": [0.3, 0.3], "predicted": [0.2, 0.2], "realized": [0.3, 0.3, 0.15], "accuracy": 0.11,
           "stop_reason": "stalled"}
    summary = optimism.summarize([one, two], ahead=1)
    assert summary["stalled"] == 1 and summary["accuracy"] == pytest.approx(0.08)
    (band,) = summary["bands"]  # optimism +0.05 (one plan) and +0.10, +(-0.05) (two plans): mean of three
    assert band["plans"] == 3 and band["optimism"] == pytest.approx((0.05 + 0.10 - 0.05) / 3)


def test_bad_input_is_named_before_any_push():
    with pytest.raises(SystemExit, match="c5_overshoot"):
        optimism.main(["--weight", "c5_overshoot=lots"])
    with pytest.raises(SystemExit, match="lacks"):
        optimism.main(["--weight", "no_such_weight=1"])
    with pytest.raises(SystemExit, match="MPPIConfig lacks"):
        optimism.main(["--mppi", "lambda=1"])
    with pytest.raises(SystemExit, match="temperature"):
        optimism.main(["--mppi", "temperature=-1"])
    with pytest.raises(SystemExit, match="--ahead 40"):
        optimism.main(["--ahead", "40"])
