"""One shell for every controller: the checks, the clipping and the diagnostics written once; capabilities asked with
isinstance; controllers report their own settings."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from mobipush.control.shell import ControllerShell
from mobipush.core.protocols import BatchesEpisodes, PlansAhead, ReportsEpisode, ReportsSettings, UsesCorridor
from mobipush.core.state import PushState
from mobipush.errors import InputError
from mobipush.registry import ControllerRequest, default_registry

GOOD = PushState.from_poses(np.array([-0.66, 0.0, 0.0, 0.2, 0.0]), np.zeros(6), time=0.1)


class Reckless(ControllerShell):
    """Decides far beyond the limits, and counts what it was asked."""

    def __init__(self):
        super().__init__("sim")
        self.decisions = 0
        self.unusable = 0
        self.restarts: list[int | None] = []

    def decide(self, state, robot, obj, goal):
        self.decisions += 1
        return np.array([5.0, -9.0])

    def unusable_state(self):
        self.unusable += 1

    def restart(self, seed):
        self.restarts.append(seed)


def test_the_shell_clips_gates_and_keeps_the_diagnostics_for_the_decision():
    controller = Reckless()
    controller.reset(seed=4)
    assert controller.restarts == [4]
    command = controller.act(GOOD, (3.0, 0.0))
    assert command.tolist() == [controller.limits.v_max, -controller.limits.omega_max]  # clipped
    bad = PushState.from_poses(np.full(5, np.nan), np.zeros(6), time=0.2)
    with pytest.warns(RuntimeWarning, match="Reckless: state is NaN"):
        assert controller.act(bad, (3.0, 0.0)).tolist() == [0.0, 0.0]
    assert controller.decisions == 1 and controller.unusable == 1 and "NaN" in controller.last_warning
    controller.act(GOOD, (3.0, 0.0))
    assert controller.last_warning is None  # a usable state clears it
    with pytest.raises(InputError, match="goal"):
        controller.act(GOOD, (float("nan"), 0.0))
    controller.reset()
    assert controller.restarts == [4, None] and controller.diagnostics.warning is None


def test_zero_is_inside_every_limit_profile():
    from mobipush.spec.robot import LimitProfile

    with pytest.raises(ValueError, match="v_min <= 0 <= v_max"):
        LimitProfile("creep", v_min=0.1, v_max=0.5, omega_max=0.5, accel_max=1.0, angular_accel_max=1.0)


@pytest.mark.parametrize("name", ["mppi", "adaptive", "sac", "navigation", "random"])
def test_every_builtin_controller_acts_through_the_shell_and_reports_its_settings(name):
    registry = default_registry(plugins=False)
    request = ControllerRequest(samples=16)
    controller = registry.build(name, request)
    assert isinstance(controller, ControllerShell) and isinstance(controller, ReportsSettings)
    own = controller.settings()
    recorded = registry.settings(name, request)
    own = json.loads(json.dumps(own))
    for key, value in own.items():  # the record is the controller's own with the request's facts merged in
        assert ({k: recorded[key][k] for k in value} if isinstance(value, dict) else recorded[key]) == value
    assert type(controller).decide is not ControllerShell.decide  # it implements its decision
    assert "act" not in vars(type(controller))  # ... and not the shell around it


def test_capabilities_are_asked_by_protocol():
    registry = default_registry(plugins=False)
    mppi = registry.build("mppi", ControllerRequest(samples=16))
    adaptive = registry.build("adaptive", ControllerRequest())
    assert isinstance(mppi, PlansAhead) and isinstance(mppi, BatchesEpisodes) and isinstance(mppi, ReportsEpisode)
    assert not isinstance(adaptive, PlansAhead) and not isinstance(adaptive, BatchesEpisodes)
    assert not isinstance(adaptive, UsesCorridor)
    mppi.reset(seed=0)
    assert mppi.plan_summary() == {} and mppi.planned_path() is None and mppi.sampled_object_paths(3) is None
    mppi.act(GOOD, (3.0, 0.0))
    summary = mppi.plan_summary()
    assert summary["best_cost"] <= summary["mean_cost"] and 1.0 <= summary["effective_samples"] <= 16.0
    assert summary["cost.distance"] == mppi.diagnostics.cost_terms["distance"]
    horizon = mppi.config.horizon  # 30: 3 s ahead
    assert mppi.planned_path().shape == (horizon, 4) and mppi.sampled_object_paths(3).shape == (3, horizon, 2)


def test_between_obstacles_both_baselines_say_which_corridor_they_follow():
    registry = default_registry(plugins=False)
    for name in ("mppi", "adaptive"):
        controller = registry.build(name, ControllerRequest(samples=16, scene="clutter-turn"))
        assert isinstance(controller, UsesCorridor) and controller.corridor is None  # before the first plan
        controller.reset(seed=0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            controller.act(GOOD, (7.5, 3.5))
        assert controller.corridor is not None
        settings = registry.settings(name, ControllerRequest(samples=16, scene="clutter-turn"))
        assert settings["corridor"]["scene"] == "clutter-turn" and settings["corridor"]["replan_margin"] == 1.0
