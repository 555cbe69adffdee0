import json

import pytest
import torch
from _cli import run_cli

from mobipush.core.assets import asset_path


def test_scripted_demo_writes_pictures_and_metrics(tmp_path):
    proc = run_cli("demo", "--out", str(tmp_path), "--scripted")
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert 1.4 <= metrics["object_distance_pushed_m"] <= 2.0  # 6 s at 0.3 m/s
    for name in ("render.png", "trajectory.png"):
        assert (tmp_path / name).stat().st_size > 1000


def test_demo_pushes_to_the_six_goals(tmp_path):
    proc = run_cli("demo", "--out", str(tmp_path), "--samples", "128", "--gif", "--json")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    episodes = summary["episodes"]
    assert [tuple(e["goal"]) for e in episodes] == [(3.0, 0.0), (2.0, 1.0), (4.0, 2.0), (5.5, 2.0), (3.0, -1.0),
                                                   (3.0, -1.5)]
    assert sum(e["success"] for e in episodes) >= 5
    assert (tmp_path / "demo.png").stat().st_size > 10000 and (tmp_path / "metrics.md").is_file()
    record = json.loads((tmp_path / "metrics.json").read_text())  # the same episodes, with where they came from
    assert record["episodes"] == episodes and record["seed"] == 0 and record["samples"] == 128
    assert {"git_commit", "git_dirty", "torch_threads", "cpu_family"} <= set(record["provenance"])
    import imageio.v3 as iio

    film = iio.imread(summary["video_gif"], index=None)  # the six pushes one after another, half size
    assert film.shape[1:3] == (192, 512) and film.shape[0] >= sum(e["steps"] + 1 for e in episodes)


def test_push_names_the_objects_own_model():
    """``push --obj cylinder`` plans with the cylinder's learned model; ``--model navigation`` with the one
    made from navigation data alone; the baselines name none."""
    for extra, expected in (((), "cylinder-learned"), (("--model", "navigation"), "cylinder-sim")):
        proc = run_cli("push", "--obj", "cylinder", "--goal", "1,0", "--seed", "2", "--samples", "32", "--json", *extra)
        assert proc.returncode == 0, proc.stderr
        assert json.loads(proc.stdout.strip().splitlines()[-1])["model"] == expected
    proc = run_cli("push", "--controller", "adaptive", "--goal", "1,0", "--json")
    assert proc.returncode == 0 and "model" not in json.loads(proc.stdout.strip().splitlines()[-1])


def test_push_ends_at_the_arrival_radius_asked_for():
    """``--arrival-radius 0.3``: the push ends "arrived" as soon as the object is within 0.3 m (before the default
    0.09 m), for a baseline too: the stop is the harness's."""
    results = {}
    for radius in ("0.3", "0.09"):
        proc = run_cli("push", "--controller", "adaptive", "--goal", "1.5,0", "--arrival-radius", radius, "--json")
        assert proc.returncode == 0, proc.stderr
        results[radius] = json.loads(proc.stdout.strip().splitlines()[-1])
    wide = results["0.3"]
    assert wide["stop_reason"] == "arrived" and wide["time"] < results["0.09"]["time"]
    assert 0.15 < wide["accuracy"] < 0.4  # the push stopped near 0.3 m; the box slides on a little


def test_push_cli_json_and_plot(tmp_path):
    proc = run_cli("push", "--controller", "mppi", "--goal", "3,0", "--seed", "2", "--samples", "128", "--json",
                   "--plot", str(tmp_path / "push.png"))
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    for key in ("success", "accuracy", "time", "path_length_object", "path_length_robot", "seed", "stop_reason"):
        assert key in result
    assert result["seed"] == 2 and (tmp_path / "push.png").stat().st_size > 10000
    assert result["model"] == "box-sim"  # the checkpoint the default recipe resolved to, for the box
    bad = run_cli("push", "--goal", "3")
    assert bad.returncode == 2 and "X,Y" in bad.stderr
    bad = run_cli("push", "--goal", "3,0", "--controller", "magic")
    assert bad.returncode == 2 and "magic" in bad.stderr


def test_bench_mppi_json_keys():
    proc = run_cli("bench-mppi", "--samples", "32", "--horizon", "5", "--repeats", "2", "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    for key in ("act_ms", "ms_per_step", "forward_ms", "pytorch_mppi_ms_per_step", "samples_per_second",
                "square_gemm_gflops", "mppi_gemm_gflops"):
        assert result[key] > 0
    assert result["model"] == "shipped" and result["rollout_loop"] == "fused" and result["act_p99_ms"] >= result["act_ms"]
    assert result["isa_family"] in ("amx", "avx512", "avx2", "baseline") and result["torch_threads"] >= 1
    assert len(result["commit"]) == 40 and isinstance(result["git_dirty"], bool)  # the code it timed
    phases = result["phases_ms"]
    assert phases["rollout_ms"] >= phases["rollout_features_ms"] and phases["rollout_matmuls_ms"] > 0
    assert all(value >= 0 for value in phases.values())
    assert run_cli("bench-mppi", "--random-model", "--model", "x", "--samples", "8").returncode == 2


def test_bench_cli_json(tmp_path):
    proc = run_cli("bench", "--suite", "free", "--controllers", "adaptive", "--seeds", "1", "--goals", "3,0 2,1",
                   "--out", str(tmp_path), "--workers", "1", "--no-figures", "--json")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["complete"] and summary["overall"]["box"]["adaptive"]["episodes"] == 2
    assert len((tmp_path / "episodes.csv").read_text().splitlines()) == 3


@pytest.mark.parametrize("args,needle", [
    (("bench-mppi", "--samples", "0"), "--samples"),
    (("bench-mppi", "--matmul-dtype", "int4"), "matmul-dtype"),
    (("world-info", "--obj", "box:mass=-2"), "mass"),
    (("demo", "--samples", "0"), "--samples"),
    (("bench", "--suite", "no-such-suite"), "no-such-suite"),
    (("bench", "--controllers", "magic", "--seeds", "1"), "magic"),
    (("bench", "--goals", "3;0"), "X,Y"),
    (("train-sac", "--out", "/tmp/mobipush-never", "--timesteps", "0"), "timesteps"),
    (("train-sac", "--out", "/tmp/mobipush-never", "--hyper", "gamma=2"), "gamma"),
    (("learn", "--out", "/tmp/mobipush-never", "--rounds", "0"), "rounds"),
    (("new-object", "--obj", "pyramid", "--out", "/tmp/mobipush-never"), "pyramid"),
    (("collect-family", "--out", "/tmp/mobipush-never", "--objects", "0"), "objects"),
    (("push", "--goal", "3,0", "--model", "wooden-crate"), "wooden-crate"),
    (("push", "--goal", "3,0", "--controller", "sac", "--policy", "/no/such/policy"), "does not exist"),
    (("push", "--goal", "1e9,0"), "beyond the 12 m"),
    (("push", "--goal", "100,0"), "beyond the 12 m"),
    (("push", "--goal", "8,0", "--limits", "real"), "beyond the 7.2 m"),
    (("push", "--goal", "50,0", "--scene", "clutter-turn"), "off the map"),
    (("push", "--goal", "3,0", "--video", "push.avi"), ".mp4 or .gif"),
    (("push", "--goal", "3,0", "--arrival-radius", "0"), "--arrival-radius=0.0"),
    (("bench", "--suite", "faults", "--arrival-radius", "0.03", "--seeds", "1"), "--arrival-radius applies"),
    (("bench", "--arrival-radius", "5", "--seeds", "1"), "arrival_radius=5.0"),
    (("push", "--goal", "3,0", "--video", "/no/such/dir/push.mp4"), "does not exist"),
    (("bench", "--goals", "100,0", "--seeds", "1"), "beyond the 12 m"),
    (("ros-sim", "--goal", "100,0"), "beyond the 12 m"),
    (("ros-sim", "--goal", "3,0", "--corridor-from", "lidar"), "corridor-from"),
    (("demo", "--seed", "-1"), "--seed"),
    (("evaluate-model", "--data", "/no/such/data", "--horizon", "0"), "--horizon"),
])
def test_bad_input_exits_2_with_one_line(args, needle):
    proc = run_cli(*args)
    assert proc.returncode == 2
    assert needle in proc.stderr and "Traceback" not in proc.stderr


def test_checkpoint_round_trip_and_corruption(tmp_path):
    from mobipush.models import CheckpointError, GaussianEnsemble, load, save

    model = GaussianEnsemble()
    save(model, tmp_path / "m", metadata={"note": "test"})
    loaded = load(tmp_path / "m")
    x = torch.randn(5, 12)
    torch.testing.assert_close(loaded(x)[0], model(x)[0])
    weights = tmp_path / "m" / "weights.safetensors"
    weights.write_bytes(weights.read_bytes()[:-100])
    with pytest.raises(CheckpointError, match="hash"):
        load(tmp_path / "m")
    proc = run_cli("bench-mppi", "--model", str(tmp_path / "m"), "--samples", "8")
    assert proc.returncode == 2 and "checkpoint" in proc.stderr
    with pytest.raises(CheckpointError, match="missing"):
        load(tmp_path / "nothing")


def test_collect_and_inspect_cli(tmp_path):
    out = tmp_path / "ds"
    proc = run_cli("collect", "--out", str(out), "--episodes", "3", "--seed", "1", "--workers", "1", "--json")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["episodes"] == 3 and summary["complete"]
    proc = run_cli("collect", "--out", str(out), "--episodes", "3")
    assert proc.returncode == 2 and "--resume" in proc.stderr
    proc = run_cli("inspect-data", str(out), "--json")
    assert json.loads(proc.stdout.strip().splitlines()[-1])["episodes"] == 3
    proc = run_cli("inspect-data", str(tmp_path / "missing"))
    assert proc.returncode == 2 and "does not exist" in proc.stderr
    proc = run_cli("collect", "--out", str(tmp_path / "x"), "--policy", "wander")
    assert proc.returncode == 2 and "wander" in proc.stderr and not (tmp_path / "x").exists()


def test_shipped_dataset_is_valid():

    from mobipush.data import Dataset

    data = Dataset.open(asset_path("datasets/box-sim"))
    assert len(data.episodes) == 422 and data.manifest["seed"] == 0 and data.manifest["complete"]


def test_train_and_evaluate_cli(tiny_data, tmp_path):
    out = tmp_path / "model"
    proc = run_cli("train", "--data", str(tiny_data), "--out", str(out), "--epochs", "2", "--layers", "2",
                   "--width", "32", "--json")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["epochs"] == 2 and (out / "weights.safetensors").is_file()
    proc = run_cli("evaluate-model", "--model", str(out), "--data", str(tiny_data), "--horizon", "5",
                   "--plot", str(tmp_path / "err.png"), "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert len(result["position_error_mm"]) == 5 and len(result["angle_error_deg"]) == 5
    assert (tmp_path / "err.png").stat().st_size > 1000
    proc = run_cli("train", "--data", str(tiny_data), "--out", str(tmp_path / "bad"), "--lr", "-1")
    assert proc.returncode == 2 and "lr" in proc.stderr and not (tmp_path / "bad").exists()


def test_compare_models_cli_resumes(tiny_data, tmp_path):
    out = tmp_path / "cmp"
    args = ("compare-models", "--data", str(tiny_data), "--out", str(out), "--archs", "det-mlp,analytical",
            "--epochs", "1", "--horizon", "5")
    proc = run_cli(*args)
    assert proc.returncode == 0, proc.stderr
    table = (out / "comparison.md").read_text()
    assert "det-mlp" in table and "analytical" in table and (out / "comparison.png").is_file()
    stamp = (out / "det-mlp.json").stat().st_mtime_ns
    assert run_cli(*args).returncode == 0
    assert (out / "det-mlp.json").stat().st_mtime_ns == stamp  # finished architectures are not redone


def test_tune_cli_sequential_resumes(tiny_data, tmp_path):
    args = ("tune", "--data", str(tiny_data), "--out", str(tmp_path / "hp"), "--epochs", "1", "--json")
    proc = run_cli(*args)
    assert proc.returncode == 0, proc.stderr
    best = json.loads(proc.stdout.strip().splitlines()[-1])
    assert set(best["best"]) == {"width", "batch_size", "lr", "layers", "members", "activation"}
    trials = (tmp_path / "hp" / "trials.jsonl").read_text().splitlines()
    assert len(trials) == best["trials"] == 8
    run_cli(*args)
    assert len((tmp_path / "hp" / "trials.jsonl").read_text().splitlines()) == 8


def test_tune_trials_on_ray_match_the_local_ones(tiny_data, tmp_path):
    """The sequential search's trials trained as Ray tasks (two at a time, a local Ray instance started and
    stopped by the run) score exactly as in this process."""
    pytest.importorskip("ray")
    common = ("--data", str(tiny_data), "--epochs", "1", "--json")
    local = run_cli("tune", "--out", str(tmp_path / "local"), *common)
    on_ray = run_cli("tune", "--out", str(tmp_path / "ray"), "--backend", "ray", "--workers", "2", *common,
                     timeout=1200)  # a Ray start on a loaded 2-core machine takes minutes
    assert local.returncode == 0 and on_ray.returncode == 0, on_ray.stderr
    def scores(name):
        lines = (tmp_path / name / "trials.jsonl").read_text().splitlines()
        return {json.dumps(json.loads(line)["params"], sort_keys=True): json.loads(line)["validation_nll"]
                for line in lines}

    assert scores("ray") == scores("local")


def test_tune_cli_optuna_resumes(tiny_data, tmp_path):
    pytest.importorskip("optuna")
    args = ("tune", "--data", str(tiny_data), "--out", str(tmp_path / "opt"), "--strategy", "optuna", "--trials", "2",
            "--epochs", "1", "--json")
    proc = run_cli(*args)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1])["trials"] == 2
    proc = run_cli(*args[:-4], "3", "--epochs", "1", "--json")
    assert json.loads(proc.stdout.strip().splitlines()[-1])["trials"] == 3  # continued the stored study


def test_collect_with_controller_policy(tmp_path):
    proc = run_cli("collect", "--out", str(tmp_path / "c"), "--episodes", "1", "--policy", "controller:mppi",
                   "--workers", "1", "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1])["samples"] > 5


def test_bench_refuses_another_suites_folder_before_the_progress_bar(tmp_path):
    (tmp_path / "suite.json").write_text('{"limits": "sim", "first_seed": 10000}')
    proc = run_cli("bench", "--suite", "real-profile", "--seeds", "1", "--out", str(tmp_path))
    assert proc.returncode == 2 and "other settings" in proc.stderr
    assert proc.stdout == "" and proc.stderr.count("\n") == 1 and not (tmp_path / "episodes").exists()


@pytest.mark.parametrize("args,needle,out_name", [
    (("train", "--data", "{empty}", "--out", "{out}"), "manifest.json", "out"),
    (("compare-models", "--data", "{empty}", "--out", "{out}"), "manifest.json", "out"),
    (("tune", "--data", "{empty}", "--out", "{out}"), "manifest.json", "out"),
    (("evaluate-model", "--data", "{empty}"), "manifest.json", None),
    (("collect", "--out", "{full}", "--episodes", "1"), "--resume", None),
])
def test_refused_before_any_progress_or_file(tmp_path, args, needle, out_name):
    """Validation comes first: a refused command draws no progress bar and leaves no folder behind."""
    (tmp_path / "empty").mkdir()
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "notes.txt").write_text("mine")
    proc = run_cli(*(a.format(empty=tmp_path / "empty", out=tmp_path / "out", full=tmp_path / "full") for a in args))
    assert proc.returncode == 2 and needle in proc.stderr
    assert proc.stdout == "" and proc.stderr.count("\n") == 1, proc.stderr  # the one error line, nothing before it
    if out_name:
        assert not (tmp_path / out_name).exists()
    assert (tmp_path / "full" / "notes.txt").read_text() == "mine"
