import inspect
import math
import warnings

import numpy as np
import pytest
import torch

from mobipush.control.mppi import MPPIConfig
from mobipush.control.push_cost import PushCost, PushCostWeights
from mobipush.control.pushing import PushingConfig, PushingMPPI
from mobipush.core.state import PushState
from mobipush.experiments import path_length, pushing_time, run_episode
from mobipush.models import default_model

W = PushCostWeights(c1_velocity=0.5, c2_turn_rate=0.25, c3_variance=100.0, c4_angle=2.0, c5_overshoot=7.0,
                    c6_off_bumper=11.0, c7_relative_angle=13.0, c8_terminal=3.0, c_distance=1.5)


def state(robot, obj, variance=0.0, previous=None):
    previous = obj[0:2] if previous is None else previous
    return torch.tensor([*robot, *obj, variance, *previous], dtype=torch.float64)


def test_cost_terms_hand_computed():
    cost = PushCost((3.0, 0.0), W)
    x = state([0.0, 0.0, 0.0, 0.3, 0.2], [0.66, 0.1, 0.2, 0.3, 0.0, 0.0], variance=2e-4, previous=[0.6, 0.1])
    u = torch.tensor([0.3, 0.2], dtype=torch.float64)
    terms = {k: float(v) for k, v in cost.terms(x, u).items()}
    d = math.hypot(3.0 - 0.66, -0.1)
    assert terms["distance"] == pytest.approx(1.5 * d)
    assert terms["speed"] == pytest.approx(0.5 * 0.09) and terms["turn_rate"] == pytest.approx(0.25 * 0.04)
    assert terms["variance"] == pytest.approx(100.0 * 2e-4)
    assert terms["angle"] == pytest.approx(2.0 * abs(0.2 - math.atan2(-0.1, 3.0 - 0.66)))
    assert terms["overshoot"] == 0.0 and terms["off_bumper"] == 0.0 and terms["relative_angle"] == 0.0
    assert float(cost.terminal_cost(x)) == pytest.approx(3.0 * d)
    assert float(cost.running_cost(x, u)) == pytest.approx(sum(terms.values()))


def test_line_heading_ignores_how_far_a_cylinder_has_rolled():
    """heading="line": C4 and C7 take the robot-to-object direction, not the object's angle."""
    from dataclasses import replace

    from mobipush.errors import InputError
    from mobipush.registry import ControllerRequest, default_registry

    weights = replace(W, angle_fade_radius=0.0)
    face, line = PushCost((3.0, 0.0), weights), PushCost((3.0, 0.0), weights, heading="line")
    u = torch.zeros(2, dtype=torch.float64)
    # the object has rolled 2 rad; it sits 0.1 m left of the robot's axis, 0.6 m ahead
    x = state([0.0, 0.0, 0.0, 0.3, 0.0], [0.6, 0.1, 2.0, 0.3, 0.0, 0.0])
    push_line = math.atan2(0.1, 0.6)
    assert float(line.terms(x, u)["angle"]) == pytest.approx(2.0 * abs(push_line - math.atan2(-0.1, 2.4)))
    assert float(face.terms(x, u)["angle"]) == pytest.approx(2.0 * abs(2.0 - math.atan2(-0.1, 2.4)))
    assert float(line.terms(x, u)["relative_angle"]) == 0.0 and float(face.terms(x, u)["relative_angle"]) == 13.0
    with pytest.raises(InputError, match="heading='side'"):
        PushCost((3.0, 0.0), weights, heading="side")
    registry = default_registry(plugins=False)
    assert registry.build("mppi", ControllerRequest(obj="cylinder", samples=8)).cost.heading == "line"
    assert registry.build("mppi", ControllerRequest(obj="box", samples=8)).cost.heading == "face"


def test_angle_term_fades_near_the_goal():
    from dataclasses import replace

    cost = PushCost((1.0, 0.0), replace(W, angle_fade_radius=1.0))
    u = torch.zeros(2, dtype=torch.float64)
    near = state([-0.16, 0.0, 0.0, 0, 0], [0.5, 0.0, 0.3, 0, 0, 0])  # 0.5 m from the goal, heading 0.3 rad off
    assert float(cost.terms(near, u)["angle"]) == pytest.approx(2.0 * 0.3 * 0.5)
    far = state([-1.66, 0.0, 0.0, 0, 0], [-1.0, 0.0, 0.3, 0, 0, 0])
    assert float(cost.terms(far, u)["angle"]) == pytest.approx(2.0 * 0.3)
    off = PushCost((1.0, 0.0), replace(W, angle_fade_radius=0.0))
    assert float(off.terms(near, u)["angle"]) == pytest.approx(2.0 * 0.3)


def test_penalties_hand_computed():
    cost = PushCost((1.0, 0.0), W)
    u = torch.zeros(2, dtype=torch.float64)
    # within 1 m of the goal and moving away from it: overshoot (eq 4.12)
    over = cost.terms(state([0.0] * 5, [1.2, 0.0, 0.0, 0, 0, 0], previous=[1.1, 0.0]), u)
    assert float(over["overshoot"]) == 7.0
    # object 0.4 m to the side of the robot: off the bumper (eq 4.13)
    side = cost.terms(state([0.0] * 5, [0.5, 0.4, 0.0, 0, 0, 0]), u)
    assert float(side["off_bumper"]) == 11.0
    # robot-object angle of 40 deg: beyond the 35 deg bumper arc (eq 4.14)
    turned = cost.terms(state([0.0, 0.0, 0.0, 0, 0], [0.66, 0.0, math.radians(40), 0, 0, 0]), u)
    assert float(turned["relative_angle"]) == 13.0
    # batched over (K, T)
    batch = state([0.0] * 5, [0.66, 0.0, 0.0, 0, 0, 0]).expand(4, 5, 14)
    assert cost.running_cost(batch, torch.zeros(4, 5, 2, dtype=torch.float64)).shape == (4, 5)


def test_centring_term_hand_computed_and_absent_by_default():
    """c_centre * (y / bumper_half_width)^2 on the object's lateral offset in R (a flat plate's term); with the
    default 0 the term is not there at all, so a round bumper's cost is what it was, bit for bit."""
    from dataclasses import replace

    u = torch.zeros(2, dtype=torch.float64)
    # robot at (1, 1) facing +y; object 0.6 m ahead and 0.05 m to the robot's right (y = -0.05 in R)
    x = state([1.0, 1.0, math.pi / 2, 0, 0], [1.05, 1.6, 0.0, 0, 0, 0])
    centred = PushCost((1.0, 3.0), replace(W, c_centre=5.0, bumper_half_width=0.2)).terms(x, u)
    assert float(centred["centre"]) == pytest.approx(5.0 * (0.05 / 0.2) ** 2)
    plain = PushCost((1.0, 3.0), replace(W, bumper_half_width=0.2))
    assert "centre" not in plain.terms(x, u)
    assert float(PushCost((1.0, 3.0), replace(W, c_centre=5.0, bumper_half_width=0.2)).running_cost(x, u)) == \
        pytest.approx(float(plain.running_cost(x, u)) + 5.0 * 0.0625)


def test_plate_lead_draws_the_box_to_the_half_of_the_plate_it_must_turn_to():
    """c_lead * ((y - y_ref) / h)^2 with y_ref = lead * h * clamp(turn / turn_angle, -1, 1): a box that must turn
    right is drawn onto the plate's right half (y < 0 in R), one that must turn left onto its left half, a box
    already heading at the goal to the middle; off (weight 0) the term is not there at all."""
    from dataclasses import replace

    u = torch.zeros(2, dtype=torch.float64)
    lead = replace(W, c_lead=4.0, lead=0.5, lead_turn_angle=math.radians(30.0), bumper_half_width=0.2)
    # robot at the origin facing +x, the box 0.45 m ahead and 0.1 m to its left, facing +x
    x = state([0.0, 0.0, 0.0, 0, 0], [0.45, 0.1, 0.0, 0, 0, 0])
    # goal far to the right: the box must turn right by more than 30 deg, y_ref = -0.5 * 0.2 = -0.1
    right = PushCost((3.45, -3.0), lead).terms(x, u)["lead"]
    assert float(right) == pytest.approx(4.0 * ((0.1 + 0.1) / 0.2) ** 2)
    # goal 15 deg to the left, 3 m away (beyond the fade radius): y_ref = 0.5 * 0.2 * 0.5 = 0.05
    goal = (0.45 + 3.0 * math.cos(math.radians(15.0)), 0.1 + 3.0 * math.sin(math.radians(15.0)))
    left = PushCost(goal, lead).terms(x, u)["lead"]
    assert float(left) == pytest.approx(4.0 * ((0.1 - 0.05) / 0.2) ** 2)
    # straight ahead: the middle of the plate
    assert float(PushCost((3.45, 0.1), lead).terms(x, u)["lead"]) == pytest.approx(4.0 * (0.1 / 0.2) ** 2)
    # inside the fade radius the turn fades like C4's: 0.5 m from the goal, half of it counts
    near = PushCost((0.45, -0.4), lead).terms(x, u)["lead"]  # 90 deg right, faded to 45: still full
    assert float(near) == pytest.approx(4.0 * ((0.1 + 0.1) / 0.2) ** 2)
    assert "lead" not in PushCost((3.45, -3.0), replace(lead, c_lead=0.0)).terms(x, u)
    with pytest.raises(ValueError, match="lead_turn_angle"):
        replace(lead, lead_turn_angle=0.0)


def test_bad_cost_weights_and_goals_rejected():
    with pytest.raises(ValueError, match="c4_angle"):
        PushCostWeights(c4_angle=-1.0)
    with pytest.raises(ValueError, match="goal"):
        PushCost((float("nan"), 0.0))


def _state(robot, obj, time=0.0):
    return PushState(robot=np.asarray(robot, float), object=np.asarray(obj, float), time=time, in_contact=True,
                     contact_gap=0.0, contact_angle=0.0, touching=True, robot_collision=False, object_collision=False,
                     friction=0.3)


@pytest.fixture(scope="module")
def controller():
    return PushingMPPI(default_model(), MPPIConfig(samples=256))


def test_commands_stay_inside_limits(controller):
    controller.reset()
    rng = np.random.default_rng(0)
    for k in range(15):
        robot = [-0.66 + rng.normal(0, 0.1), rng.normal(0, 0.1), rng.normal(0, 0.3), rng.uniform(0, 0.5), 0.0]
        cmd = controller.act(_state(robot, [0, 0, rng.normal(0, 0.3), 0, 0, 0], time=0.1 * k), goal=(3.0, 1.0))
        assert 0.0 <= cmd[0] <= 0.5 and -0.5 <= cmd[1] <= 0.5
    real = PushingMPPI(default_model(), MPPIConfig(samples=64), PushingConfig(limits="real"))
    cmd = real.act(_state([-0.66, 0, 0, 0, 0], [0] * 6), goal=(3.0, 0.0))
    assert 0.0 <= cmd[0] <= 0.3 and abs(cmd[1]) <= 0.3


def test_arrival_radius_stops_pushing():
    ctrl = PushingMPPI(default_model(), MPPIConfig(samples=32), PushingConfig(arrival_radius=0.08))
    near = ctrl.act(_state([2.34, 0.05, 0, 0.2, 0], [3.0 - 0.07, 0.0, 0, 0.2, 0, 0]), goal=(3.0, 0.0))
    assert np.all(near == 0.0)
    far = ctrl.act(_state([1.34, 0.0, 0, 0.2, 0], [2.0, 0.0, 0, 0.2, 0, 0], time=0.1), goal=(3.0, 0.0))
    assert far[0] > 0.0
    with pytest.raises(ValueError, match="arrival_radius"):
        PushingConfig(arrival_radius=-0.1)


def test_predicted_rest_stops_before_the_box_is_in_and_brakes_within_the_limits():
    """With ``predicted_rest`` the MPPI stops once the box is predicted to come to rest inside the radius if the
    robot braked now; the braking ramp is the profile's acceleration bound per period, by hand."""
    ctrl = PushingMPPI(default_model(), MPPIConfig(samples=32), PushingConfig(limits="real", predicted_rest=True))
    ctrl._sent.append(np.array([0.3, -0.25]))  # the last command sent; the real profile brakes 0.05 m/s, 0.1 rad/s
    braking = ctrl.braking_commands()
    np.testing.assert_allclose(braking[:, 0], [0.25, 0.2, 0.15, 0.1, 0.05, 0.0, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(braking[:, 1], [-0.15, -0.05, 0, 0, 0, 0, 0, 0, 0], atol=1e-12)
    moving = (_state([2.1, 0.0, 0, 0.3, 0], [2.76, 0.0, 0, 0.3, 0, 0]), (2.86, 0.0))  # 0.10 m short, at 0.3 m/s
    start = np.concatenate([moving[0].robot, moving[0].object, [0.0], moving[0].object[0:2]])
    ctrl._sent[-1] = np.array([0.3, 0.0])
    rest = ctrl.rest_distance(start, np.asarray(moving[1]))
    assert rest < 0.06  # the box rides on while the robot brakes from 0.3 m/s (9 cm at 0.5 m/s^2)
    assert np.all(ctrl.act(*moving) == 0.0) and ctrl.diagnostics.done
    plain = PushingMPPI(default_model(), MPPIConfig(samples=32), PushingConfig(limits="real"))
    plain._sent.append(np.array([0.3, 0.0]))
    assert plain.act(*moving)[0] > 0.0  # without it, 0.10 m out is still pushing
    assert "predicted_rest" not in plain.settings()["pushing"] and ctrl.settings()["pushing"]["predicted_rest"]


def test_feasible_sampling_starts_every_sample_from_the_last_command_sent():
    ctrl = PushingMPPI(default_model(), MPPIConfig(samples=64), PushingConfig(limits="real", feasible_sampling=True))
    np.testing.assert_allclose(ctrl.engine.rate_limit.numpy(), [0.05, 0.1], atol=1e-7)
    goal = (3.0, 0.0)
    first = ctrl.act(_state([-0.66, 0, 0, 0, 0], [0] * 6), goal)
    assert first[0] <= 0.05 + 1e-6 and abs(first[1]) <= 0.1 + 1e-6  # from rest, one period's acceleration
    second = ctrl.act(_state([-0.65, 0, 0, 0.05, 0], [0.01, 0, 0, 0.05, 0, 0], time=0.1), goal)
    assert np.all(np.abs(second - first) <= np.array([0.05, 0.1]) + 1e-6)
    actions = ctrl.engine.last.actions.numpy()
    assert np.all(np.abs(actions[:, 0] - first) <= np.array([0.05, 0.1]) + 1e-6)


def test_the_engine_is_carried_to_a_slower_profile_with_the_same_reach():
    from mobipush.control.pushing import scaled_to_limits
    from mobipush.errors import InputError
    from mobipush.registry import ControllerRequest, default_registry
    from mobipush.spec.robot import REAL_LIMITS, SIM_LIMITS

    tuned = MPPIConfig()
    assert scaled_to_limits(tuned, SIM_LIMITS, SIM_LIMITS) is tuned  # the simulated profile: bit for bit as tuned
    real = scaled_to_limits(tuned, REAL_LIMITS, SIM_LIMITS)
    assert real.horizon == 33 and real.noise_sigma == (0.12, 0.24)  # 20 x 0.5 / 0.3 = 33.3; 0.6 x (0.2, 0.4)
    assert scaled_to_limits(tuned, REAL_LIMITS, SIM_LIMITS, keep={"horizon"}).horizon == 20
    registry = default_registry()
    assert registry.build("mppi", ControllerRequest(limits="real")).config.horizon == 33
    assert registry.build("mppi", ControllerRequest(limits="sim")).config == MPPIConfig(horizon=30)  # 3 s ahead
    kept = registry.build("mppi", ControllerRequest(limits="real", options={"mppi": {"scale_to_limits": False}}))
    assert (kept.config.horizon, kept.config.noise_sigma) == (30, (0.2, 0.4))  # not carried; 3 s ahead still
    with pytest.raises(InputError, match="scale_to_limits"):
        registry.build("mppi", ControllerRequest(limits="real", options={"mppi": {"scale_to_limits": "yes"}}))


def test_every_plan_sees_at_least_three_seconds_ahead():
    from mobipush.cli.experiments import bench_mppi_command
    from mobipush.control.pushing import horizon_for_lookahead, tuned_engine
    from mobipush.registry import ControllerRequest, default_registry
    from mobipush.spec.robot import REAL_LIMITS, SIM_LIMITS

    assert horizon_for_lookahead(MPPIConfig()).horizon == 30  # 20 steps of 0.1 s -> 3 s
    assert horizon_for_lookahead(MPPIConfig(horizon=40)).horizon == 40  # longer already: kept
    assert horizon_for_lookahead(MPPIConfig(), keep={"horizon"}).horizon == 20  # set explicitly: kept
    assert tuned_engine(SIM_LIMITS, SIM_LIMITS) == MPPIConfig(horizon=30)  # nothing else changes
    assert tuned_engine(REAL_LIMITS, SIM_LIMITS).horizon == 33  # carried to the real limits: longer already
    assert tuned_engine(REAL_LIMITS, SIM_LIMITS, carry=False) == MPPIConfig(horizon=30)
    registry = default_registry()

    def horizon(**request) -> int:
        return registry.build("mppi", ControllerRequest(**request)).config.horizon

    assert horizon(scene="thesis-detour") == 30 and horizon(scene="clutter-turn") == 30
    assert horizon(scene="thesis-lab", limits="real") == 33  # the real limits' carried horizon is longer
    assert horizon() == 30 and horizon(limits="real") == 33  # free space too (release 6)
    assert horizon(robot="jackal") == 30
    assert horizon(scene="thesis-detour", options={"mppi": {"horizon": 25}}) == 25
    assert horizon(options={"mppi": {"horizon": 20}}) == 20  # the thesis's, asked for
    # the class's own defaults are the registry's, and bench-mppi times that horizon unless told otherwise
    assert PushingMPPI(default_model()).config == registry.build("mppi", ControllerRequest()).config
    assert PushingMPPI(default_model(), MPPIConfig(samples=64)).config.horizon == 20  # a config passed: as given
    assert inspect.signature(bench_mppi_command).parameters["horizon"].default == horizon()


def test_stall_rule_stops_a_push_that_no_longer_gains():
    pushing = PushingConfig(arrival_radius=0.0, stall_radius=0.4, stall_window=2.0, stall_progress=0.02)
    ctrl = PushingMPPI(default_model(), MPPIConfig(samples=32), pushing)
    goal = (3.0, 0.2)  # the box 0.2 m beside the goal, creeping 5 mm a second: 1 cm per window
    commands = [ctrl.act(_state([2.34, 0.0, 0, 0.1, 0], [3.0 - 0.005 * 0.1 * k, 0.0, 0, 0, 0, 0], time=0.1 * k), goal)
                for k in range(25)]
    assert all(c[0] > 0 or c[1] != 0 for c in commands[:20])  # still pushing before a whole window has passed
    assert np.all(commands[21] == 0) and np.all(commands[24] == 0)
    # a new goal starts afresh
    assert np.any(ctrl.act(_state([2.34, 0.0, 0, 0.1, 0], [3.0, 0.0, 0, 0, 0, 0], time=2.6), (3.0, -0.2)) != 0)
    # a box that keeps gaining is never stopped
    ctrl.reset()
    gaining = [ctrl.act(_state([2.0, 0.0, 0, 0.3, 0], [2.66 + 0.02 * k, 0.0, 0, 0.2, 0, 0], time=0.1 * k), (3.1, 0.0))
               for k in range(15)]
    assert all(np.any(c != 0) for c in gaining)
    with pytest.raises(ValueError, match="stall_window"):
        PushingConfig(stall_window=0.0)
    with pytest.raises(ValueError, match="stall_progress"):
        PushingConfig(stall_progress=-1.0)


def test_nan_and_stale_states_give_zero_command_and_warning():
    clock = [0.0]
    ctrl = PushingMPPI(default_model(), MPPIConfig(samples=32), clock=lambda: clock[0])
    with pytest.warns(RuntimeWarning, match="NaN"):
        cmd = ctrl.act(_state([np.nan, 0, 0, 0, 0], [0] * 6), goal=(3.0, 0.0))
    assert np.all(cmd == 0)
    ctrl.act(_state([-0.66, 0, 0, 0, 0], [0] * 6, time=1.0), goal=(3.0, 0.0))
    clock[0] = 2.0  # the same state time again, a second later on the wall clock
    with pytest.warns(RuntimeWarning, match="stale"):
        cmd = ctrl.act(_state([-0.66, 0, 0, 0, 0], [0] * 6, time=1.0), goal=(3.0, 0.0))
    assert np.all(cmd == 0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ctrl.act(_state([-0.66, 0, 0, 0, 0], [0] * 6, time=1.1), goal=(3.0, 0.0))  # fresh again: no warning
    with pytest.raises(ValueError, match="goal"):
        ctrl.act(_state([-0.66, 0, 0, 0, 0], [0] * 6, time=1.2), goal=(np.inf, 0.0))


def test_episode_metrics_on_hand_made_path():
    assert path_length(np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 5.0]])) == pytest.approx(6.0)
    commands = np.array([[0, 0], [0.1, 0], [0, 0], [0.2, 0.1], [0, 0], [0, 0]], dtype=float)
    assert pushing_time(commands, 0.1) == pytest.approx(0.3)
    assert pushing_time(np.zeros((4, 2)), 0.1) == 0.0
    from mobipush.core.episode import heading_change

    path = np.array([[0, 0, math.radians(170)], [1, 0, 0.0], [2, 0, math.radians(-160)]])
    assert heading_change(path) == pytest.approx(30.0)  # 170 deg to -160 deg is 30 deg across the wrap, not 330
    assert heading_change(path[:2]) == pytest.approx(170.0) and heading_change(np.zeros((0, 6))) == 0.0


class Straight:
    def reset(self, seed=None):
        pass

    def act(self, state, goal):
        return np.array([0.3, 0.0])


def test_episode_protocol_reached_and_metrics():
    from mobipush.core.state import InitialCondition

    result = run_episode(Straight(), (1.0, 0.0), 0, initial_condition=InitialCondition(0.0, 0.0, 0.0))
    assert result.stop_reason == "arrived" and result.success and result.success_at_0_1  # the shared stop, 0.09 m
    assert result.accuracy < 0.1 and 3.0 < result.time < 4.5
    assert result.path_length_object == pytest.approx(1.0, abs=0.1)
    metrics = result.metrics()
    assert set(metrics) >= {"success", "accuracy", "time", "path_length_object", "path_length_robot", "seed",
                            "stop_reason", "yaw_error"}
    assert metrics["yaw_error"] < 5.0  # a straight centred push barely turns the box


def test_episode_protocol_contact_lost():
    class Spin(Straight):
        def act(self, state, goal):
            return np.array([0.0, 0.5])

    result = run_episode(Spin(), (3.0, 0.0), 0)
    assert result.stop_reason == "contact_lost" and not result.success


@pytest.mark.parametrize("goal", [(3.0, 0.0), (2.0, 1.0)])
def test_controller_reaches_thesis_goals(goal):
    ctrl = PushingMPPI(default_model(), MPPIConfig(samples=256))
    result = run_episode(ctrl, goal, 1, name="mppi")
    assert result.success and result.accuracy < 0.2, result.metrics()
