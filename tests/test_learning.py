"""The learning loop on tiny data: rounds grow the dataset with provenance, warm-start the model, resume."""

import json

import pytest

from mobipush.data import Dataset
from mobipush.errors import InputError
from mobipush.learning import LearnConfig, learn
from mobipush.learning.loop import finished_rounds
from mobipush.viz.learning import plot_learning_rounds

TINY = LearnConfig(obj="box", rounds=2, start_episodes=10, episodes_per_round=3, test_episodes=2,
                   eval_goals=((2.0, 0.0),), eval_seeds=1, members=2, layers=2, width=16, epochs=3, warm_epochs=2,
                   samples=32)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("learn")
    messages = []
    rounds = learn(TINY, out, workers=1, progress=messages.append)
    return out, rounds, messages


def test_a_tiny_loop_grows_the_data_and_warm_starts(tiny_run):
    out, rounds, messages = tiny_run
    assert [r.round for r in rounds] == [0, 1] and [r.episodes for r in rounds] == [10, 13]
    assert rounds[1].samples > rounds[0].samples and all(r.position_error_mm > 0 for r in rounds)
    assert all(0.0 <= r.success <= 1.0 and r.model_sha256 for r in rounds)
    merged = Dataset.open(out / "rounds" / "1" / "dataset").manifest
    assert [p["episodes"] for p in merged["parts"]] == [[0, 9], [10, 12]]
    assert [p["policy"] for p in merged["parts"]] == ["navigation", "controller:mppi"]
    second = Dataset.open(out / "rounds" / "1" / "data").manifest
    assert second["collection"]["model"].endswith("rounds/0/model")  # collected with round 0's model
    config = json.loads((out / "rounds" / "1" / "model" / "config.json").read_text())
    assert config["metadata"]["warm_start"]["from"].endswith("rounds/0/model")
    assert json.loads((out / "curve.json").read_text())[1]["round"] == 1
    assert any("round 1: training" in m for m in messages)


def test_a_rerun_continues_and_other_settings_are_refused(tiny_run, tmp_path):
    from dataclasses import replace

    out, rounds, _ = tiny_run
    again = learn(TINY, out, workers=1)  # nothing left to do: the same two rounds
    assert [r.model_sha256 for r in again] == [r.model_sha256 for r in rounds]
    assert len(finished_rounds(out)) == 2
    with pytest.raises(InputError, match="other settings.*members"):
        learn(replace(TINY, members=3), out)
    figure = plot_learning_rounds({"box": rounds}, tmp_path / "curve.png")
    assert figure.stat().st_size > 10_000


def test_learn_curve_draws_several_folders_and_names_an_empty_one(tiny_run, tmp_path):
    from _cli import run_cli

    out, rounds, _ = tiny_run
    result = run_cli("learn-curve", str(out), "--out", str(tmp_path / "c.png"), "--json", timeout=600)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert [r["samples"] for r in summary["runs"]["box"]] == [r.samples for r in rounds]
    assert (tmp_path / "c.png").stat().st_size > 10_000
    (tmp_path / "empty").mkdir()
    result = run_cli("learn-curve", str(tmp_path / "empty"), "--out", str(tmp_path / "d.png"), timeout=600)
    assert result.returncode == 2 and "no finished round" in result.stderr and not (tmp_path / "d.png").exists()


def test_bad_learning_settings_are_named():
    with pytest.raises(InputError, match="rounds"):
        LearnConfig(rounds=0)
    with pytest.raises(InputError, match="samples"):
        LearnConfig(samples=-5)
    with pytest.raises(InputError):
        LearnConfig(obj="pyramid")


def test_new_object_prints_the_data_it_needed_and_the_wall_time(tmp_path):
    from typer.testing import CliRunner

    from mobipush.cli import app

    result = CliRunner().invoke(app, ["new-object", "--obj", "cylinder:radius=0.18,mass=2", "--out", str(tmp_path),
                                      "--episodes", "10", "--eval-seeds", "1", "--test-episodes", "2", "--epochs",
                                      "3", "--samples", "32", "--workers", "1", "--json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    assert out["episodes"] == 10 and out["samples"] > 10 and out["wall_seconds"] >= out["train_seconds"] > 0
    assert out["model"].endswith("rounds/0/model") and "--model" in out["use_it"]
    assert 0.0 <= out["success"] <= 1.0


def test_merging_datasets_of_different_objects_is_refused(tmp_path):
    from mobipush.collection import CollectionConfig, collect
    from mobipush.data.dataset import DatasetError, merge_datasets

    collect(CollectionConfig(episodes=2, obj="box"), tmp_path / "box", workers=1)
    collect(CollectionConfig(episodes=2, obj="cylinder"), tmp_path / "cylinder", workers=1)
    with pytest.raises(DatasetError, match="object differs"):
        merge_datasets([tmp_path / "box", tmp_path / "cylinder"], tmp_path / "merged")
    merged = merge_datasets([tmp_path / "box", tmp_path / "box"], tmp_path / "twice")
    assert merged["episodes"] == 4 and Dataset.open(tmp_path / "twice").episodes == [0, 1, 2, 3]
