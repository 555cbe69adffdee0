"""The push's end in the cost (issue 37.2): a rollout's costs stop where the object crosses the arrival radius, and
the rest point of the release (the braking distance v^2 / 2a along the robot's heading) is scored there."""

import math

import numpy as np
import pytest
import torch

from mobipush.control.push_cost import PushCost, PushCostWeights
from mobipush.control.release import ReleaseStop
from mobipush.errors import InputError


def straight_rollouts() -> torch.Tensor:
    """Two rollouts of six steps towards the goal (1, 0): the first crosses 0.09 m at step 3 (0.95 m), the robot at
    0.4 m/s, the object moving along x at 0.3 m/s; the second stops short at 0.85 m."""
    states = torch.zeros(2, 6, 14)
    states[0, :, 5] = torch.tensor([0.80, 0.85, 0.90, 0.95, 1.00, 1.05])
    states[1, :, 5] = torch.tensor([0.60, 0.65, 0.70, 0.75, 0.80, 0.85])
    states[:, :, 3] = 0.4
    states[:, :, 8] = 0.3
    states[:, :, 12] = states[:, :, 5] - 0.05  # the previous position, for the overshoot term
    return states


def test_the_release_is_scored_where_the_object_first_arrives():
    keep, cost, arrives = ReleaseStop(100.0, 0.09, 1.0).score(straight_rollouts(), torch.tensor([1.0, 0.0]))
    assert keep[0].tolist() == [1, 1, 1, 1, 0, 0] and keep[1].tolist() == [1] * 6
    # rest = 0.95 + 0.4^2 / (2 * 1.0) = 1.03: 3 cm past the goal, 100 per metre
    assert cost[0].tolist() == pytest.approx([0, 0, 0, 3.0, 0, 0], abs=1e-5)
    assert cost[1].abs().sum() == 0 and arrives.tolist() == [True, False]
    # braking at half the deceleration slides twice as far: 0.95 + 0.16 = 1.11
    _, slower, _ = ReleaseStop(100.0, 0.09, 0.5).score(straight_rollouts(), torch.tensor([1.0, 0.0]))
    assert float(slower[0, 3]) == pytest.approx(11.0, abs=1e-4)
    # the slide goes the way the object moves, whatever the robot's heading: sideways, 0.08 m to the side
    turned = straight_rollouts()
    turned[..., 2] = 1.0
    turned[..., 8:10] = torch.tensor([0.0, 0.2])
    _, side, _ = ReleaseStop(100.0, 0.09, 1.0).score(turned, torch.tensor([1.0, 0.0]))
    assert float(side[0, 3]) == pytest.approx(100 * math.hypot(0.05, 0.08), abs=1e-4)
    # an object at rest does not slide
    still = straight_rollouts()
    still[..., 8:10] = 0.0
    _, resting, _ = ReleaseStop(100.0, 0.09, 1.0).score(still, torch.tensor([1.0, 0.0]))
    assert float(resting[0, 3]) == pytest.approx(5.0, abs=1e-4)
    for bad in ({"weight": 0.0}, {"radius": -0.1}, {"decel": float("nan")}):
        with pytest.raises(InputError, match=next(iter(bad))):
            ReleaseStop(**{"weight": 100.0, "radius": 0.09, "decel": 1.0, **bad})


def test_the_cost_ends_at_arrival_for_point_goals_only():
    states, actions = straight_rollouts(), torch.zeros(2, 6, 2)
    plain = PushCost((1.0, 0.0), PushCostWeights())
    released = PushCost((1.0, 0.0), PushCostWeights(), release=ReleaseStop(100.0, 0.09, 1.0))
    base_running, base_terminal = plain.running_cost(states, actions), plain.terminal_cost(states[:, -1])
    running, terminal = released.running_cost(states, actions), released.terminal_cost(states[:, -1])
    torch.testing.assert_close(running[0, :4] - base_running[0, :4], torch.tensor([0, 0, 0, 3.0]))
    assert running[0, 4:].abs().sum() == 0  # nothing counts after the push has ended
    torch.testing.assert_close(running[1], base_running[1])  # a rollout that never arrives is scored as before
    assert float(terminal[0]) == 0 and float(terminal[1]) == pytest.approx(float(base_terminal[1]))
    assert released.sample_breakdown(0)["release"] == pytest.approx(3.0)
    # one step's states (no horizon) and pose goals keep the plain cost
    torch.testing.assert_close(released.running_cost(states[:, 0], actions[:, 0]), plain.running_cost(states[:, 0],
                                                                                                     actions[:, 0]))
    pose = PushCost((1.0, 0.0, 0.3), PushCostWeights(), release=ReleaseStop(100.0, 0.09, 1.0))
    plain_pose = PushCost((1.0, 0.0, 0.3), PushCostWeights())
    torch.testing.assert_close(pose.running_cost(states, actions), plain_pose.running_cost(states, actions))


def test_the_controller_releases_at_its_arrival_radius_and_its_profiles_deceleration():
    from mobipush.control.mppi import MPPIConfig
    from mobipush.control.pushing import PushingConfig, PushingMPPI
    from mobipush.core.state import PushState
    from mobipush.models import default_model

    model = default_model()
    with pytest.raises(InputError, match="c_release=-1"):
        PushCostWeights(c_release=-1.0)
    assert PushingMPPI(model, MPPIConfig(samples=16)).cost.release == ReleaseStop(50.0, 0.09, 1.0)  # the default
    thesis_cost = PushingConfig(weights=PushCostWeights(c_release=0.0))
    assert PushingMPPI(model, MPPIConfig(samples=16), thesis_cost).cost.release is None
    weights = PushCostWeights(c_release=150.0)
    real = PushingMPPI(model, MPPIConfig(samples=16), PushingConfig(weights=weights, limits="real",
                                                                     arrival_radius=0.03))
    assert real.cost.release == ReleaseStop(150.0, 0.03, 0.5)
    endless = PushingMPPI(model, MPPIConfig(samples=16), PushingConfig(weights=weights, arrival_radius=0.0))
    assert endless.cost.release is None  # no arrival, no release
    command = real.act(PushState.from_poses(np.array([-0.66, 0.0, 0.0, 0.0, 0.0]), np.zeros(6)), np.array([3.0, 0.0]))
    assert np.isfinite(command).all() and 0 <= command[0] <= 0.3
