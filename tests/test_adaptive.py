"""The adaptive pushing baseline (Krivic et al., eq 4.19-4.29) against hand-computed values."""

import math
import warnings

import numpy as np
import pytest
from scipy.stats import vonmises

from mobipush.control.adaptive import (
    AdaptiveConfig,
    AdaptivePushing,
    VonMisesPrior,
    activations,
    bessel_ratio,
    direction_error,
    inverse_bessel_ratio,
    push_angle,
    push_direction,
    unicycle_command,
    von_mises_density,
    von_mises_map,
)
from mobipush.core.state import PushState
from mobipush.errors import InputError
from mobipush.experiments import run_episode


def push_state(robot, obj, t=0.0):
    return PushState.from_poses(robot, obj, time=t, goal=(3.0, 0.0))


def test_direction_error_eq_4_19():
    # the object moved along +x, the goal lies at 45 deg from where it was
    assert direction_error(np.array([1.0, 1.0]), np.zeros(2), np.array([0.5, 0.0])) == pytest.approx(math.pi / 4)
    # moved straight at the goal: no error; wrapped across +-pi
    assert direction_error(np.array([-1.0, 0.01]), np.zeros(2), np.array([-0.5, -0.01])) == pytest.approx(
        math.atan2(0.01, -1.0) - math.atan2(-0.01, -0.5) - 2 * math.pi)


def test_push_angle_and_direction():
    robot, obj = np.array([-0.66, -0.2, 0.0, 0, 0]), np.array([0.0, 0.0, 0.3, 0, 0, 0])
    assert push_direction(robot, obj, "face") == pytest.approx(0.3)
    assert push_direction(robot, obj, "line") == pytest.approx(math.atan2(0.2, 0.66))
    assert push_angle(0.3, obj[0:2], np.array([0.0, 2.0])) == pytest.approx(math.pi / 2 - 0.3)


def test_activations_eq_4_25_4_26():
    assert activations(0.4, 0.4, 3.0) == pytest.approx((1.0, 0.0))
    psi_push, psi_relocate = activations(math.pi / 3, 0.0, 2.0)
    assert psi_push == pytest.approx(math.exp(-1.0))  # exp(2 (cos 60deg - 1))
    assert psi_relocate == pytest.approx(math.sqrt(1.0 - math.exp(-2.0)))
    # eq 4.23 integrates to one
    grid = np.linspace(-math.pi, math.pi, 20001)
    assert np.trapezoid(von_mises_density(grid, 0.3, 2.5), grid) == pytest.approx(1.0, abs=1e-6)


def test_bessel_ratio_and_inverse():
    assert bessel_ratio(1.0) == pytest.approx(0.5651591040 / 1.2660658778)  # I1(1) / I0(1)
    assert inverse_bessel_ratio(bessel_ratio(1.0)) == pytest.approx(1.0, rel=1e-8)
    assert inverse_bessel_ratio(0.0) == 0.0
    with pytest.raises(ValueError, match="mean resultant length"):
        inverse_bessel_ratio(1.5)


def test_von_mises_map_eq_4_24():
    angles = np.array([0.1, -0.2, 0.3, 0.25, 0.05])
    # no prior weight: the MAP is the maximum-likelihood fit
    kappa_mle, mu_mle, _ = vonmises.fit(angles, fscale=1)
    mu, kappa = von_mises_map(angles, VonMisesPrior(strength=0.0))
    assert (mu, kappa) == pytest.approx((mu_mle, kappa_mle), rel=1e-6)
    # the prior alone gives its own (mu0, kappa0)
    assert von_mises_map(np.zeros(0), VonMisesPrior(mu0=0.2, kappa0=3.0)) == pytest.approx((0.2, 3.0))
    # by hand: one pseudo-observation at 90 deg with A(kappa0) = 0.5, and one angle at 0
    prior = VonMisesPrior(mu0=math.pi / 2, kappa0=inverse_bessel_ratio(0.5), strength=1.0)
    mu, kappa = von_mises_map(np.array([0.0]), prior)
    assert mu == pytest.approx(math.atan2(0.5, 1.0))
    assert bessel_ratio(kappa) == pytest.approx(math.hypot(0.5, 1.0) / 2.0)


def test_unicycle_conversion_eq_4_28_4_29():
    assert unicycle_command(np.array([0.3, 0.3]), 0.0) == pytest.approx((0.3, math.pi / 4))
    assert unicycle_command(np.array([0.0, 0.2]), math.pi / 2) == pytest.approx((0.2, 0.0))
    assert unicycle_command(np.array([0.2, 0.0]), math.pi / 2, k_omega=0.5) == pytest.approx((0.0, -math.pi / 4))
    assert unicycle_command(np.zeros(2), 1.0) == (0.0, 0.0)


def test_feedforward_and_feedback_by_hand():
    cfg = AdaptiveConfig(push_speed=0.4, k_gamma=0.5, k_mu=0.0, k_spin=0.0, max_feedback=1.0, slow_radius=0.1,
                         k_contact=0.0, prior=VonMisesPrior(kappa0=1.0, strength=20.0))
    ctrl = AdaptivePushing(cfg)
    robot, obj, goal = np.array([-0.66, 0.0, 0.0, 0, 0]), np.array([0.0, 0.0, 0.0, 0, 0, 0]), np.array([3.0, 0.0])
    # pushing straight at the goal, no direction error: full speed along the face normal
    assert ctrl.planar_velocity(robot, obj, goal, 0.0) == pytest.approx([0.4, 0.0])
    # gamma = 0.2 rad: eq 4.27 subtracts 0.5 * 0.2 * 0.4 m/s along the normal turned left
    assert ctrl.planar_velocity(robot, obj, goal, 0.2) == pytest.approx([0.4, -0.04])
    # goal 60 deg off the push direction: psi_push = exp(kappa (cos 60 - 1)) with the prior's kappa = 1
    side_goal = np.array([1.0, math.sqrt(3.0)]) * 3.0
    assert np.linalg.norm(ctrl.planar_velocity(robot, obj, side_goal, 0.0)) == pytest.approx(0.4 * math.exp(-0.5))


def test_contact_feedback_by_hand():
    """k_contact steers a contact that sits left of the face's centre back to the right, in the object frame."""
    from mobipush.control.adaptive import contact_offset

    # box turned 90 deg: its face normal is +y, its left (+y in O) is -x in W; the robot 0.1 m to that side
    obj = np.array([0.0, 0.0, math.pi / 2, 0, 0, 0])
    robot = np.array([-0.1, -0.66, math.pi / 2, 0, 0])
    assert contact_offset(robot, obj) == pytest.approx(0.1)
    goal = np.array([0.0, 3.0])
    cfg = AdaptiveConfig(push_speed=0.4, k_gamma=0.0, k_mu=0.0, k_spin=0.0, max_feedback=1.0, slow_radius=0.1,
                         k_contact=2.0)
    # feedback 2.0 * 0.1 = 0.2 of 0.4 m/s along the normal's right (+x in W)
    assert AdaptivePushing(cfg).planar_velocity(robot, obj, goal, 0.0) == pytest.approx([0.08, 0.4])
    off = AdaptivePushing(AdaptiveConfig(push_speed=0.4, k_gamma=0.0, k_mu=0.0, k_spin=0.0, slow_radius=0.1,
                                         k_contact=0.0))
    assert off.planar_velocity(robot, obj, goal, 0.0) == pytest.approx([0.0, 0.4])  # Krivic et al.: no contact term
    with pytest.raises(InputError, match="k_contact"):
        AdaptiveConfig(k_contact=float("nan"))


def test_learning_records_successful_pushes():
    ctrl = AdaptivePushing(AdaptiveConfig(prior=VonMisesPrior(kappa0=1.0, strength=5.0)))
    goal = np.array([3.0, 0.6])
    alpha = math.atan2(0.6, 3.0)  # the goal is 11 deg left of the face normal
    for k in range(30):  # the object advances straight at the goal
        x = 0.03 * k
        ctrl.act(push_state([x - 0.66, 0.0, 0.0, 0.3, 0.0], [x, 0.2 * x, 0.0, 0.3, 0.06, 0.0], t=0.1 * k), goal)
    assert len(ctrl.successful_angles) > 20
    assert 0.0 < ctrl.mu < alpha + 1e-3  # pulled from the prior's 0 towards the recorded angles
    assert ctrl.kappa > 1.0  # concentrated by the consistent evidence
    learnt = ctrl.mu
    ctrl.reset()
    assert ctrl.mu == learnt  # the model persists across episodes
    ctrl.forget()
    assert (ctrl.mu, ctrl.kappa) == pytest.approx((0.0, 1.0))


def test_reaches_3_0_from_a_seed():
    result = run_episode(AdaptivePushing(), (3.0, 0.0), seed=1000, name="adaptive")
    assert result.success, result.metrics()
    assert result.accuracy < 0.35


def test_commands_inside_limits_and_nan_state():
    ctrl = AdaptivePushing(AdaptiveConfig(limits="real"))
    rng = np.random.default_rng(0)
    for k in range(200):
        robot = [*rng.uniform(-3, 3, 2), rng.uniform(-4, 4), 0.0, 0.0]
        obj = [*rng.uniform(-3, 3, 2), rng.uniform(-4, 4), *rng.normal(0, 0.5, 3)]
        u = ctrl.act(push_state(robot, obj, t=0.1 * k), rng.uniform(-5, 5, 2))
        assert 0.0 <= u[0] <= 0.3 and abs(u[1]) <= 0.3
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        u = ctrl.act(push_state([np.nan, 0, 0, 0, 0], [0.66, 0, 0, 0, 0, 0]), (3.0, 0.0))
    assert np.all(u == 0.0) and ctrl.last_warning and any("NaN" in str(w.message) for w in caught)


def test_bad_config_names_the_field():
    with pytest.raises(InputError, match="push_speed"):
        AdaptiveConfig(push_speed=-0.1)
    with pytest.raises(InputError, match="push_direction"):
        AdaptiveConfig(push_direction="sideways")
    with pytest.raises(InputError, match="prior"):
        VonMisesPrior(kappa0=-1.0)
