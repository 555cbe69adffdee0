"""Slow end-to-end checks, left out of the default run: ``python -m pytest -m expensive``."""


import pytest

from mobipush.core.assets import asset_path

DATA = asset_path("datasets/box-sim")


@pytest.mark.expensive
def test_retraining_the_default_model_meets_the_accuracy_goals(tmp_path):
    from mobipush.models.workflow import train_model

    _, result, metrics = train_model(DATA, tmp_path / "model", "pe-ensemble")
    assert not result.interrupted
    assert metrics.position_error_mm[-1] <= 10.0 and metrics.angle_error_deg[-1] <= 1.5
    assert 0.85 <= metrics.coverage <= 0.99


@pytest.mark.expensive
@pytest.mark.parametrize("goal", [(3.0, 0.0), (2.0, 1.0), (4.0, 2.0), (5.5, 2.0), (3.0, -1.0), (3.0, -1.5)])
def test_controller_succeeds_on_thesis_goal_over_seeds(goal):
    from mobipush.experiments import run_episode
    from mobipush.registry import make_controller

    controller = make_controller("mppi")  # built once; every episode reseeds it
    results = [run_episode(controller, goal, s) for s in range(5)]
    assert sum(r.success for r in results) >= 4
    assert sum(r.accuracy for r in results) / len(results) < 0.3
