"""Scoring a sample by its ensemble members' costs (issue 37.4): ``each-member`` rollouts, the engine's scenario
cost (the worst member's, or their mean), and the pushing MPPI planning with them."""

import math

import numpy as np
import pytest
import torch

from mobipush.control.mppi import MPPI, MPPIConfig, MPPIConfigError
from mobipush.control.push_dynamics import OBJECT, ROBOT, VARIANCE, PushRollout, member_mean, rollout_state
from mobipush.control.pushing import PushingConfig, PushingMPPI
from mobipush.errors import InputError
from mobipush.models import default_model


@pytest.fixture(scope="module")
def model():
    return default_model()


def start_state() -> torch.Tensor:
    return torch.tensor(rollout_state(np.array([-0.66, 0.05, 0.1, 0.3, 0.1]), np.zeros(6)), dtype=torch.float32)


def test_each_member_rolls_every_sample_out_under_each_member_from_its_own_states(model):
    actions = (torch.rand(4, 15, 2, generator=torch.Generator().manual_seed(3)) * torch.tensor([0.6, 0.8])
               + torch.tensor([0.1, -0.4]))
    x0 = start_state()
    with torch.no_grad():
        each = PushRollout(model, matmul_dtype="float32", propagation="each-member")
        states = each.rollout(x0, actions)
        # "members" propagation: row r follows member r mod 3, so row 3 k + m is sample k under member m
        spread = PushRollout(model, matmul_dtype="float32", propagation="members").rollout(
            x0, actions.repeat_interleave(3, dim=0))
        mean = PushRollout(model, matmul_dtype="float32").rollout(x0, actions)
    assert each.scenarios == 3 and states.shape == (12, 15, 14)
    for m in range(3):
        rows = states[m * 4:(m + 1) * 4]
        torch.testing.assert_close(rows[..., ROBOT], mean[..., ROBOT], atol=0, rtol=0)  # the robot is no member's
        # float32 GEMMs of other row counts round differently in the last bits (the moment test measures 8e-5)
        torch.testing.assert_close(rows[..., OBJECT], spread[m::3, :, OBJECT], atol=1e-4, rtol=0)
    assert float((states[0:4, -1, 5:7] - states[4:8, -1, 5:7]).abs().max()) > 1e-3  # the members disagree
    # the variance is the members' mixture variance (eq 3.5): from one shared start, the mean propagation's
    torch.testing.assert_close(states[0:4, 0, VARIANCE], mean[:, 0, VARIANCE], atol=1e-7, rtol=1e-4)
    assert torch.equal(states[0:4, :, VARIANCE], states[8:12, :, VARIANCE])  # one variance per sample
    # and later, with the members apart, it holds their disagreement: more than the mean rollout sees
    assert float(states[0:4, -1, VARIANCE].mean()) > float(mean[:, -1, VARIANCE].mean())


def test_member_mean_averages_positions_and_headings_on_the_circle():
    states = torch.zeros(4, 1, 14)  # two scenarios of two samples, rows s K + k
    states[:, 0, 5] = torch.tensor([1.0, 2.0, 3.0, 6.0])
    states[:, 0, 7] = torch.tensor([3.1, 0.2, -3.1, 0.4])  # sample 0's headings straddle +-pi
    mean = member_mean(states, 2)
    assert mean.shape == (2, 1, 14)
    assert mean[:, 0, 5].tolist() == [2.0, 4.0]
    assert abs(abs(float(mean[0, 0, 7])) - math.pi) < 1e-6  # not 0, the arithmetic mean
    assert float(mean[1, 0, 7]) == pytest.approx(0.3, abs=1e-6)
    assert member_mean(states, 1) is states


class TwoScenarios:
    """A 1-D integrator seen two ways: scenario 0 moves as commanded, scenario 1 twice as far."""

    def rollout(self, x0, actions):
        path = actions.cumsum(dim=1)
        return torch.cat([x0 + path, x0 + 2.0 * path])


def test_the_engine_scores_a_sample_by_its_worst_or_mean_scenario():
    config = MPPIConfig(samples=5, horizon=2, temperature=1.0, noise_sigma=(1.0,), smoothing_window=0,
                        dtype="float64")

    def running(states, actions):
        return ((states - 1.0) ** 2).sum(-1)

    for how in ("worst", "mean"):
        engine = MPPI(TwoScenarios(), running, None, [-5.0], [5.0], config, scenario_cost=how)
        step = engine.step(np.array([0.0]))
        path = step.actions[..., 0].cumsum(dim=1)
        by_hand = torch.stack([((path - 1.0) ** 2).sum(1), ((2.0 * path - 1.0) ** 2).sum(1)])
        torch.testing.assert_close(engine.scenario_costs, by_hand)
        expected = by_hand.amax(dim=0) if how == "worst" else by_hand.mean(dim=0)
        torch.testing.assert_close(step.costs, expected)
        assert step.states.shape == (10, 2, 1)
    with pytest.raises(MPPIConfigError, match="scenario_cost='best'"):
        MPPI(TwoScenarios(), running, None, [-5.0], [5.0], config, scenario_cost="best")

    class ThreeRows:
        def rollout(self, x0, actions):
            return x0 + actions[:3].cumsum(dim=1)

    with pytest.raises(InputError, match="3 trajectories for 5 samples"):
        MPPI(ThreeRows(), running, None, [-5.0], [5.0], config).step(np.array([0.0]))


def test_the_pushing_mppi_plans_with_its_worst_member_and_records_the_setting(model):
    from mobipush.experiments import run_episode

    with pytest.raises(InputError, match="member_cost='best'"):
        PushingConfig(propagation="each-member", member_cost="best")
    controller = PushingMPPI(model, MPPIConfig(samples=64, seed=3), PushingConfig(propagation="each-member"))
    assert controller.settings()["pushing"]["member_cost"] == "worst"
    assert "member_cost" not in PushingMPPI(model, MPPIConfig(samples=64)).settings()["pushing"]  # records as before
    result = run_episode(controller, (3.0, 0.0), 3001, name="mppi")
    assert result.success and result.accuracy < 0.1, (result.stop_reason, result.accuracy)
    assert controller.planned_path().shape == (20, 4)  # the chosen sample's mean over its members
    assert controller.sampled_object_paths(5).shape == (5, 20, 2)
    shares = controller.episode_report()["cost_shares"]  # the worst member's terms make up its whole cost
    assert shares and sum(shares.values()) == pytest.approx(1.0, abs=1e-3)


def test_batched_each_member_plans_equal_the_plans_made_alone(model):
    from mobipush.control.batched import BatchedPlanner
    from mobipush.core.state import PushState

    def controllers():
        return [PushingMPPI(model, MPPIConfig(samples=64, seed=s), PushingConfig(propagation="each-member"))
                for s in (1, 2)]

    robot = np.array([-0.66, 0.05, 0.1, 0.3, 0.0])
    states = [PushState.from_poses(robot, np.zeros(6)),
              PushState.from_poses(robot + [0.0, 0.1, 0.0, 0.0, 0.0], np.zeros(6))]
    goals = [np.array([3.0, 0.0]), np.array([2.0, 1.0])]
    alone = [c.act(s, g) for c, s, g in zip(controllers(), states, goals)]
    planner = BatchedPlanner(controllers())
    together = planner.act([(i, s, g) for i, (s, g) in enumerate(zip(states, goals))])
    for i, command in enumerate(alone):  # K = 64: whole blocks of 32 rows, so bit for bit
        np.testing.assert_array_equal(together[i], command)
