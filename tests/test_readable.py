"""Human-readable summaries carry units and a sensible precision; --json keeps the raw numbers."""

import json

from mobipush.cli.readable import format_value, summary_lines
from tests._cli import run_cli


def test_quantities_get_their_units():
    assert format_value("accuracy", 0.08449455272159882) == "0.084 m"
    assert format_value("time", 9.5) == "9.5 s"
    assert format_value("coverage", 0.9828693790149893) == "98.3 %"
    assert format_value("nll", -4.363409042358398) == "-4.363 nats"
    assert format_value("position_error_mm_at_horizon", 12.345) == "12.3 mm"
    assert format_value("angle_error_deg_at_horizon", 1.23456) == "1.23 deg"
    assert format_value("planning_ms", 3.14159) == "3.14 ms"
    assert format_value("min_corridor_radius_m", 0.41234) == "0.412 m"
    assert format_value("goal", [3.0, -1.5]) == "(3, -1.5) m"
    assert format_value("success", True) == "yes" and format_value("success_at_0_1", False) == "no"
    assert format_value("samples", 123456) == "123,456"
    assert format_value("sim_dt", 0.004) == "4 ms"
    assert format_value("something", 0.123456789) == "0.1235"  # no unit known: four significant digits


def test_summary_lines_align_the_colons():
    lines = summary_lines({"accuracy": 0.1, "path_length_robot": 3.0, "seed": 0})
    assert len({line.index(":") for line in lines}) == 1
    assert lines[1].strip() == "robot path: 3.000 m"


def test_push_summary_reads_with_units_and_json_stays_raw():
    text = run_cli("push", "--goal", "2,0", "--controller", "adaptive").stdout
    assert "accuracy: " in text and " m\n" in text and "pushing time: " in text and " s\n" in text
    raw = json.loads(run_cli("push", "--goal", "2,0", "--controller", "adaptive", "--json").stdout.splitlines()[-1])
    assert isinstance(raw["accuracy"], float) and raw["goal"] == [2.0, 0.0] and raw["success"] in (True, False)
