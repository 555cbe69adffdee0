"""Generated result tables: their cells by hand from a few records, and every marked table in the README and the
docs equal to what its committed records give."""

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from mobipush.errors import InputError
from mobipush.experiments import tables
from mobipush.experiments.tables import Row, documents, render, row_cells, stale_tables

ROOT = Path(__file__).resolve().parents[1]


def record(controller: str, seed: int, success: bool, accuracy: float, time: float, stop: str = "arrived") -> dict:
    return {"object": "box", "goal": [3.0, 0.0], "controller": controller, "seed": seed, "success": success,
            "accuracy": accuracy, "time": time, "path_length_object": 3.0 + accuracy, "path_length_robot": 3.2,
            "stop_reason": stop}


RECORDS = [record("mppi", 1, True, 0.10, 10.0), record("mppi", 2, True, 0.20, 12.0),
           record("mppi", 3, False, 1.0, 30.0, "collision"),
           record("sac", 1, True, 0.05, 8.0), record("sac", 2, True, 0.15, 9.0), record("sac", 3, True, 0.09, 9.5)]


def test_a_rows_cells_by_hand():
    mppi = row_cells(Row("free", "x", "mppi"), RECORDS)
    # success 2 of 3; accuracy (0.10 + 0.20) / 2; time 11.0; object path 3.15; one collision; no paired column
    assert mppi == "| free | 1-3 | mppi | 3 | 0.67 | 0.150 | 11.0 | 3.15 | 3.20 | 1 |  |"
    sac = row_cells(Row("free", "x", "sac"), RECORDS)
    # paired on seeds 1 and 2 (the MPPI failed seed 3): (0.05 - 0.10 + 0.15 - 0.20) / 2 = -0.05
    assert sac.startswith("| free | 1-3 | sac | 3 | 1.00 | 0.097 | 8.8 | 3.10 | 3.20 | 0 | -0.050 [")
    assert sac.endswith("(2 pairs) |")
    with pytest.raises(InputError, match="no adaptive episodes in results/x"):
        row_cells(Row("free", "x", "adaptive"), RECORDS)


def test_render_rewrites_only_the_marked_block(tmp_path, monkeypatch):
    folder = tmp_path / "results" / "toy" / "episodes"
    folder.mkdir(parents=True)
    for i, r in enumerate(RECORDS):
        (folder / f"{i}.json").write_text(json.dumps(r))
    monkeypatch.setitem(tables.TABLES, "toy", (Row("toy", "toy", "mppi"), Row("toy", "toy", "sac")))
    text = "before\n<!-- table:toy -->\nstale\n<!-- /table:toy -->\nafter\n"
    out = render(text, tmp_path / "results")
    assert out.startswith("before\n<!-- table:toy -->\n| suite |") and out.endswith("<!-- /table:toy -->\nafter\n")
    assert "| toy | 1-3 | mppi | 3 | 0.67 |" in out and "stale" not in out
    (tmp_path / "README.md").write_text(text)
    assert stale_tables([tmp_path / "README.md"], tmp_path / "results") == [f"{tmp_path / 'README.md'}: table toy"]
    from mobipush.cli import app

    result = CliRunner().invoke(app, ["tables", "--check", "--root", str(tmp_path)])
    assert result.exit_code == 1 and "stale:" in result.output
    assert CliRunner().invoke(app, ["tables", "--root", str(tmp_path)]).exit_code == 0
    assert (tmp_path / "README.md").read_text() == out
    assert CliRunner().invoke(app, ["tables", "--check", "--root", str(tmp_path)]).exit_code == 0


def test_every_marked_table_in_the_readme_and_docs_is_its_records():
    files = documents(ROOT)
    assert "<!-- table:evaluation -->" in (ROOT / "README.md").read_text()
    assert stale_tables(files, ROOT / "results") == [], "run `mobipush tables` and commit"


def _toy_folder(root: Path, name: str, records: list[dict]) -> None:
    folder = root / name / "episodes"
    folder.mkdir(parents=True)
    for i, r in enumerate(records):
        (folder / f"{i}.json").write_text(json.dumps(r))


def test_goal_matrix_and_block_tables_by_hand(tmp_path):
    from mobipush.experiments.tables import BlockChange, GoalTable, MatrixTable

    _toy_folder(tmp_path, "dev", RECORDS)
    _toy_folder(tmp_path, "eval", [{**r, "accuracy": r["accuracy"] + 0.01, "seed": r["seed"] + 100} for r in RECORDS])
    goal = GoalTable("dev", (("mppi", "MPPI"), ("sac", "SAC"))).markdown(tmp_path)
    # (3, 0) is Table 5.2's first goal: MPPI there 1.0 / 0.11 / 8.9, SAC 1.0 / 0.26 / 7.4
    assert "| (3, 0) | 0.67 / 0.150 / 11.0 (1.00 / 0.11 / 8.9) | 1.00 / 0.097 / 8.8 (1.00 / 0.26 / 7.4) |" in goal
    assert goal.rstrip().endswith("| all | 0.67 / 0.150 (1.00) | 1.00 / 0.097 (0.96) |")
    matrix = MatrixTable((("box", "the box"),), (("MPPI", "dev", "mppi"), ("SAC", "eval", "sac")),
                         ("thesis", {"box": 0.5})).markdown(tmp_path)
    assert "| the box | 0.67 / 0.150 m | 1.00 / 0.107 m | 0.50 |" in matrix
    change = BlockChange("toy", "dev", "eval", ("mppi",)).markdown(tmp_path)
    assert "| toy | mppi | 0.67 / 0.67 | 0.150 / 0.160 | +0.010 [" in change
    with pytest.raises(InputError, match="no sac episodes of cylinder"):
        MatrixTable((("cylinder", "c"),), (("SAC", "dev", "sac"),)).markdown(tmp_path)


def test_release_change_pairs_the_same_seeds_by_hand(tmp_path):
    from mobipush.experiments.tables import ReleaseChange

    _toy_folder(tmp_path, "before", RECORDS)
    after = [record("mppi", 1, True, 0.06, 9.0), record("mppi", 2, True, 0.10, 9.0), record("mppi", 3, True, 0.30, 20.0),
             record("sac", 1, True, 0.05, 8.0)]
    before = [*RECORDS[:2], record("mppi", 3, False, 2.0, 30.0, "timeout")]
    _toy_folder(tmp_path, "timed-out", before)
    _toy_folder(tmp_path, "after", after)
    table = ReleaseChange("toy", "timed-out", "after").markdown(tmp_path)
    # seeds 1 and 2 succeeded both times: (0.06 - 0.10 + 0.10 - 0.20) / 2 = -0.07; seed 3 timed out before only
    assert "| toy | (3, 0) | mppi | 0.67 / 1.00 | 1 / 0 | 0.150 / 0.153 | -0.070 [" in table
    assert "(2 pairs) |" in table and "| toy | all | mppi |" in table and "| sac |" not in table
    with pytest.raises(InputError, match="must both hold episode records"):
        ReleaseChange("toy", "before", "nowhere").markdown(tmp_path)


def test_pose_table_and_not_applicable_rows_by_hand(tmp_path):
    """Pose goals: success / position error / yaw error per goal heading, means over every episode; the baselines
    say not applicable, never a figure from the position alone."""
    folder = tmp_path / "poses" / "episodes"
    folder.mkdir(parents=True)
    poses = [(30.0, True, 0.08, 2.0), (30.0, False, 0.40, 35.0), (-60.0, True, 0.10, 6.0)]
    for i, (yaw, success, accuracy, yaw_error) in enumerate(poses):
        r = record("mppi", i, success, accuracy, 10.0) | {"goal": [3.0, 0.0, yaw], "yaw_error": yaw_error}
        (folder / f"{i}.json").write_text(json.dumps(r))
    text = tables.PoseTable("poses").markdown(tmp_path)
    lines = text.splitlines()
    assert lines[2] == f"| -60 deg | 1.00 / 0.100 / 6.0 | {tables.NOT_APPLICABLE} | {tables.NOT_APPLICABLE} |"
    assert lines[3].startswith("| +30 deg | 0.50 / 0.240 / 18.5 |")
    assert lines[4].startswith("| all | 0.67 / 0.193 / 14.3 |")
    row = row_cells(Row("poses", "poses", "sac", not_applicable=tables.NOT_APPLICABLE), [])
    assert row == f"| poses | - | sac | - | {tables.NOT_APPLICABLE} | - | - | - | - | - | - |"
    with pytest.raises(InputError, match="no pose-goal"):
        tables.PoseTable("poses").markdown(tmp_path / "nowhere")


def test_over_ros_table_pairs_each_push_with_its_in_process_seed_by_hand(tmp_path):
    """Table 5.6's analogue over ROS: the pushes over ROS beside the same seeds in process, paired where both
    succeeded; a push whose seed has no in-process record is refused, not left out."""
    in_process = [record("mppi", 1, True, 0.10, 10.0), record("mppi", 2, True, 0.20, 12.0),
                  record("mppi", 3, False, 1.0, 30.0)]
    in_process[2]["stop_reason"] = "collision"
    over = [record("mppi", 1, True, 0.06, 11.0), record("mppi", 2, True, 0.30, 13.0),
            record("mppi", 3, False, 2.0, 90.0, "timeout")]
    _toy_folder(tmp_path, "local", in_process)
    for push, step in zip(over, (50.0, 60.0, 90.0)):
        push["latency"] = {"act_median_ms": step}
    lines = [json.dumps({"controller": "mppi", "goal": p["goal"], "seed": p["seed"], "ros": p}) for p in over]
    (tmp_path / "pushes.jsonl").write_text("\n".join(lines) + "\n")
    table = tables.OverRos("pushes.jsonl", "local", ("mppi",)).markdown(tmp_path)
    # over ROS 2 of 3, accuracy (0.06 + 0.30) / 2 = 0.18, time 12.0, one timeout, no lost box, median step 60 ms;
    # in process 2 of 3 at 0.15 with one collision; paired on seeds 1 and 2: (0.06 - 0.10 + 0.30 - 0.20) / 2 = +0.03
    # (pushes without ``collision_stop`` ran before the node's collision stop: their collisions are not scored)
    row = "| (3, 0) | mppi | 3 | 0.67 | 0.180 | 12.0 | 1 | 0 | not scored | 60 | 0.67, 0.150, 1 | +0.030 ["
    assert row in table and "(2 pairs) |" in table and "| all |" not in table  # one goal: no pooled row
    over[2]["stop_reason"] = "collision"  # with the collision stop: the third push ends on one
    stopped = [json.dumps({"controller": "mppi", "goal": p["goal"], "seed": p["seed"], "ros": p,
                           "collision_stop": True}) for p in over]
    (tmp_path / "pushes.jsonl").write_text("\n".join(stopped) + "\n")
    table = tables.OverRos("pushes.jsonl", "local", ("mppi",)).markdown(tmp_path)
    assert "| (3, 0) | mppi | 3 | 0.67 | 0.180 | 12.0 | 0 | 0 | 1 | 60 |" in table
    (tmp_path / "pushes.jsonl").write_text("\n".join(stopped[:2] + lines[2:]) + "\n")
    mixed = tables.OverRos("pushes.jsonl", "local", ("mppi",)).markdown(tmp_path)
    assert "| 12.0 | 1 | 0 | scored in 2 pushes only | 60 |" in mixed
    (tmp_path / "pushes.jsonl").write_text(lines[0].replace('"seed": 1', '"seed": 9') + "\n")
    with pytest.raises(InputError, match="lacks in-process records"):
        tables.OverRos("pushes.jsonl", "local", ("mppi",)).markdown(tmp_path)
