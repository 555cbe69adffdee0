import math

import numpy as np
import pytest
import torch

from mobipush.spec.robot import (
    REAL_LIMITS,
    SIM_LIMITS,
    LimitProfile,
    RobotGeometry,
    limit_profile,
    unicycle_arc,
    unicycle_rk4,
    unicycle_velocity_step,
)


@pytest.mark.parametrize("v,omega", [(0.4, 0.0), (0.3, 0.5), (0.5, -0.3)])
def test_rk4_matches_closed_form_arc(v, omega):
    state = np.array([0.2, -0.1, 0.7, v, omega])
    for _ in range(30):
        state = unicycle_rk4(state, np.zeros(2), 0.1)
    exact = unicycle_arc(np.array([0.2, -0.1, 0.7, v, omega]), v, omega, 3.0)
    np.testing.assert_allclose(state[:3], exact[:3], atol=1e-6)


def test_rk4_with_acceleration_hand_computed():
    # from rest, a = 1 m/s^2 along +x for 0.1 s: x = a t^2 / 2 = 0.005 m (RK4 is exact for this polynomial)
    nxt = unicycle_rk4(np.zeros(5), np.array([1.0, 0.0]), 0.1)
    np.testing.assert_allclose(nxt, [0.005, 0.0, 0.0, 0.1, 0.0], atol=1e-12)


def test_velocity_step_torch_batched_matches_numpy():
    rng = np.random.default_rng(0)
    robots = rng.normal(size=(7, 5))
    cmds = rng.uniform(-0.5, 0.5, size=(7, 2))
    out_np = unicycle_velocity_step(robots, cmds)
    out_t = unicycle_velocity_step(torch.tensor(robots), torch.tensor(cmds))
    np.testing.assert_allclose(out_t.numpy(), out_np, atol=1e-12)
    np.testing.assert_allclose(out_np[:, 3:], cmds)


def test_limit_profiles_and_ramp():
    assert SIM_LIMITS.v_max == 0.5 and SIM_LIMITS.omega_max == 0.5
    assert REAL_LIMITS.v_max == 0.3 and REAL_LIMITS.omega_max == 0.3
    np.testing.assert_allclose(SIM_LIMITS.clip_command([1.0, -2.0]), [0.5, -0.5])
    np.testing.assert_allclose(SIM_LIMITS.clip_command([-1.0, 0.1]), [0.0, 0.1])
    ramped = SIM_LIMITS.ramp(np.zeros(2), np.array([0.5, 0.5]), 0.1)
    np.testing.assert_allclose(ramped, [0.1, 0.2])
    with pytest.raises(ValueError, match="limit profile"):
        limit_profile("moon")
    with pytest.raises(ValueError, match="accel_max"):
        LimitProfile("bad", 0.0, 1.0, 1.0, -1.0, 1.0)


def test_husky_geometry():
    g = RobotGeometry()
    assert g.bumper_width == pytest.approx(0.5736, abs=1e-3)
    # the chassis front corners lie on the bumper circle
    corner = (0.5 * g.length - g.chassis_offset, 0.5 * g.width)
    assert math.hypot(*corner) == pytest.approx(g.bumper_radius)
