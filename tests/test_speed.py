"""mobipush bench speed: every part timed into one record with its provenance; bad parts refused."""

import json

import pytest

from mobipush.errors import InputError
from mobipush.speed import PARTS, bench_speed, planning_speed, world_speed


def test_the_world_runs_faster_than_real_time_and_reports_what_it_timed():
    row = world_speed(2.0, "cylinder")
    assert row["object"] == "cylinder" and row["sim_seconds"] == 2.0
    assert row["real_time_factor"] > 1.0 and row["control_steps_per_second"] > 10.0  # 20 steps in 2 s sim
    assert row["wall_seconds"] == pytest.approx(2.0 / row["real_time_factor"], rel=0.1)


def test_planning_stages_add_up():
    from mobipush.spec.scenes import load_scene

    scene = load_scene("clutter-detour")
    row = planning_speed(scene.bounds, scene.obstacles, (0.0, 0.0), scene.goals[0], repeats=1)
    stages = row["costmap_ms"] + row["voronoi_ms"] + row["path_ms"] + row["corridor_ms"]
    assert row["costmap_to_corridor_ms"] == pytest.approx(stages, abs=0.3)
    assert row["replan_ms"] == pytest.approx(row["path_ms"] + row["corridor_ms"] + row["fields_ms"], abs=0.3)
    assert row["cells"] == [104, 176]


def test_a_record_of_the_step_carries_its_provenance():
    record = bench_speed(["step"], samples=16)
    assert set(record) >= {"commit", "git_dirty", "cpu", "settings", "step"} and "world" not in record
    assert record["cpu"]["family"] in ("avx2", "avx512", "amx", "other") or record["cpu"]["family"]
    step = record["step"]
    assert 0 < step["back_to_back"]["median_ms"] <= step["back_to_back"]["p95_ms"] <= step["back_to_back"]["p99_ms"]
    assert record["settings"]["samples"] == 16 and record["settings"]["parts"] == ["step"]


def test_the_step_is_timed_on_the_threads_asked_for():
    import torch

    before = torch.get_num_threads()
    try:
        record = bench_speed(["step"], samples=16, threads=2)
        assert record["torch_threads"] == 2 and torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
    with pytest.raises(InputError, match="threads=0"):
        bench_speed(["step"], threads=0)


def test_bad_parts_and_settings_are_refused():
    with pytest.raises(InputError, match="parts \\['warp'\\]"):
        bench_speed(["world", "warp"])
    with pytest.raises(InputError, match="must be positive"):
        bench_speed(["world"], world_seconds=0.0)
    assert PARTS == ("world", "planning", "step", "ros")


def test_the_command_writes_one_json_record(tmp_path):
    from typer.testing import CliRunner

    from mobipush.cli import app

    out = tmp_path / "speed.json"
    result = CliRunner().invoke(app, ["bench", "speed", "--parts", "world,planning", "--quick", "--out", str(out)])
    assert result.exit_code == 0, result.output
    record = json.loads(out.read_text())
    assert record["command"].startswith("mobipush") and len(record["world"]) == 2 and "lab" in record["planning"]
    assert record["settings"]["world_seconds"] == 10.0  # --quick
    wrong = CliRunner().invoke(app, ["bench", "sped"])
    assert wrong.exit_code != 0 and "the only argument is 'speed'" in str(wrong.exception)
    text = CliRunner().invoke(app, ["bench", "speed", "--out", str(tmp_path / "speed.txt")])
    assert text.exit_code != 0 and "one JSON file" in str(text.exception)
