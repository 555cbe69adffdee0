"""Robot specs (issue "Your robot, not only a Husky"): presets, parsing and bad fields, the bumper rules for a round
and a flat bumper against hand values, and the MuJoCo world built from a spec."""

import math

import numpy as np
import pytest
from _cli import run_cli

from mobipush.data.preprocess import ContactFilter, bumper_contact
from mobipush.errors import InputError
from mobipush.spec.objects import CYLINDER, THESIS_BOX
from mobipush.spec.robot import REAL_LIMITS, SIM_LIMITS, RobotGeometry
from mobipush.spec.robots import HUSKY, JACKAL, PRESETS, RobotSpecError, parse_robot_spec
from mobipush.world import Scenario, World

PLATE = RobotGeometry(length=0.5, width=0.4, bumper="flat", plate_width=0.3, name="plate")
"""A flat bumper for hand values: the plate's front 0.25 m ahead of the centre, 0.3 m wide."""


# ---------------------------------------------------------------- specs
def test_the_husky_preset_is_the_thesis_robot_with_the_thesis_profiles():
    husky = parse_robot_spec("husky")
    assert husky.geometry == RobotGeometry() and husky.limits("sim") == SIM_LIMITS and husky.limits("real") == REAL_LIMITS
    assert husky.geometry.bumper_width == pytest.approx(2 * 0.5 * math.sin(math.radians(35)))  # 0.574 m
    assert set(PRESETS) == {"husky", "husky-flat", "jackal"}
    assert JACKAL.geometry.bumper == "flat" and JACKAL.geometry.bumper_reach == pytest.approx(0.254)


def test_a_custom_spec_takes_every_key_and_derives_its_real_profile():
    spec = parse_robot_spec("robot:length=0.8,width=0.5,bumper=flat:0.4,v_max=0.4,omega_max=0.6,accel=0.8,mass=30")
    g = spec.geometry
    assert (g.length, g.width, g.bumper, g.plate_width, g.mass) == (0.8, 0.5, "flat", 0.4, 30.0)
    assert g.bumper_reach == 0.4 and g.bumper_width == 0.4 and g.chassis_length == pytest.approx(0.76)
    real = spec.limits("real")  # 0.6 of the speeds, half the accelerations
    assert (real.v_max, real.omega_max, real.accel_max, real.angular_accel_max) == (0.24, 0.36, 0.4, 0.8)
    round_ = parse_robot_spec("robot:bumper=round:0.6,arc=40").geometry
    assert round_.bumper_width == pytest.approx(2 * 0.6 * math.sin(math.radians(40)))
    assert round_.length == HUSKY.geometry.length  # unset keys: the Husky's


@pytest.mark.parametrize("text, names", [
    ("walle", "unknown robot 'walle'"), ("robot:speed=1", "unknown robot parameter 'speed'"),
    ("robot:mass=heavy", "robot mass='heavy' is not a number"), ("robot:v_max=9", "robot v_max=9.0 is outside"),
    ("robot:bumper=square:0.3", "robot bumper='square:0.3'"), ("robot:bumper=flat:0.01", "robot plate=0.01"),
    ("robot:bumper=round:0.3", "bumper radius=0.3 must exceed half the width"), ("robot:width", "key=value"),
    ("robot:arc=95", "robot arc=95.0 is outside"),
])
def test_bad_robot_specs_name_the_field(text, names):
    with pytest.raises(RobotSpecError, match=names.replace("(", r"\(").replace("[", r"\[")):
        parse_robot_spec(text)


def test_world_info_prints_the_robot_and_refuses_a_bad_spec_in_one_line():
    proc = run_cli("world-info", "--robot", "jackal", "--json")
    assert proc.returncode == 0, proc.stderr
    assert '"robot": "jackal"' in proc.stdout and '"bumper_width": 0.33' in proc.stdout
    bad = run_cli("world-info", "--robot", "robot:bumper=flat:x")
    assert bad.returncode == 2 and bad.stderr.strip().count("\n") == 0 and "bumper='flat:x'" in bad.stderr


# ---------------------------------------------------------------- bumper rules against hand values
def test_round_bumper_contact_hand_values():
    robot = np.array([0.0, 0.0, 0.0])
    centred = bumper_contact(robot, np.array([0.69, 0.0, 0.0]), THESIS_BOX)  # face 0.53 m ahead, r = 0.5
    assert centred.gap == pytest.approx(0.03) and centred.angle == pytest.approx(0.0) and centred.in_contact
    # the box's face point nearest the centre at 40 deg is outside the +-35 deg arc
    far = np.array([0.66 * math.cos(math.radians(40)), 0.66 * math.sin(math.radians(40)), math.radians(40)])
    side = bumper_contact(robot, far, THESIS_BOX)
    assert side.gap == pytest.approx(0.0, abs=1e-9) and side.angle == pytest.approx(math.radians(40))
    assert not side.in_contact


def test_flat_bumper_contact_hand_values():
    robot = np.array([1.0, 2.0, math.pi / 2])  # facing +y: R's x is W's y
    ahead = bumper_contact(robot, np.array([1.0, 2.0 + 0.25 + 0.16 + 0.03, math.pi / 2]), THESIS_BOX, PLATE)
    assert ahead.gap == pytest.approx(0.03) and ahead.angle == pytest.approx(0.0, abs=1e-9) and ahead.in_contact
    # 0.3 m to the robot's right the box (face 0.48 m long) still overlaps the plate's strip |y| <= 0.15 by 0.09 m
    shifted = bumper_contact(robot, np.array([1.3, 2.0 + 0.25 + 0.16, math.pi / 2]), THESIS_BOX, PLATE)
    assert shifted.gap == pytest.approx(0.0, abs=1e-9) and shifted.in_contact
    assert shifted.angle == pytest.approx(math.atan2(-0.105, 0.25))  # the middle of the overlap, y in [-0.15, -0.06]
    # 0.4 m to the right: the box is beside the plate (its edge at 0.16 m, the plate's end at 0.15 m)
    beside = bumper_contact(robot, np.array([1.4 + 0.01, 2.0 + 0.25 + 0.16, math.pi / 2]), THESIS_BOX, PLATE)
    assert not beside.in_contact and beside.gap == pytest.approx(0.02)  # plate end (0.15) to the box corner (0.17)
    # a box turned 45 deg touches with its corner: the half diagonal is 0.2884 m
    turned = bumper_contact(np.zeros(3), np.array([0.25 + 0.2884 + 0.01, 0.0, math.radians(45)]), THESIS_BOX, PLATE)
    corner = 0.5 * (0.32 * math.cos(math.radians(45)) + 0.48 * math.sin(math.radians(45)))  # rear-most extent
    assert turned.gap == pytest.approx(0.2884 + 0.01 - corner, abs=1e-4)
    # a cylinder half off the plate: the strip's edge meets the circle at x = cx - sqrt(r^2 - 0.05^2)
    cyl = bumper_contact(np.zeros(3), np.array([0.5, 0.15 + 0.05, 0.0]), CYLINDER, PLATE)
    assert cyl.gap == pytest.approx(0.5 - math.sqrt(0.2**2 - 0.05**2) - 0.25)
    assert cyl.angle == pytest.approx(math.atan2(0.15, 0.5 - math.sqrt(0.2**2 - 0.05**2)))


def test_the_preprocessing_contact_filter_follows_the_bumper():
    assert ContactFilter.for_robot(HUSKY.geometry, THESIS_BOX).contact_distance == pytest.approx(0.66)
    flat = ContactFilter.for_robot(JACKAL.geometry, THESIS_BOX)
    assert flat.contact_distance == pytest.approx(0.254 + 0.16) and flat.bumper_width == pytest.approx(0.33)
    assert RobotGeometry.from_record({"length": 0.99, "width": 0.67, "bumper_radius": 0.5}) == RobotGeometry()


# ---------------------------------------------------------------- the world built from a spec
@pytest.mark.parametrize("robot", ["husky-flat", "jackal"])
def test_a_flat_bumper_pushes_the_box_and_its_gap_matches_the_pose_rule(robot):
    spec = parse_robot_spec(robot)
    world = World(Scenario(obj="box", seed=3, robot=robot))
    assert world.limits == spec.limits("sim")
    s = world.reset(goal=(3.0, 0.0), robot_angle=0.0, object_angle=0.0, contact_offset=0.0)
    assert s.robot[0] == pytest.approx(-(spec.geometry.bumper_reach + 0.16), abs=0.01) and s.in_contact
    for _ in range(30):
        s = world.step((0.4, 0.0))
    assert s.object[0] > 0.9 and s.in_contact  # pushed straight, still on the plate
    from_poses = bumper_contact(s.robot, s.object, THESIS_BOX, spec.geometry)
    assert from_poses.gap == pytest.approx(s.contact_gap, abs=0.01) and from_poses.in_contact


@pytest.mark.parametrize("offset", [-0.2, 0.0, 0.15])
def test_a_flat_plate_keeps_the_contact_flag_through_a_straight_push(offset):
    """Parallel faces have no single nearest point: the flag must not flicker while the face is on the plate."""
    world = World(Scenario(obj="box", seed=4, robot="jackal"))
    s = world.reset(goal=(3.0, 0.0), robot_angle=0.0, object_angle=0.0, contact_offset=offset)
    flags = []
    for _ in range(30):
        s = world.step((0.3, 0.0))
        flags.append(s.in_contact)
    assert all(flags[3:]), flags


def test_a_box_beside_the_plate_is_off_the_bumper():
    """The Jackal's 0.33 m plate ends 0.165 m from its centre, the box's face 0.24 m from the box's: at the face's end
    the plate still overlaps it; slid 0.42 m aside (the robot moved by the world's own placement helper), the box's
    corner is near the plate's end but beside it."""
    world = World(Scenario(obj="box", seed=3, robot="jackal"))
    at_the_end = world.reset(goal=(3.0, 0.0), robot_angle=0.0, object_angle=0.0, contact_offset=0.24)
    assert at_the_end.in_contact  # 0.165 m of the plate against the face
    world._set_robot_pose(at_the_end.robot[0] - 0.005, 0.42, 0.0)
    beside = world._read_state()
    assert beside.contact_gap < 0.05 and not beside.in_contact
    from_poses = bumper_contact(beside.robot, beside.object, THESIS_BOX, JACKAL.geometry)
    assert not from_poses.in_contact


# ---------------------------------------------------------------- a robot through the commands
def test_a_preset_robot_pushes_with_its_own_model_and_the_husky_model_is_refused(tmp_path):
    """`push --robot jackal`: the adaptive controller needs no model and pushes the box within the Jackal's limits;
    the MPPI's default model for the Jackal is the one learned with it (box-jackal-learned); the Husky's model,
    learned with the round bumper, is refused with the way out, and so is the default for a robot nobody shipped
    a model for."""
    import json

    proc = run_cli("push", "--goal", "3,0", "--robot", "jackal", "--controller", "adaptive", "--json",
                   "--plot", str(tmp_path / "jackal.png"))
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["path_length_object"] > 2.5 and result["accuracy"] < 0.4 and (tmp_path / "jackal.png").is_file()
    own = run_cli("push", "--goal", "3,0", "--robot", "jackal", "--json")
    assert own.returncode == 0, own.stderr
    pushed = json.loads(own.stdout.strip().splitlines()[-1])
    assert pushed["model"] == "box-jackal-learned" and pushed["success"], pushed
    refused = run_cli("push", "--goal", "3,0", "--robot", "jackal", "--model", "box-sim")
    assert refused.returncode == 2 and "trained with robot 'husky'" in refused.stderr
    assert "mobipush learn --robot jackal" in refused.stderr
    custom = run_cli("push", "--goal", "3,0", "--robot", "robot:length=0.8,width=0.5,bumper=flat:0.4")
    assert custom.returncode == 2 and "no shipped model of object 'box' for robot" in custom.stderr
    assert "mobipush learn --robot robot:length=0.8" in custom.stderr


def test_demo_and_new_object_take_the_robot_and_refuse_a_bad_one(tmp_path):
    """`demo --robot` and `new-object --robot` check the spec before any work (exit 2, the field named); the
    scripted demo is the Husky's."""
    for command in (("demo", "--out", str(tmp_path / "d")), ("new-object", "--obj", "box", "--out", str(tmp_path / "n"))):
        refused = run_cli(*command, "--robot", "robot:width=-1")
        assert refused.returncode == 2 and "width" in refused.stderr, (command, refused.stderr)
    scripted = run_cli("demo", "--scripted", "--robot", "jackal", "--out", str(tmp_path / "s"))
    assert scripted.returncode == 2 and "--scripted pushes with the Husky" in scripted.stderr
    assert not (tmp_path / "d").exists() and not (tmp_path / "n").exists()


def test_default_models_resolve_per_robot():
    """`default` takes the robot's own shipped model; the Husky's resolution is what it was."""
    from mobipush.models.resolve import model_folder

    assert model_folder("default", "box").name == "box-sim"
    assert model_folder("default", "cylinder", "husky").name == "cylinder-learned"
    assert model_folder("default", "box", "husky-flat").name == "box-husky-flat-learned"
    assert model_folder("default", "box:mass=8", "jackal").name == "box-jackal-learned"  # the box's, for a spec
    with pytest.raises(InputError, match="no shipped model of object 'cylinder' for robot 'jackal'"):
        model_folder("navigation", "cylinder", "jackal")


def test_collection_and_models_record_the_robot(tmp_path):
    from mobipush.collection import CollectionConfig, collect
    from mobipush.data import Dataset
    from mobipush.registry import ControllerError, ControllerRequest, _check_model_robot

    collect(CollectionConfig(episodes=1, seed=2, robot="jackal", max_steps=20), tmp_path / "ds", workers=1)
    manifest = Dataset.open(tmp_path / "ds").manifest
    assert RobotGeometry.from_record(manifest["robot"]) == JACKAL.geometry
    assert manifest["limits"]["omega_max"] == JACKAL.omega_max

    class Learned:
        metadata = {"robot": manifest["robot"]}

    _check_model_robot(Learned(), ControllerRequest(robot="jackal"))  # its own robot: accepted
    with pytest.raises(ControllerError, match="trained with robot 'jackal'"):
        _check_model_robot(Learned(), ControllerRequest(robot="husky-flat"))
    _check_model_robot(type("Old", (), {"metadata": {}})(), ControllerRequest())  # no record: the Husky's


def test_a_suite_runs_another_robot_and_its_records_say_so(tmp_path):
    import json

    from mobipush.experiments.runner import run_suite
    from mobipush.experiments.suites import SuiteConfig

    suite = SuiteConfig(name="jackal-quick", robot="jackal", controllers=("adaptive",), goals=((3.0, 0.0),), seeds=1)
    (record,) = run_suite(suite, tmp_path, workers=1)
    assert record["robot"] == "jackal" and record["settings"]["adaptive"]["limits"]["omega_max"] == JACKAL.omega_max
    assert json.loads((tmp_path / "suite.json").read_text())["robot"] == "jackal"
    with pytest.raises(RobotSpecError, match="unknown robot"):
        SuiteConfig(name="bad", robot="walle")


def test_a_suite_file_with_robots_runs_each_robot_in_its_folder_and_reports_them_side_by_side(tmp_path):
    """`robots = [...]` in a suite file: `bench` runs the suite once per robot into OUT/<robot>/ and writes the
    robots' table and trajectory figure in OUT; a bad robot, or robot and robots together, is refused by name."""
    import json

    from mobipush.experiments.robots import RobotGroup, load_suite_or_robots

    file = tmp_path / "two.toml"
    file.write_text('name = "two"\nrobots = ["husky", "jackal"]\ncontrollers = ["adaptive"]\ngoals = [[3.0, 0.0]]\n'
                    "seeds = 1\n")
    group = load_suite_or_robots(file)
    assert isinstance(group, RobotGroup) and [m.robot for m in group.members] == ["husky", "jackal"]
    assert [m.name for m in group.members] == ["husky", "jackal"]
    out = tmp_path / "out"
    proc = run_cli("bench", "--suite", str(file), "--out", str(out), "--workers", "1", "--json")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    pooled = {row["robot"]: row for row in summary["rows"] if row["goal"] is None}
    assert set(pooled) == {"husky", "jackal"} and all(row["episodes"] == 1 for row in pooled.values())
    jackal = json.loads(next((out / "jackal" / "episodes").glob("*.json")).read_text())
    assert jackal["robot"] == "jackal" and json.loads((out / "husky" / "suite.json").read_text())["robot"] == "husky"
    assert (out / "trajectories.png").is_file() and "| jackal | adaptive | all | 1 |" in (out / "summary.md").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text('robots = ["husky", "walle"]\n')
    refused = run_cli("bench", "--suite", str(bad))
    assert refused.returncode == 2 and "unknown robot 'walle'" in refused.stderr
    both = tmp_path / "both.toml"
    both.write_text('robot = "jackal"\nrobots = ["husky"]\n')
    with pytest.raises(InputError, match="robot or robots, not both"):
        load_suite_or_robots(both)
    with pytest.raises(InputError, match="name one robot twice"):
        RobotGroup.of(group.members[0], ["jackal", "jackal"])
    refused = run_cli("bench", "--suite", str(file), "--robot", "jackal")
    assert refused.returncode == 2 and "--robot applies to a suite" in refused.stderr


# ---------------------------------------------------------------- the robot on the robot side
def test_the_ros_nodes_take_the_robot():
    from mobipush.ros.estimator import EstimatorConfig, MocapStateEstimator
    from mobipush.ros.launch_plan import lab_plan, sim_lab_plan

    plan = sim_lab_plan(robot="jackal")
    assert all(n.parameters.get("robot") == "jackal" for n in plan.nodes)
    assert all("robot" not in n.parameters for n in sim_lab_plan().nodes)  # the Husky: the nodes' default
    assert all(n.parameters.get("robot") == "husky-flat" for n in lab_plan(robot="husky-flat").nodes)
    with pytest.raises(RobotSpecError):
        sim_lab_plan(robot="walle")
    est = MocapStateEstimator(EstimatorConfig(robot="jackal"))
    for t in (0.0, 0.01, 0.02):
        est.robot_pose(t, (0.0, 0.0, 0.0))
        est.object_pose(t, (0.254 + 0.16 + 0.016, 0.0, 0.0))  # 16 mm ahead of the plate
    state, _ = est.estimate(0.02)
    assert state.in_contact and state.contact_gap == pytest.approx(0.016, abs=1e-3)
    est = MocapStateEstimator(EstimatorConfig(robot="jackal"))
    for t in (0.0, 0.01, 0.02):
        est.robot_pose(t, (0.0, 0.0, 0.0))
        est.object_pose(t, (0.43, 0.45, 0.0))  # the face spans y 0.21-0.69: beside the 0.33 m plate
    assert not est.estimate(0.02)[0].in_contact


def test_the_ros_recorder_and_bag_import_write_the_robot(tmp_path):
    from mobipush.ros.bags import ImportConfig
    from mobipush.ros.recorder import EpisodeRecorder, RecorderConfig

    assert ImportConfig(robot="jackal").contact == ContactFilter.for_robot(JACKAL.geometry, THESIS_BOX)
    assert ImportConfig().contact == ContactFilter()
    manifest = EpisodeRecorder(tmp_path, RecorderConfig(robot="jackal", limits="real"))._manifest()
    assert RobotGeometry.from_record(manifest["robot"]) == JACKAL.geometry
    assert manifest["limits"]["omega_max"] == JACKAL.limits("real").omega_max == 0.48


def test_the_corridor_footprint_follows_the_robot():
    from mobipush.control.corridor_cost import ROBOT_FOOTPRINT

    np.testing.assert_allclose(HUSKY.geometry.footprint_points(), ROBOT_FOOTPRINT, atol=6e-4)  # the tuned constant
    jackal = JACKAL.geometry.footprint_points()  # plate front 0.254 m ahead; chassis 0.468 m long, 0.02 m behind
    np.testing.assert_allclose(jackal, [(0, 0), (0.254, 0), (0.214, 0.215), (0.214, -0.215), (-0.254, 0.215),
                                        (-0.254, -0.215)], atol=1e-9)


def test_the_mppi_cost_takes_the_bumper_of_the_robot():
    from mobipush.registry import ControllerRequest, _pushing_configs

    def half(robot):
        return _pushing_configs(ControllerRequest(robot=robot))[1].weights.bumper_half_width

    assert half("husky") == 0.335 and half("jackal") == pytest.approx(0.165) and half("husky-flat") == 0.285
    assert half("robot:width=0.8,bumper=round:0.6") == pytest.approx(0.4)


def test_a_flat_plate_leads_the_box_in_free_space_and_explicit_weights_win():
    """A flat-plated robot's free-space cost has the plate's lead in place of eq 4.13's off-bumper step; the round
    Husky's is the thesis's, bit for bit (no lead critic at all); between obstacles the corridor's cost is left as
    it was; a weight given in the options overrides the plate's default."""
    from mobipush.control.push_cost import PushCost
    from mobipush.registry import FLAT_PLATE_WEIGHTS, ControllerRequest, _pushing_configs

    def weights(**request):
        return _pushing_configs(ControllerRequest(**request))[1].weights

    jackal = weights(robot="jackal")
    assert (jackal.c_lead, jackal.lead, jackal.c6_off_bumper) == (20.0, 1.5, 0.0) == tuple(
        FLAT_PLATE_WEIGHTS[k] for k in ("c_lead", "lead", "c6_off_bumper"))
    names = [c.name for c in PushCost((3.0, 0.0), jackal).critics if c.active]
    assert "lead" in names and "off_bumper" not in names
    husky = weights(robot="husky")
    assert husky.c_lead == 0.0 and husky.c6_off_bumper == 20.0
    assert "lead" not in [c.name for c in PushCost((3.0, 0.0), husky).critics if c.active]
    assert weights(robot="husky-flat", scene="clutter-gap").c_lead == 0.0
    assert weights(robot="jackal", options={"weights": {"c_lead": 5.0}}).c_lead == 5.0


def test_a_suites_trajectory_figure_draws_each_records_own_robot(tmp_path, monkeypatch):
    """The suite figure draws the robot of the record (its footprint and its bumper, a plate for a flat one), not
    the Husky; a record from before robots were recorded is the Husky's."""
    import mobipush.viz.experiments as figures
    from mobipush.spec.robots import parse_robot_spec

    drawn = []
    monkeypatch.setattr(figures, "plot_trajectory", lambda *a, robot=None, **k: drawn.append(robot))
    trajectory = {"robot": [[0.0, 0.0, 0.0, 0.0, 0.0]] * 2, "object": [[0.6, 0.0, 0.0, 0.0, 0.0, 0.0]] * 2}
    record = {"object": "box", "goal": [3.0, 0.0], "controller": "mppi", "stop_reason": "arrived", "accuracy": 0.01,
              "time": 5.0, "trajectory": trajectory}
    custom = "robot:length=0.8,width=0.5,bumper=flat:0.4"
    figures.plot_suite_trajectories([{**record, "robot": custom}, {**record, "controller": "adaptive"}],
                                    tmp_path / "t.png")
    assert drawn[0] == parse_robot_spec(custom).geometry and drawn[0].bumper == "flat"
    assert drawn[1] == parse_robot_spec("husky").geometry
