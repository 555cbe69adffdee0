"""benchmarks/tune_pushing.py: the overrides reach the controller and bad ones are refused."""

import pytest
from conftest import load_benchmark


@pytest.fixture(scope="module")
def tune():
    return load_benchmark("tune_pushing")


def test_overrides_are_parsed_by_section(tune):
    got = tune.parse_overrides(["weights.c4_angle=20", "pushing.nominal_command=[0.5, 0]", "mppi.horizon=30",
                                "corridor.c11_path_angle=10", "planner.heading_weight=0", "adaptive.push_speed=0.4",
                                "follower.lookahead=1.2"])
    assert got == {"weights": {"c4_angle": 20}, "pushing": {"nominal_command": (0.5, 0)}, "mppi": {"horizon": 30},
                   "corridor": {"c11_path_angle": 10}, "planner": {"heading_weight": 0},
                   "adaptive": {"push_speed": 0.4}, "follower": {"lookahead": 1.2}}
    for bad in ("c4_angle=20", "cost.c4_angle=20", "weights.c4_angle"):
        with pytest.raises(SystemExit, match="--set"):
            tune.parse_overrides([bad])


def test_an_override_changes_the_episode(tune):
    overrides = tune.parse_overrides(["pushing.arrival_radius=0.5", "pushing.stall_radius=0"])
    record = tune.run_case(overrides, (1.5, 0.0), 3)
    # stopping 0.5 m out leaves the box about that far from the goal
    assert record["success"] and 0.35 < record["accuracy"] < 0.55 and record["time"] > 0
    with pytest.raises(TypeError, match="no_such_field"):
        tune.run_case(tune.parse_overrides(["weights.no_such_field=1"]), (1.5, 0.0), 3)


def test_the_adaptive_controller_takes_its_own_overrides(tune):
    slow = tune.run_case(tune.parse_overrides(["adaptive.push_speed=0.2"]), (3.0, 0.0), 3, controller="adaptive")
    fast = tune.run_case(tune.parse_overrides([]), (3.0, 0.0), 3, controller="adaptive")
    assert slow["success"] and fast["success"]
    assert slow["time"] > 1.4 * fast["time"]  # under half the push speed (0.449 m/s by default): much longer
    with pytest.raises(TypeError, match="no_such_field"):
        tune.run_case(tune.parse_overrides(["adaptive.no_such_field=1"]), (1.5, 0.0), 3, controller="adaptive")
