"""mobipush tune-controller: overrides through the registry reach the controller, bad ones and evaluation seeds are
refused, and the figures match a suite's episodes."""

import json

import pytest

from mobipush.errors import InputError
from mobipush.experiments.tuning import case_result, controller_options, parse_overrides, run_tuning, summarize, tuning_suite


def test_overrides_are_parsed_by_section():
    got = parse_overrides(["weights.c4_angle=20", "pushing.nominal_command=[0.5, 0]", "mppi.horizon=30",
                           "corridor.c11_path_angle=10", "planner.heading_weight=0", "adaptive.push_speed=0.4",
                           "follower.lookahead=1.2", "critics.variance.enabled=false", "critics.angle.weight=25"])
    assert got == {"weights": {"c4_angle": 20}, "pushing": {"nominal_command": (0.5, 0)}, "mppi": {"horizon": 30},
                   "corridor": {"c11_path_angle": 10}, "planner": {"heading_weight": 0},
                   "adaptive": {"push_speed": 0.4}, "follower": {"lookahead": 1.2},
                   "critics": {"variance": {"enabled": False}, "angle": {"weight": 25}}}
    for bad in ("c4_angle=20", "cost.c4_angle=20", "weights.c4_angle", "weights.c4_angle=lots", "a.b.c.d=1"):
        with pytest.raises(InputError, match="--set"):
            parse_overrides([bad])


def test_overrides_become_the_registrys_options_for_their_controller():
    overrides = parse_overrides(["weights.c4_angle=20", "pushing.stall_radius=0", "mppi.horizon=30"])
    assert controller_options("mppi", overrides) == {"stall_radius": 0, "weights": {"c4_angle": 20},
                                                     "mppi": {"horizon": 30}}
    assert controller_options("adaptive", parse_overrides(["adaptive.push_speed=0.4", "follower.lookahead=1"])) == \
        {"push_speed": 0.4, "lookahead": 1}
    with pytest.raises(InputError, match="weights.*not a setting of adaptive"):
        controller_options("adaptive", overrides)
    with pytest.raises(InputError, match="choose mppi or adaptive"):
        controller_options("sac", {})


def test_development_and_evaluation_seeds_are_refused():
    with pytest.raises(InputError, match="seed 10000 is in the development block"):
        tuning_suite("mppi", {}, range(9998, 10003))
    with pytest.raises(InputError, match="seed 100000 is in the evaluation block .100000-100999."):
        tuning_suite("mppi", {}, range(100000, 100002))
    assert tuning_suite("mppi", {}, range(11000, 11002)).first_seed == 11000  # between the blocks: tuning seeds
    with pytest.raises(InputError, match="range A-B"):
        tuning_suite("mppi", {}, range(3000, 3000))


def test_an_override_reaches_the_episode_and_the_records_settings():
    from mobipush.experiments.execution import ControllerCache, EpisodeSpec, run_one

    suite = tuning_suite("mppi", parse_overrides(["pushing.arrival_radius=0.5", "pushing.stall_radius=0",
                                                  "mppi.horizon=12"]), range(3, 4), [(1.5, 0.0)])
    cache = ControllerCache(suite)
    record = run_one(suite, EpisodeSpec("box", (1.5, 0.0), "mppi", 3), True, cache)
    case = case_result(record)
    # stopping 0.5 m out leaves the box about that far from the goal
    assert case.success and 0.35 < case.accuracy < 0.55 and case.time > 0 and 0 <= case.creep <= case.time
    assert record["settings"]["mppi"]["horizon"] == 12 and record["settings"]["pushing"]["arrival_radius"] == 0.5
    bad = tuning_suite("mppi", parse_overrides(["weights.no_such_field=1"]), range(3, 4), [(1.5, 0.0)])
    with pytest.raises(InputError, match="no_such_field"):
        ControllerCache(bad).controller(EpisodeSpec("box", (1.5, 0.0), "mppi", 3))


def test_the_adaptive_controller_takes_its_own_overrides_in_worker_processes():
    slow = run_tuning(tuning_suite("adaptive", parse_overrides(["adaptive.push_speed=0.2"]), range(3, 4),
                                   [(3.0, 0.0)]), workers=1)
    fast = run_tuning(tuning_suite("adaptive", {}, range(3, 4), [(3.0, 0.0)]), workers=1)
    assert slow[0].success and fast[0].success
    assert slow[0].time > 1.4 * fast[0].time  # under half the push speed (0.449 m/s by default): much longer
    summary = summarize(slow + fast)
    assert summary["(3.0, 0.0)"]["success"] == 1.0 and summary["all"]["time"] == pytest.approx(
        round((slow[0].time + fast[0].time) / 2, 3))


def test_the_command_prints_the_table_and_logs_a_json_line(tmp_path):
    from typer.testing import CliRunner

    from mobipush.cli import app

    log, figure = tmp_path / "tune.jsonl", tmp_path / "pushes.png"
    result = CliRunner().invoke(app, ["tune-controller", "--controller", "adaptive", "--goals", "1.5,0",
                                      "--seeds", "3-4", "--workers", "1", "--log", str(log),
                                      "--set", "adaptive.push_speed=0.3", "--figure", str(figure)])
    assert result.exit_code == 0, result.output
    as_json = CliRunner().invoke(app, ["tune-controller", "--controller", "adaptive", "--goals", "1.5,0",
                                       "--seeds", "3-4", "--workers", "1", "--json"])
    printed = json.loads(as_json.output.strip().splitlines()[-1])
    assert {"commit", "git_dirty"} <= set(printed) and printed["(1.5, 0.0)"]["success"] == 1.0  # --json names it too
    assert "(1.5, 0.0)" in result.output and "all" in result.output
    line = json.loads(log.read_text())
    assert line["set"] == ["adaptive.push_speed=0.3"] and line["(1.5, 0.0)"]["success"] == 1.0
    assert set(line) >= {"commit", "git_dirty"} and isinstance(line["git_dirty"], bool)  # the code that made it
    assert sum(line["stops"].values()) == 1 and f"stops: {next(iter(line['stops']))} 1" in result.output
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and figure.stat().st_size > 10_000
    wrong = CliRunner().invoke(app, ["tune-controller", "--figure", str(tmp_path / "pushes.pdf")])
    assert wrong.exit_code != 0 and "give a .png file" in str(wrong.exception or wrong.output)
    for held_out in ("10000-10002", "100005-100006"):
        refused = CliRunner().invoke(app, ["tune-controller", "--seeds", held_out])
        assert refused.exit_code != 0 and "block" in str(refused.exception or refused.output)


def test_a_tuning_run_plans_with_the_model_it_names_and_refuses_another_robots():
    from mobipush.experiments.execution import ControllerCache, EpisodeSpec, run_one

    spec = EpisodeSpec("box", (1.5, 0.0), "mppi", 3)
    suite = tuning_suite("mppi", parse_overrides(["pushing.arrival_radius=0.5"]), range(3, 4), [(1.5, 0.0)],
                         robot="jackal", model="box-jackal-learned")
    record = run_one(suite, spec, True, ControllerCache(suite))
    assert record["settings"]["model"] == "box-jackal-learned" and record["success"]
    husky_model = tuning_suite("mppi", {}, range(3, 4), [(1.5, 0.0)], robot="jackal", model="box-sim")
    with pytest.raises(InputError, match="husky"):
        ControllerCache(husky_model).controller(spec)
