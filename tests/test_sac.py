"""The SAC baseline: observation/action mapping, the controller wrapper, a training smoke run, resume."""

import json
import math
import warnings

import numpy as np
import pytest

from mobipush.control.sac import SACPushing, load_sac
from mobipush.core.assets import DEFAULT_POLICY, asset_path
from mobipush.core.state import PushState
from mobipush.envs import PushEnv
from mobipush.envs.sac_training import SACTrainConfig, parse_hyperparameters, read_learning_curve, train_sac
from mobipush.errors import InputError
from mobipush.experiments import run_episode
from mobipush.observation import acceleration_command, push_observation
from mobipush.spec.robot import limit_profile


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


def test_training_resumes_from_the_checkpoint(trained, tmp_path, monkeypatch):
    config, out, _ = trained
    import tempfile
    from dataclasses import replace

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # SB3's default logger would leave a folder here
    before = read_learning_curve(out)["timesteps"].tolist()
    result = train_sac(replace(config, timesteps=450), out)
    assert result.timesteps == 450  # 150 more, not 450 from scratch
    # one learning curve across the pieces: the first piece's evaluations, then the new one at 450
    assert before == [150, 300] and read_learning_curve(out)["timesteps"].tolist() == [150, 300, 450]
    pieces = json.loads((out / "policy.json").read_text())["pieces"]
    assert [(p["from"], p["to"]) for p in pieces] == [(0, 300), (300, 450)] and pieces[1]["torch_threads"] >= 1
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(InputError, match="other settings"):
        train_sac(replace(config, timesteps=500, max_steps=60), out)
    with pytest.raises(InputError, match="other settings"):
        train_sac(replace(config, timesteps=500, hyperparameters={"gamma": 0.9}), out)


def test_a_run_resumed_off_the_checkpoint_grid_evaluates_on_the_grid(tmp_path):
    from dataclasses import replace

    config = SACTrainConfig(timesteps=150, eval_freq=100, eval_episodes=1, checkpoint_freq=1000, max_steps=50)
    train_sac(config, tmp_path)  # stops at 150, as a Ctrl-C between checkpoints would, and saves a checkpoint there
    assert read_learning_curve(tmp_path)["timesteps"].tolist() == [100]
    train_sac(replace(config, timesteps=300), tmp_path)
    assert read_learning_curve(tmp_path)["timesteps"].tolist() == [100, 200, 300]  # not 250: the grid is absolute


def test_hyperparameters_reach_sb3_and_bad_ones_are_named(tmp_path):
    from stable_baselines3 import SAC

    config = SACTrainConfig(timesteps=120, eval_freq=60, eval_episodes=1, checkpoint_freq=60, max_steps=30,
                            hyperparameters=parse_hyperparameters(["learning_rate=1e-3", "width=32", "layers=3",
                                                                   "batch_size=16", "learning_starts=50"]))
    assert config.hyperparameters == {"learning_rate": 0.001, "width": 32, "layers": 3, "batch_size": 16,
                                      "learning_starts": 50}
    train_sac(config, tmp_path)
    model = SAC.load(tmp_path / "policy.zip")
    assert model.learning_rate == pytest.approx(1e-3) and model.batch_size == 16
    assert [m.out_features for m in model.actor.latent_pi if hasattr(m, "out_features")] == [32, 32, 32]
    info = json.loads((tmp_path / "policy.json").read_text())
    assert info["settings"]["hyperparameters"]["width"] == 32 and "hyperparameters in settings" in info["algorithm"]
    assert "hyperparameters" not in SACTrainConfig().settings()  # a default run's settings read as they always did
    for bad, match in ((["gamma=2"], "outside"), (["momentum=0.9"], "not one of|NAME one of"),
                       (["batch_size=12.5"], "integer"), (["tau"], "NAME=VALUE"), (["tau=fast"], "not a number")):
        with pytest.raises(InputError, match=match):
            SACTrainConfig(hyperparameters=parse_hyperparameters(bad))
    with pytest.raises(InputError, match="momentum"):
        SACTrainConfig(hyperparameters={"momentum": 0.9})


def test_learning_curve_figure_and_a_corrupt_log(trained, tmp_path):
    from mobipush.viz.sac import plot_learning_curves

    _, out, _ = trained
    figure = plot_learning_curves({"tiny": read_learning_curve(out)}, tmp_path / "curve.png")
    assert figure.stat().st_size > 10_000
    (tmp_path / "evaluations.npz").write_bytes(b"garbage")
    with pytest.raises(InputError, match="cannot be read"):
        read_learning_curve(tmp_path)
    with pytest.raises(InputError, match="cannot be read"):
        read_learning_curve(tmp_path / "missing")


def test_a_killed_run_keeps_the_account_of_its_checkpointed_steps(tmp_path, monkeypatch):
    import mobipush.envs.sac_training as training

    saves = []
    real_save = training.save_checkpoint

    def dies_at_the_second_checkpoint(model, out):
        saves.append(int(model.num_timesteps))
        if len(saves) == 2:
            raise RuntimeError("killed")  # the process dies: no end-of-piece record
        real_save(model, out)

    config = SACTrainConfig(timesteps=300, eval_freq=150, eval_episodes=1, checkpoint_freq=150, max_steps=50)
    monkeypatch.setattr(training, "save_checkpoint", dies_at_the_second_checkpoint)
    with pytest.raises(RuntimeError, match="killed"):
        train_sac(config, tmp_path)
    monkeypatch.setattr(training, "save_checkpoint", real_save)
    first = json.loads((tmp_path / "policy.json").read_text())["pieces"]
    assert [(p["from"], p["to"], p["interrupted"]) for p in first] == [(0, 150, None)] and first[0]["seconds"] > 0
    assert read_learning_curve(tmp_path)["timesteps"].tolist() == [150, 300]  # evaluated at 300, then killed
    train_sac(config, tmp_path)  # resumes from the checkpoint at 150
    # the evaluation at 300 of the killed piece is dropped: the resumed run evaluates its own 300
    assert read_learning_curve(tmp_path)["timesteps"].tolist() == [150, 300]
    info = json.loads((tmp_path / "policy.json").read_text())
    assert [(p["from"], p["to"], p["interrupted"]) for p in info["pieces"]] == [(0, 150, None), (150, 300, False)]
    assert info["train_seconds"] == pytest.approx(sum(p["seconds"] for p in info["pieces"]), abs=0.2)
    assert info["steps_per_second"] == pytest.approx(300 / info["train_seconds"], rel=0.01)


def test_the_optuna_search_runs_trials_and_resumes(tmp_path):
    from conftest import load_benchmark

    tune = load_benchmark("tune_sac")
    args = ["--out", str(tmp_path), "--steps", "120", "--eval-freq", "60", "--eval-episodes", "1", "--score-last",
            "1", "--max-steps", "30"]
    first = tune.main([*args, "--trials", "2"])
    assert [t["state"] for t in first["trials"]] == ["COMPLETE", "COMPLETE"]
    assert set(first["best"]["hyperparameters"]) == {"learning_rate", "batch_size", "gamma", "tau", "width",
                                                     "train_freq"}
    trial = json.loads((tmp_path / "trial-0" / "policy.json").read_text())
    assert trial["settings"]["hyperparameters"]["width"] == first["trials"][0]["hyperparameters"]["width"]
    again = tune.main([*args, "--trials", "3"])  # continues the study: one more trial, the first two kept
    assert len(again["trials"]) == 3 and again["trials"][:2] == first["trials"]
    # the resumed sampler draws anew: a sampler restarted from the same seed would replay trial 0's settings
    assert again["trials"][2]["hyperparameters"] != first["trials"][0]["hyperparameters"]
    assert json.loads((tmp_path / "search.json").read_text())["best"] is not None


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
