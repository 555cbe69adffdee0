import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mobipush  # noqa: F401  (registers the env)
from mobipush.core.state import InitialCondition
from mobipush.envs import ENV_ID, PushEnv, PushEnvConfig


def test_env_passes_gymnasium_and_sb3_checkers_without_warnings():
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(ENV_ID).unwrapped)
        sb3_checker.check_env(PushEnv(), warn=True)


def test_env_is_deterministic_under_seed():
    def rollout(seed):
        env = gym.make(ENV_ID)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        rng = np.random.default_rng(0)
        for _ in range(25):
            obs, reward, term, trunc, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            out.append(np.append(obs, reward))
            if term or trunc:
                break
        return out

    a, b, c = rollout(3), rollout(3), rollout(4)
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[0], c[0])


def test_observation_has_table_4_1_layout():
    env = PushEnv()
    obs, info = env.reset(seed=0, options={"goal": (3.0, 0.0)})
    assert obs.shape == (16,) and obs.dtype == np.float32
    # at the start the robot is behind the object (negative x in O), goal vector normalised to length 1
    assert obs[0] < -0.6
    assert np.linalg.norm(obs[12:14]) == pytest.approx(1.0, abs=1e-5)
    assert not info["is_success"]


def test_reward_and_termination_rules():
    env = PushEnv(config=PushEnvConfig(goals=((0.3, 0.0),)))
    env.reset(seed=1, options={"initial_condition": InitialCondition(0.0, 0.0, 0.0)})
    total, reached = 0.0, False
    for _ in range(60):
        _, reward, term, trunc, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        total += reward
        if term:
            reached = info["is_success"]
            break
    assert reached and reward == pytest.approx(500.0)

    env = PushEnv(config=PushEnvConfig(goals=((3.0, 0.0),), action_type="velocity"))
    env.reset(seed=0)
    for _ in range(40):  # spin in place: contact is lost and the episode ends with the penalty
        _, reward, term, _, info = env.step(np.array([-1.0, 1.0], dtype=np.float32))
        if term:
            break
    assert term and info["stop_reason"] == "contact_lost" and reward < -150.0


def test_truncation_after_120_steps():
    env = gym.make(ENV_ID, config=PushEnvConfig(goals=((6.0, 0.0),)))
    env.reset(seed=0)
    steps = 0
    for steps in range(1, 200):  # noqa: B007  (the count is the point)
        _, reward, term, trunc, _ = env.step(np.array([-1.0, 0.0], dtype=np.float32))  # stand still
        if term or trunc:
            break
    assert trunc and not term and steps == 120 and reward <= -150.0


def test_acceleration_actions_respect_velocity_bounds():
    env = PushEnv()
    env.reset(seed=0)
    for _ in range(30):
        env.step(np.array([1.0, 1.0], dtype=np.float32))
        cmd = env.world.state.robot[3:5]
        assert cmd[0] <= 0.5 + 1e-3 and abs(cmd[1]) <= 0.5 + 1e-3


def test_render_rgb_array():
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    env.close()
    assert frame.ndim == 3 and frame.shape[2] == 3
