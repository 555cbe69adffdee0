"""The suite runner's ways to run: one by one, batched in lockstep, and on Ray; the same records from each (the
batch precision marks its own), and the device path on a GPU when there is one."""

import json

import pytest
import torch

from mobipush.experiments.execution import batch_specs, episode_specs
from mobipush.experiments.runner import run_suite
from mobipush.experiments.suites import SuiteConfig
from tests._cli import run_cli

SUITE = SuiteConfig(name="backends", goals=((3.0, 0.0), (2.0, 1.0)), seeds=2, controllers=("mppi", "adaptive"),
                    samples=64)


def keyed(records):
    return {(r["controller"], tuple(r["goal"]), r["seed"]): r for r in records}


@pytest.fixture(scope="module")
def one_by_one(tmp_path_factory):
    return keyed(run_suite(SUITE, tmp_path_factory.mktemp("local"), workers=1))


def test_chunks_group_one_controller_and_object_and_keep_the_rest_alone():
    chunks = batch_specs(SUITE, episode_specs(SUITE), batch=3)
    assert sorted(len(c) for c in chunks if c[0].controller == "mppi") == [1, 3]
    assert all(len(c) == 1 for c in chunks if c[0].controller == "adaptive")  # no sibling(): run alone
    assert sum(len(c) for c in chunks) == len(episode_specs(SUITE))


def test_batched_records_equal_the_one_by_one_records(tmp_path, one_by_one):
    batched = keyed(run_suite(SUITE, tmp_path, workers=2, batch=4))
    assert batched == one_by_one


def test_batch_precision_is_marked_in_its_records(tmp_path):
    suite = SuiteConfig(name="bf", goals=((3.0, 0.0),), seeds=2, controllers=("mppi",), samples=64)
    records = run_suite(suite, tmp_path, batch=2, precision="batch")
    assert all(r["runner"] == {"batch_precision": "batch"} for r in records)


def test_ray_backend_gives_the_local_records(tmp_path, one_by_one):
    pytest.importorskip("ray")
    records = keyed(run_suite(SUITE, tmp_path, workers=2, batch=2, backend="ray"))  # starts and stops local Ray
    assert records == one_by_one
    import ray

    assert not ray.is_initialized()


@pytest.mark.parametrize("args,needle", [
    (("--batch", "0"), "--batch"),
    (("--precision", "half"), "--precision"),
    (("--backend", "spark"), "--backend"),
    (("--address", "auto"), "--backend ray"),
    (("--device", "tpu"), "--device"),
])
def test_bench_refuses_bad_runner_options(args, needle, tmp_path):
    proc = run_cli("bench", "--seeds", "1", "--out", str(tmp_path / "x"), *args)
    assert proc.returncode == 2 and needle in proc.stderr and not (tmp_path / "x").exists()


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA GPU")
def test_push_on_the_gpu_matches_the_cpu_closely():
    cpu = json.loads(run_cli("push", "--goal", "3,0", "--samples", "256", "--json").stdout.splitlines()[-1])
    gpu = json.loads(run_cli("push", "--goal", "3,0", "--samples", "256", "--device", "cuda",
                             "--json").stdout.splitlines()[-1])
    assert gpu["success"] and abs(gpu["accuracy"] - cpu["accuracy"]) < 0.1


def test_corridor_episodes_batch_with_their_own_planners(tmp_path):
    """Between obstacles each batched episode keeps its own corridor planner (a sibling): same records."""
    suite = SuiteConfig(name="corridor", scene="clutter-turn", controllers=("mppi",), seeds=2, samples=64)
    alone = keyed(run_suite(suite, tmp_path / "alone"))
    together = keyed(run_suite(suite, tmp_path / "together", batch=2))
    assert together == alone and all(r["success"] for r in alone.values())
