"""The SAC baseline: observation/action mapping, the controller wrapper, a training smoke run, resume."""

import json
import math
import warnings

import numpy as np
import pytest

from mobipush.control.sac import SACPushing, load_sac
from mobipush.core.assets import DEFAULT_POLICY, asset_path
from mobipush.envs import PushEnv
from mobipush.envs.sac_training import SACTrainConfig, train_sac
from mobipush.errors import InputError
from mobipush.experiments import run_episode
from mobipush.observation import acceleration_command, push_observation
from mobipush.robot import limit_profile
from mobipush.world import PushState


def test_acceleration_action_by_hand():
    sim = limit_profile("sim")
    # +1 linear action adds accel_max * dt; the angular bound clips
    u = acceleration_command(np.array([0.2, 0.45]), np.array([1.0, 1.0]), sim, 0.1)
    assert u == pytest.approx([0.2 + sim.accel_max * 0.1, 0.5])
    assert acceleration_command(np.array([0.05, 0.0]), np.array([-1.0, 0.0]), sim, 0.1)[0] == 0.0


def test_observation_table_4_1_by_hand():
    robot = np.array([-0.66, 0.0, 0.0, 0.3, 0.0])
    obj = np.array([0.0, 0.0, 0.0, 0.3, 0.0, 0.0])
    obs = push_observation(robot, obj, np.array([3.0, 4.0]), np.array([0.3, 0.1]), start_distance=5.0)
    assert obs.shape == (16,) and obs.dtype == np.float32
    assert obs[0:3] == pytest.approx([-0.66, 0.0, 0.0])
    assert obs[6:9] == pytest.approx([0.3, 0.0, 0.0])
    assert obs[9:12] == pytest.approx([0.3, 0.0, 0.1])
    assert obs[12:14] == pytest.approx([0.6, 0.8])
    assert obs[14] == pytest.approx(math.atan2(4, 3)) and obs[15] == pytest.approx(math.atan2(4, 3))


def test_env_and_controller_see_the_same_observation():
    env = PushEnv()
    obs, _ = env.reset(seed=3)
    s = env.state
    mirrored = push_observation(s.robot, s.object, s.goal, np.zeros(2), float(np.hypot(*(s.goal - s.object[0:2]))))
    assert obs == pytest.approx(mirrored)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("sac")
    config = SACTrainConfig(timesteps=300, eval_freq=150, eval_episodes=1, checkpoint_freq=150, max_steps=50)
    result = train_sac(config, out)
    return config, out, result


def test_training_smoke_run(trained):
    config, out, result = trained
    assert result.timesteps == 300 and not result.interrupted
    assert (out / "policy.zip").is_file() and (out / "checkpoint" / "replay_buffer.pkl").is_file()
    info = json.loads((out / "policy.json").read_text())
    assert info["timesteps"] == 300 and info["settings"]["max_steps"] == 50
    assert np.isfinite(info["best_mean_reward"])


def test_training_resumes_from_the_checkpoint(trained):
    config, out, _ = trained
    from dataclasses import replace

    result = train_sac(replace(config, timesteps=400), out)
    assert result.timesteps == 400  # 100 more, not 400 from scratch
    with pytest.raises(InputError, match="other settings"):
        train_sac(replace(config, timesteps=500, max_steps=60), out)


def test_wrapper_gives_valid_commands(trained):
    _, out, _ = trained
    ctrl = SACPushing(out, limits="real")
    result = run_episode(ctrl, (3.0, 0.0), seed=0, name="sac")
    cmds = result.commands
    assert np.all(cmds[:, 0] >= 0.0) and np.all(cmds[:, 0] <= 0.3) and np.all(np.abs(cmds[:, 1]) <= 0.3)
    # acceleration actions: the command changes by at most the bound per period
    real = limit_profile("real")
    active = cmds[: np.nonzero(np.any(cmds != 0.0, axis=1))[0][-1] + 1]  # before the runner's stop
    assert np.all(np.abs(np.diff(active, axis=0)) <= real.accel_bounds * 0.1 + 1e-9)
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        u = ctrl.act(PushState.from_poses([np.nan] * 5, np.zeros(6)), (3.0, 0.0))
    assert np.all(u == 0.0) and ctrl.last_warning


def test_corrupt_policy_is_a_clear_error(tmp_path):
    bad = tmp_path / "policy.zip"
    bad.write_bytes(b"not a zip")
    with pytest.raises(InputError, match="cannot be loaded"):
        load_sac(tmp_path)
    with pytest.raises(InputError, match="does not exist"):
        load_sac(tmp_path / "missing")


def test_shipped_policy_loads_and_acts():
    ctrl = SACPushing(asset_path(DEFAULT_POLICY))
    state = PushState.from_poses([-0.66, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    u = ctrl.act(state, (3.0, 0.0))
    assert u.shape == (2,) and 0.0 <= u[0] <= 0.5 and abs(u[1]) <= 0.5
    result = run_episode(SACPushing(asset_path(DEFAULT_POLICY)), (3.0, 0.0), seed=10_000, name="sac")
    assert result.success, result.metrics()
