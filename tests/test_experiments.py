"""Experiment suites: configs, identical seeds, resume, reports and statistics."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from mobipush.errors import InputError
from mobipush.experiments import SuiteConfig, episode_specs, load_records, load_suite, report_suite, run_suite
from mobipush.experiments.report import (
    holm,
    markdown_report,
    paired_bootstrap_ci,
    paired_tests,
    relative_differences,
    summarise,
)


def record(controller, seed, accuracy, time=10.0, success=True, goal=(3.0, 0.0), obj="box"):
    return {"suite": "t", "object": obj, "goal": list(goal), "controller": controller, "seed": seed,
            "success": success, "success_at_0_2": success and accuracy < 0.2, "success_at_0_1": success and accuracy < 0.1,
            "accuracy": accuracy, "time": time, "path_length_object": 3.0, "path_length_robot": 3.2,
            "stop_reason": "reached" if success else "timeout"}


def test_summary_rates_and_means_by_hand():
    records = [record("mppi", 0, 0.05), record("mppi", 1, 0.15), record("mppi", 2, 0.9, success=False)]
    (s,) = summarise(records)
    assert s.episodes == 3 and s.success == pytest.approx(2 / 3)
    assert s.success_at_0_2 == pytest.approx(2 / 3) and s.success_at_0_1 == pytest.approx(1 / 3)
    assert s.mean["accuracy"] == pytest.approx(0.10) and s.std["accuracy"] == pytest.approx(0.05)


def test_relative_differences_like_the_thesis():
    records = [record("mppi", k, 0.1, time=9.0) for k in range(3)] + [record("sac", k, 0.2, time=8.0) for k in range(3)]
    rel = relative_differences(summarise(records))
    assert rel["sac"]["accuracy"] == pytest.approx(0.5)  # "50% more accurate"
    assert rel["sac"]["time"] == pytest.approx(-1 / 8)  # mppi is 12.5% slower


def test_holm_by_hand():
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert math.isnan(holm([float("nan"), 0.02])[0]) and holm([float("nan"), 0.02])[1] == pytest.approx(0.02)


def test_paired_statistics_detect_a_real_difference_only():
    rng = np.random.default_rng(0)
    base = rng.uniform(0.05, 0.15, 20)
    records = [record("mppi", k, base[k]) for k in range(20)]
    records += [record("adaptive", k, base[k] + 0.1 + rng.normal(0, 0.01)) for k in range(20)]  # worse
    records += [record("sac", k, base[k] + rng.normal(0, 0.01)) for k in range(20)]  # the same
    tests = {(t.baseline, t.goal is None): t for t in paired_tests(records)}
    worse, same = tests[("adaptive", False)], tests[("sac", False)]
    assert worse.pairs == 20 and worse.significant and worse.ci_low > 0.08
    assert not same.significant and same.ci_low < 0 < same.ci_high
    low, high = paired_bootstrap_ci(np.full(10, 0.3))
    assert low == pytest.approx(0.3) and high == pytest.approx(0.3)


def test_failed_episodes_are_left_out_of_the_pairs():
    records = [record("mppi", k, 0.1) for k in range(8)] + [record("sac", k, 0.3, success=k < 5) for k in range(8)]
    (per_goal, pooled) = paired_tests(records)
    assert per_goal.pairs == 5 and pooled.pairs == 5


def test_same_seeds_for_every_controller():
    suite = SuiteConfig(name="t", goals=((3.0, 0.0), (2.0, 1.0)), seeds=3, objects=("box", "cylinder"))
    specs = episode_specs(suite)
    assert len(specs) == 2 * 2 * 3 * 3
    seeds = {c: sorted(s.seed for s in specs if s.controller == c) for c in suite.controllers}
    assert seeds["mppi"] == seeds["adaptive"] == seeds["sac"] == sorted(suite.seed_list * 4)
    assert len({s.key for s in specs}) == len(specs)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("suite")
    suite = SuiteConfig(name="tiny", goals=((3.0, 0.0),), seeds=2, controllers=("adaptive",), first_seed=1000)
    records = run_suite(suite, out, workers=1)
    return suite, out, records


def test_initial_conditions_identical_across_controllers(tmp_path):
    suite = SuiteConfig(name="t", goals=((2.0, 1.0),), seeds=1, controllers=("adaptive", "mppi"))
    records = run_suite(suite, tmp_path, workers=1)
    first = {r["controller"]: np.array(r["trajectory"]["object"][0]) for r in records}
    robot = {r["controller"]: np.array(r["trajectory"]["robot"][0]) for r in records}
    assert np.allclose(first["adaptive"], first["mppi"]) and np.allclose(robot["adaptive"], robot["mppi"])


def test_resume_skips_finished_episodes(tiny_run):
    suite, out, records = tiny_run
    assert len(records) == 2 and all(r["controller"] == "adaptive" for r in records)
    victim = out / "episodes" / f"{episode_specs(suite)[1].key}.json"
    kept = (out / "episodes" / f"{episode_specs(suite)[0].key}.json").read_text()
    victim.unlink()
    calls = []
    again = run_suite(suite, out, workers=1, progress=lambda done, total, key: calls.append((done, total, key)))
    assert calls[0] == (1, 2, "") and calls[-1][0] == 2 and len(calls) == 2  # only the missing one ran
    assert (out / "episodes" / f"{episode_specs(suite)[0].key}.json").read_text() == kept
    assert [r["seed"] for r in again] == [1000, 1001]
    with pytest.raises(InputError, match="other settings"):
        run_suite(SuiteConfig(name="tiny", goals=((3.0, 0.0),), seeds=2, controllers=("adaptive",),
                              first_seed=1000, limits="real"), out)


def test_resume_refuses_episodes_of_other_controller_settings(tmp_path, monkeypatch):
    from dataclasses import replace

    from mobipush.experiments import execution
    from mobipush.registry import default_registry

    suite = SuiteConfig(name="t", goals=((3.0, 0.0),), seeds=2, controllers=("adaptive",), first_seed=1000)
    first = run_suite(suite, tmp_path)
    assert first[0]["settings"]["adaptive"]["push_direction"] == "face"
    assert len(run_suite(suite, tmp_path)) == 2  # same settings: resumes without running anything

    def changed_registry():  # the adaptive controller built with another gain: its own settings say so
        from mobipush.control.adaptive import AdaptiveConfig, AdaptivePushing

        registry = default_registry()
        entry = registry.entry("adaptive")
        registry.register(replace(entry, build=lambda r: AdaptivePushing(AdaptiveConfig(k_gamma=9.0))), replace=True)
        return registry

    monkeypatch.setattr(execution, "default_registry", changed_registry)
    with pytest.raises(InputError, match=r"2 episode\(s\).*other controller settings.*adaptive.k_gamma"):
        run_suite(suite, tmp_path)
    # records from before settings were kept are accepted as they are
    for file in (tmp_path / "episodes").glob("*.json"):
        legacy = json.loads(file.read_text())
        del legacy["settings"]
        file.write_text(json.dumps(legacy))
    assert len(run_suite(suite, tmp_path)) == 2


def test_controller_settings_follow_the_defaults():
    from mobipush.control.push_cost import PushCostWeights
    from mobipush.registry import controller_settings

    mppi = controller_settings("mppi", samples=1024)
    assert mppi["mppi"]["samples"] == 1024 and "seed" not in mppi["mppi"]
    assert mppi["pushing"]["weights"]["c4_angle"] == PushCostWeights().c4_angle
    assert mppi["pushing"]["limits"] == "sim" and controller_settings("mppi", limits="real") != mppi
    assert controller_settings("adaptive", obj="cylinder")["adaptive"]["push_direction"] == "line"
    assert len(controller_settings("sac")["sac"]["sha256"]) == 64
    with pytest.raises(InputError, match="unknown controller"):
        controller_settings("pid")


def test_parallel_workers_give_the_same_records(tiny_run, tmp_path):
    suite, _, serial = tiny_run
    parallel = run_suite(suite, tmp_path, workers=2)
    assert [(r["seed"], r["accuracy"], r["time"]) for r in parallel] == [(r["seed"], r["accuracy"], r["time"])
                                                                           for r in serial]


def test_corrupt_episode_file_is_named(tmp_path):
    suite = SuiteConfig(name="t", goals=((3.0, 0.0),), seeds=1, controllers=("adaptive",))
    (tmp_path / "episodes").mkdir()
    bad = tmp_path / "episodes" / f"{episode_specs(suite)[0].key}.json"
    bad.write_text('{"half": ')
    with pytest.raises(InputError, match=bad.name):
        load_records(tmp_path)


def test_report_from_a_tiny_run(tiny_run):
    suite, out, records = tiny_run
    summary = report_suite(suite, out, figures=True)
    assert summary["complete"] and summary["overall"]["box"]["adaptive"]["episodes"] == 2
    md = (out / "summary.md").read_text()
    assert "| (3, 0) | adaptive |" in md and "Accuracy [m]" in md
    lines = (out / "episodes.csv").read_text().splitlines()
    assert lines[0].startswith("suite,scene,object,goal_x,goal_y,goal_yaw,controller,seed,success") and len(lines) == 3
    json.loads((out / "summary.json").read_text())  # strict JSON
    assert (out / "trajectories.png").stat().st_size > 10000 and (out / "distributions.png").stat().st_size > 10000


def test_markdown_has_every_controller_and_the_stats():
    records = [record(c, k, a + 0.01 * k) for c, a in (("mppi", 0.05), ("adaptive", 0.2)) for k in range(8)]
    md = markdown_report("t", records)
    assert md.index("| mppi |") < md.index("| adaptive |")
    assert "## Relative differences" in md and "| box | adaptive | +" in md and "Wilcoxon" in md


def test_a_suite_runs_sac_with_the_policy_it_names(tmp_path):
    """``policy`` picks the SAC policy a suite evaluates (a candidate from ``train-sac``); its hash goes into
    the records; a folder without a policy is refused by name."""
    import shutil

    from mobipush.core.assets import DEFAULT_POLICY, asset_path
    from mobipush.experiments.execution import EpisodeSpec, run_one

    candidate = tmp_path / "candidate"
    shutil.copytree(asset_path(DEFAULT_POLICY), candidate)
    shipped = SuiteConfig(name="p", controllers=("sac",), goals=((1.5, 0.0),), seeds=1)
    named = replace(shipped, policy=str(candidate))
    spec = EpisodeSpec("box", (1.5, 0.0), "sac", shipped.first_seed)
    a, b = run_one(shipped, spec, False), run_one(named, spec, False)
    assert a["settings"]["sac"]["policy"] == "default" and b["settings"]["sac"]["policy"] == str(candidate)
    assert a["settings"]["sac"]["sha256"] == b["settings"]["sac"]["sha256"]  # the same file, the same hash
    assert a["accuracy"] == b["accuracy"]
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="empty"):
        SuiteConfig(name="p", controllers=("sac",), policy=str(tmp_path / "empty"))


def test_suite_files_and_bad_values(tmp_path):
    assert load_suite("free").seeds == 30 and len(load_suite("free").goals) == 6
    assert load_suite("objects").objects == ("cylinder", "extra-box")
    assert load_suite("real-profile").limits == "real" and load_suite("real-profile").pose_noise
    from pathlib import Path

    example = load_suite(Path(__file__).parents[1] / "configs" / "suites" / "example.toml")
    assert example.name == "example" and len(example.objects) == 2
    good = tmp_path / "mine.toml"
    good.write_text('goals = [[3.0, 0.0]]\nseeds = 4\ncontrollers = ["adaptive"]\nobjects = ["cylinder"]\n')
    suite = load_suite(good)
    assert suite.name == "mine" and suite.goals == ((3.0, 0.0),) and suite.seed_list == list(range(10000, 10004))
    (tmp_path / "typo.toml").write_text("seedz = 3\n")
    with pytest.raises(InputError, match="seedz"):
        load_suite(tmp_path / "typo.toml")
    (tmp_path / "broken.toml").write_text("seeds = [\n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_suite(tmp_path / "broken.toml")
    with pytest.raises(InputError, match="magic"):
        SuiteConfig(name="x", controllers=("magic",))
    with pytest.raises(InputError, match="seeds"):
        SuiteConfig(name="x", seeds=0)
    with pytest.raises(InputError, match="neither"):
        load_suite("no-such-suite")


def test_every_experiment_is_one_kind_of_thing(tmp_path):
    """Suites, suite groups, fault sweeps, ablation studies and robot groups load by one name table into one
    Experiment: members and their folders, overrides, --robot where it applies, and a clear error for a name that
    is neither built in nor a file."""
    from mobipush.experiments.kinds import BUILTIN_EXPERIMENTS, Experiment, load_experiment

    kinds = {name: load_experiment(name).kind.name for name in BUILTIN_EXPERIMENTS}
    assert kinds["free"] == "suite" and kinds["obstacles"] == "suite group" and kinds["faults"] == "fault sweep"
    assert kinds["ablations"] == "ablation study"
    free = load_experiment("free")
    assert free.folders(tmp_path) == [(free.config, tmp_path)] and free.members == (free.config,)
    obstacles = load_experiment("obstacles")
    assert [folder.name for _, folder in obstacles.folders(tmp_path)] == ["clutter-turn", "clutter-detour"]
    fewer = free.with_overrides(seeds=2, controllers=["adaptive"])
    assert fewer.config.seeds == 2 and fewer.config.controllers == ("adaptive",)
    assert {m.robot for m in obstacles.with_robot("jackal").members} == {"jackal"}
    with pytest.raises(InputError, match="--robot applies to a suite or a suite group"):
        load_experiment("faults").with_robot("jackal")
    with pytest.raises(InputError, match="neither a built-in one"):
        load_experiment("no-such-experiment")
    with pytest.raises(TypeError):
        Experiment("free")


# ----------------------------------------------------------------------------- seed blocks
def test_seed_blocks_are_declared_once_and_name_every_seed():
    from mobipush.core.seeds import DEVELOPMENT_SEEDS, EVALUATION_SEEDS, block_of, first_seed, refuse_for_tuning

    assert (block_of(3000), block_of(10029), block_of(100000), block_of(100999), block_of(101000)) == (
        "tuning", "development", "evaluation", "evaluation", "tuning")
    assert first_seed("development") == DEVELOPMENT_SEEDS.start == 10000
    assert first_seed("evaluation") == EVALUATION_SEEDS.start == 100000
    assert not set(DEVELOPMENT_SEEDS) & set(EVALUATION_SEEDS)
    refuse_for_tuning(range(3000, 3013))
    with pytest.raises(InputError, match="my script: seed 100003 is in the evaluation block"):
        refuse_for_tuning([2999, 100003], "my script")
    with pytest.raises(InputError, match="seed block 'held'"):
        first_seed("held")


def test_bench_block_moves_every_member_to_the_block_and_evaluation_needs_a_clean_tree(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    import mobipush.core.source as source
    from mobipush.cli import app
    from mobipush.experiments.kinds import load_experiment

    group = load_experiment("obstacles").with_overrides(first_seed=100000)
    assert [m.first_seed for m in group.config.members] == [100000, 100000]
    assert load_experiment("free").with_overrides(seeds=2).config.seed_list == [10000, 10001]
    monkeypatch.setattr(source, "source_commit", lambda path=None: ("0" * 40, True))
    refused = CliRunner().invoke(app, ["bench", "--suite", "free", "--block", "evaluation", "--seeds", "1",
                                       "--out", str(tmp_path / "x")])
    assert refused.exit_code != 0 and "clean git checkout" in str(refused.exception or refused.output)
    assert not (tmp_path / "x").exists()
    unknown = CliRunner().invoke(app, ["bench", "--suite", "free", "--block", "later", "--out", str(tmp_path / "y")])
    assert unknown.exit_code != 0 and "seed block 'later'" in str(unknown.exception or unknown.output)


# ----------------------------------------------------------------------------- arrival radius
def test_arrival_radius_is_a_suite_setting_that_reaches_the_protocol_and_the_mppi(tmp_path):
    from mobipush.core import EpisodeProtocol
    from mobipush.experiments.execution import ControllerCache
    from mobipush.experiments.kinds import load_experiment
    from mobipush.experiments.runner import check_output

    free = load_suite("free")
    assert free.protocol() == EpisodeProtocol()  # 0.09 m, reach 0.05 m: as before the setting
    assert "arrival_radius" not in free.to_dict()  # so earlier suite files and records read the same
    precise = replace(free, arrival_radius=0.03)
    protocol = precise.protocol()
    assert (protocol.arrival_radius, protocol.reach_radius) == (0.03, 0.03)  # the reach stop must not end it at 0.05
    assert replace(free, arrival_radius=0.2).protocol().reach_radius == 0.05
    assert replace(free, arrival_radius=0.03, stop="own").protocol().arrival_radius is None
    assert precise.to_dict()["arrival_radius"] == 0.03
    controller = ControllerCache(precise).controller(next(s for s in episode_specs(precise) if s.controller == "mppi"))
    assert controller.pushing.arrival_radius == 0.03
    assert ControllerCache(free).request("mppi", "box").arrival_radius is None
    group = load_experiment("obstacles").with_arrival_radius(0.05)
    assert {m.arrival_radius for m in group.members} == {0.05}
    with pytest.raises(InputError, match="--arrival-radius applies to a suite or a suite group"):
        load_experiment("faults").with_arrival_radius(0.03)
    for bad in (0.0, -0.1, float("nan"), 2.0):
        with pytest.raises(InputError, match="arrival_radius"):
            replace(free, arrival_radius=bad)
    old = tmp_path / "old"
    old.mkdir()
    (old / "suite.json").write_text(json.dumps(free.to_dict()))  # a folder from before the setting
    check_output(free, old)
    with pytest.raises(InputError, match="arrival_radius"):
        check_output(precise, old)
