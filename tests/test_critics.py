"""The pushing cost as named critics: switching terms by name, the corridor's swaps, and each term's share of the
chosen plan in the diagnostics and the records."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from mobipush.control.critics import CRITIC_NAMES, critic_overrides, replaced
from mobipush.control.push_cost import PushCost, PushCostWeights, free_critics
from mobipush.errors import InputError


def rollouts(k: int = 64, horizon: int = 20, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """Random rollout states ``(K, T, 14)`` near a push along x and commands ``(K, T, 2)``."""
    g = torch.Generator().manual_seed(seed)
    states = torch.zeros(k, horizon, 14)
    states[..., 0:2] = torch.rand(k, horizon, 2, generator=g) * 2.0  # robot x, y
    states[..., 2] = torch.randn(k, horizon, generator=g)  # robot heading
    states[..., 5:7] = states[..., 0:2] + torch.tensor([0.6, 0.0]) + 0.3 * torch.randn(k, horizon, 2, generator=g)
    states[..., 7] = torch.randn(k, horizon, generator=g)
    states[..., 11] = 1e-3 * torch.rand(k, horizon, generator=g)  # variance
    states[..., 12:14] = states[..., 5:7] - 0.05
    actions = torch.rand(k, horizon, 2, generator=g) * torch.tensor([0.9, 1.4]) - torch.tensor([0.0, 0.7])
    return states, actions


def test_the_free_cost_lists_the_thesis_terms_by_name_in_order():
    running, terminal = free_critics(PushCostWeights())
    assert [c.name for c in running] == ["distance", "speed", "turn_rate", "variance", "angle", "overshoot",
                                         "off_bumper", "relative_angle", "centre", "lead"]
    assert [c.name for c in terminal] == ["terminal", "heading"]  # the final heading counts for pose goals only
    assert {c.name: c.weight for c in running}["variance"] == 1e3  # C3, from the weights
    assert set(CRITIC_NAMES) >= {c.name for c in running + terminal}


def test_a_critic_switched_off_by_name_is_the_cost_without_it_bit_for_bit():
    states, actions = rollouts()
    goal = (3.0, 0.5)
    off = PushCost(goal, PushCostWeights(disabled=("variance", "terminal")))
    zero = PushCost(goal, PushCostWeights(c3_variance=0.0, c8_terminal=0.0))
    on = PushCost(goal)
    assert "variance" not in off.terms(states, actions) and "variance" in on.terms(states, actions)
    assert torch.equal(off.running_cost(states, actions), zero.running_cost(states, actions))
    assert not torch.equal(off.running_cost(states, actions), on.running_cost(states, actions))
    assert float(off.terminal_cost(states[:, -1]).abs().max()) == 0.0


def test_unknown_critics_and_bad_tables_are_refused_by_name():
    with pytest.raises(InputError, match="no critic named nope"):
        PushCostWeights(disabled=("nope",))
    with pytest.raises(InputError, match="critic 'nope' unknown"):
        critic_overrides({"nope": {"weight": 1.0}})
    with pytest.raises(InputError, match="critic angle: give a table"):
        critic_overrides({"angle": {"weigth": 1.0}})
    with pytest.raises(InputError, match="weight=-1"):
        critic_overrides({"angle": {"weight": -1}})
    with pytest.raises(InputError, match="enabled='no'"):
        critic_overrides({"angle": {"enabled": "no"}})
    with pytest.raises(InputError, match="no weight to set in free space"):
        critic_overrides({"collision": {"weight": 5.0}})
    with pytest.raises(InputError, match="no weight to set between obstacles"):
        critic_overrides({"angle": {"weight": 5.0}}, between_obstacles=True)


def test_critic_tables_name_the_weights_they_set_in_free_space_and_between_obstacles():
    free = critic_overrides({"distance": {"weight": 3.0}, "variance": {"enabled": False}, "angle": {"weight": 7}})
    assert free == ({"c_distance": 3.0, "c4_angle": 7.0}, {}, ("variance",))
    corridor = critic_overrides({"distance": {"weight": 3.0}, "collision": {"weight": 50}}, between_obstacles=True)
    assert corridor == ({}, {"path_distance": 3.0, "collision": 50.0}, ())


def test_the_registry_takes_critics_by_name_and_records_the_weights_they_set():
    from mobipush.registry import ControllerError, ControllerRequest, default_registry

    registry = default_registry(plugins=False)
    request = ControllerRequest(samples=16, options={"critics": {"variance": {"weight": 0.0},
                                                                 "overshoot": {"enabled": False}}})
    settings = registry.settings("mppi", request)
    assert settings["pushing"]["weights"]["c3_variance"] == 0.0
    assert settings["pushing"]["weights"]["disabled"] == ["overshoot"]
    controller = registry.build("mppi", request)
    assert "overshoot" not in [c.name for c in controller.cost.critics if c.active]
    plain = registry.settings("mppi", ControllerRequest(samples=16))
    assert "disabled" not in plain["pushing"]["weights"]  # as records made before critics could be switched off
    with pytest.raises(ControllerError, match="critics: critic 'speeed' unknown"):
        registry.settings("mppi", ControllerRequest(options={"critics": {"speeed": {"weight": 1}}}))


def test_replaced_swaps_in_place_and_appends_new_names():
    running, _ = free_critics(PushCostWeights())
    from mobipush.control.critics import Centring, GoalDistance

    swapped = replaced(running, (GoalDistance(2.0), Centring(4.0, half_width=0.2)))
    names = [c.name for c in swapped]
    assert names == [c.name for c in running]  # both names exist: swapped where they were
    assert swapped[0].weight == 2.0 and swapped[names.index("centre")].weight == 4.0
    extra = replaced(running[:2], (Centring(1.0),))
    assert [c.name for c in extra] == ["distance", "speed", "centre"]


def test_the_corridor_swaps_distance_and_angle_and_adds_its_terms():
    from mobipush.control.corridor_cost import CorridorWeights, corridor_cost
    from mobipush.planning.corridor import build_corridor
    from mobipush.planning.costmap import Costmap, InflationConfig
    from mobipush.planning.grid import GridSpec
    from mobipush.planning.voronoi import plan_path

    room = GridSpec((0.0, 0.0), 0.05, (40, 60))  # 3 x 2 m, its border a wall
    block = SimpleNamespace(center=(1.5, 0.6), size=(0.6, 1.2), yaw=0.0)
    costmap = Costmap.from_rectangles(room, [block], InflationConfig(0.1, 0.3, 3.0))
    goal = (2.7, 0.3)
    path = plan_path(costmap, (0.3, 0.3), goal)
    cost = corridor_cost(goal, costmap, build_corridor(costmap, path), corridor_weights=CorridorWeights(inflation=1.0))
    names = [c.name for c in cost.critics]
    assert names == ["distance", "speed", "turn_rate", "variance", "angle", "overshoot", "off_bumper",
                     "relative_angle", "centre", "lead", "robot_corridor", "object_corridor", "collision", "inflation"]
    assert type(cost.critics[0]).__name__ == "PathDistance" and type(cost.critics[4]).__name__ == "PathAngle"
    assert [type(c).__name__ for c in cost.terminal_critics] == ["PathTerminal"]
    with pytest.raises(InputError, match="made for one goal"):
        cost.set_goal((1.0, 1.0))
    cost.set_goal(goal)  # its own goal again is fine


def test_the_chosen_plans_terms_add_up_to_its_cost_and_the_record_keeps_their_shares():
    from mobipush.core.state import PushState
    from mobipush.registry import ControllerRequest, default_registry

    controller = default_registry(plugins=False).build("mppi", ControllerRequest(samples=64))
    controller.reset(seed=3)
    state = PushState.from_poses(np.array([-0.66, 0.0, 0.0, 0.2, 0.0]), np.zeros(6), time=0.1)
    controller.act(state, (3.0, 1.0))
    terms = controller.diagnostics.cost_terms
    step = controller.engine.last
    best = int(torch.argmax(step.weights))
    assert set(terms) == {"distance", "turn_rate", "variance", "angle", "overshoot", "off_bumper",
                          "relative_angle", "terminal", "release"}  # the active ones (C1 = 0, no centring term)
    assert terms["release"] == 0  # 3.2 m out, no plan arrives within the 2 s horizon: its terminal cost counts
    assert sum(terms.values()) == pytest.approx(float(step.costs[best]), rel=1e-4)
    assert terms["distance"] > 0 and terms["terminal"] == pytest.approx(20.0 * math.hypot(
        *(np.array([3.0, 1.0]) - step.states[best, -1, 5:7].numpy())), rel=1e-5)
    shares = controller.episode_report()["cost_shares"]
    assert sum(shares.values()) == pytest.approx(1.0, abs=1e-4) and shares["distance"] > shares["variance"]
    controller.reset(seed=3)
    assert controller.diagnostics.cost_terms is None and controller.episode_report() == {"cost_shares": {}}


def test_an_invalid_plan_reports_no_cost_terms():
    from mobipush.control.mppi import MPPIConfig
    from mobipush.control.pushing import PushingMPPI
    from mobipush.core.state import PushState
    from mobipush.models import GaussianEnsemble

    model = GaussianEnsemble().eval()
    with torch.no_grad():
        model.weights[-1].fill_(float("nan"))
    controller = PushingMPPI(model, MPPIConfig(samples=16))
    controller.reset(seed=0)
    state = PushState.from_poses(np.array([-0.66, 0.0, 0.0, 0.2, 0.0]), np.zeros(6), time=0.1)
    with pytest.warns(RuntimeWarning):
        command = controller.act(state, (3.0, 0.0))
    assert np.array_equal(command, np.zeros(2)) and controller.diagnostics.cost_terms is None
    assert controller.episode_report() == {"cost_shares": {}, "matmul_dtype": "float32"}  # it planned, in vain


def test_the_sample_breakdown_reads_the_scored_terms_as_a_fresh_breakdown_computes_them():
    states, actions = rollouts(k=32)
    cost = PushCost((3.0, 0.5))
    assert cost.sample_breakdown(0) == {}  # nothing scored yet
    total = cost.running_cost(states, actions).sum(dim=1) + cost.terminal_cost(states[:, -1])
    for index in (0, 7, 31):
        kept = cost.sample_breakdown(index)
        fresh = cost.breakdown(states[index], actions[index])
        assert kept.keys() == fresh.keys() and all(kept[k] == pytest.approx(fresh[k], rel=1e-5) for k in kept)
        assert sum(kept.values()) == pytest.approx(float(total[index]), rel=1e-5)
