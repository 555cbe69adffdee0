"""Scene files: the shipped scenes, TOML parsing with defaults, and errors that name the file and field."""

import numpy as np
import pytest

from mobipush.errors import InputError
from mobipush.spec.scenes import OBSTACLE_TIMEOUT, SHIPPED_SCENES, Obstacle, SceneError, load_scene, walls


def test_shipped_scenes_load_with_their_goals_and_limits():
    turn, detour, gap, lab, thesis_detour, thesis_lab = (load_scene(name) for name in SHIPPED_SCENES)
    assert turn.goals == ((7.5, 3.5),) and turn.limits == "sim" and len(turn.obstacles) == 2
    assert gap.goals == turn.goals and len(gap.obstacles) == 2 and not gap.walled
    assert detour.goals == ((5.5, 0.0),) and detour.walled and len(detour.obstacles) == 1 + 4
    assert lab.goals == ((5.5, 0.0), (5.5, 2.0)) and lab.limits == "real"
    assert all(s.timeout == OBSTACLE_TIMEOUT for s in (turn, detour, gap, lab, thesis_detour, thesis_lab))


def test_the_thesis_scenes_are_the_labs_size_and_the_detour_blocks_the_straight_way():
    """thesis-lab and thesis-detour are walled 9.0 x 4.0 m rooms (section 4.3); the thesis's goals; the detour's
    block leaves only the 1.4 m gap above it, so the planned way round climbs past y = 1.4 m."""
    import numpy as np

    from mobipush.planning import scene_costmap
    from mobipush.planning.voronoi import plan_path

    lab, detour = load_scene("thesis-lab"), load_scene("thesis-detour")
    for scene in (lab, detour):
        x0, x1, y0, y1 = scene.bounds
        assert (x1 - x0, y1 - y0) == pytest.approx((9.0, 4.0)) and scene.walled
    assert lab.goals == ((5.5, 0.0), (5.5, 2.0)) and lab.limits == "real" and len(lab.obstacles) == 1 + 4
    assert detour.goals == ((5.5, 0.0),) and detour.limits == "sim" and len(detour.obstacles) == 1 + 4
    block = detour.obstacles[0]
    assert block.center[1] - block.size[1] / 2 == pytest.approx(detour.bounds[2])  # it stands on the lower wall
    assert detour.bounds[3] - (block.center[1] + block.size[1] / 2) == pytest.approx(1.4)
    path = plan_path(scene_costmap(detour), (0.0, 0.0), (5.5, 0.0))
    assert path[:, 1].max() > 1.4 + 0.335  # above the block by the inscribed radius at least
    assert float(np.sum(np.hypot(*np.diff(path, axis=0).T))) > 7.85  # the planned way is longer than the push


def test_walls_enclose_the_bounds():
    bottom, top, left, right = walls((-1.0, 4.0, -2.0, 2.0), thickness=0.2)
    assert bottom.center == pytest.approx((1.5, -2.1)) and bottom.size == pytest.approx((5.4, 0.2))
    assert right.center == pytest.approx((4.1, 0.0)) and right.size == pytest.approx((0.2, 4.0))
    assert top.corners()[:, 1].min() == pytest.approx(2.0) and left.corners()[:, 0].max() == pytest.approx(-1.0)


def test_a_scene_file_takes_defaults(tmp_path):
    file = tmp_path / "mine.toml"
    file.write_text('goals = [[3.0, 1.0]]\n[[obstacles]]\ncenter = [1.5, 0.5]\nsize = [0.4, 0.4]\n')
    scene = load_scene(file)
    assert scene.name == "mine" and scene.timeout == 90.0 and scene.limits == "sim" and not scene.walled
    assert scene.obstacles == (Obstacle((1.5, 0.5), (0.4, 0.4)),)


@pytest.mark.parametrize("text, match", [
    ('goals = [[30.0, 0.0]]\n', r"goal \(30.0, 0.0\) lies outside the bounds"),
    ('[[obstacles]]\ncenter = [1.0]\nsize = [1.0, 1.0]\n', r"obstacles\[0\].center must be 2"),
    ('[[obstacles]]\ncenter = [1.0, 0.0]\nsize = [1.0, -1.0]\n', r"obstacles\[0\].*obstacle size"),
    ('[[obstacles]]\ncentre = [1.0, 0.0]\nsize = [1.0, 1.0]\n', r"unknown field\(s\) \['centre'\]"),
    ('timeout = -5\n', "timeout=-5.0 must be positive"),
    ('limits = "fast"\n', "limits='fast'"),
    ('goal = [1, 2]\n', r"unknown field\(s\) \['goal'\]"),
    ('goals = [[1, 2]\n', "scene file"),  # not TOML
])
def test_scene_errors_name_the_file_and_the_field(tmp_path, text, match):
    file = tmp_path / "bad.toml"
    file.write_text(text)
    with pytest.raises(SceneError, match=match) as err:
        load_scene(file)
    assert "bad.toml" in str(err.value)


def test_unknown_scene_name():
    with pytest.raises(SceneError, match="neither a shipped scene"):
        load_scene("moon-base")


def test_plan_cli_draws_the_five_panels_and_refuses_bad_goals(tmp_path):
    import json

    from _cli import run_cli

    proc = run_cli("plan", "--scene", "clutter-detour", "--plot", str(tmp_path / "plan.png"), "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["goal"] == [5.5, 0.0] and result["path_length_m"] > 5.5  # round the obstacle, not through it
    assert (tmp_path / "plan.png").stat().st_size > 20000
    scan = run_cli("plan", "--scene", "clutter-detour", "--from-scan", "--plot", str(tmp_path / "scan.png"), "--json")
    assert scan.returncode == 0, scan.stderr and json.loads(scan.stdout.strip().splitlines()[-1])["from_scan"]
    inside = run_cli("plan", "--scene", "clutter-detour", "--goal", "3,0", "--plot", str(tmp_path / "x.png"))
    assert inside.returncode == 2 and "inside an obstacle" in inside.stderr and not (tmp_path / "x.png").exists()
    spin = run_cli("plan", "--scene", "clutter-detour", "--heading", "nan", "--plot", str(tmp_path / "z.png"))
    assert spin.returncode == 2 and "--heading" in spin.stderr and not (tmp_path / "z.png").exists()
    unknown = run_cli("plan", "--scene", "moon", "--plot", str(tmp_path / "y.png"))
    assert unknown.returncode == 2 and "neither a shipped scene" in unknown.stderr


def test_corridor_mppi_pushes_round_an_obstacle_without_touching_it(tmp_path):
    """A quick obstacle push: the straight way to the goal is blocked; the corridor MPPI goes round."""
    from mobipush.experiments import run_episode
    from mobipush.experiments.episode import FirstCorridor
    from mobipush.experiments.suites import SuiteConfig
    from mobipush.registry import ControllerRequest, default_registry

    scene = tmp_path / "block.toml"
    scene.write_text('name = "block"\ntimeout = 30.0\ngoals = [[4.0, 0.0]]\nbounds = [-1.5, 5.5, -2.5, 2.5]\n'
                     '[[obstacles]]\ncenter = [2.2, 0.0]\nsize = [0.4, 0.9]\n')
    suite = SuiteConfig(name="block", scene=str(scene), controllers=("mppi",), seeds=1)
    controller = default_registry().build("mppi", ControllerRequest(scene=str(scene), samples=64))
    first = FirstCorridor(controller)
    result = run_episode(controller, (4.0, 0.0), 10_000, suite.scenario("box"), suite.protocol(), name="mppi",
                         observer=first)
    assert result.success and result.stop_reason in ("reached", "arrived", "stalled", "settled")  # no collision, no lost box
    # the corridor drawn under the push is the one planned for the object's start and heading
    start = result.object[0]
    planned, _ = controller.planner.sibling().corridor_for(start[0:2], (4.0, 0.0), start[2])
    assert first.corridor is not None and np.array_equal(first.corridor.path, planned.path)
    passed = result.object[np.abs(result.object[:, 0] - 2.2) < 0.1]
    assert len(passed) and np.abs(passed[:, 1]).min() > 0.45 + 0.16  # beside the block, not through it
    assert result.accuracy < 0.4  # K = 64 here; the suites' K = 256 ends within 0.1 m (README)


def test_bench_mppi_times_the_corridor_terms_beside_the_free_step():
    import json

    from _cli import run_cli

    proc = run_cli("bench-mppi", "--samples", "32", "--repeats", "2", "--skip-pytorch-mppi", "--scene", "lab", "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["corridor_ms_per_step"] > 0 and result["corridor_over_free"] > 0


def test_a_start_that_collides_is_redrawn_from_the_same_seed():
    from mobipush.core.state import sample_initial_condition
    from mobipush.experiments.episode import collision_free_start
    from mobipush.world import Scenario, World

    world = World(Scenario(obstacles=(Obstacle((-0.7, 0.75), (0.6, 0.3)),)))  # beside the robot's start

    def collides(init) -> bool:
        state = world.reset(goal=(3.0, 0.0), robot_angle=init.robot_angle, object_angle=init.object_angle,
                            contact_offset=init.contact_offset, seed=0)
        return state.robot_collision or state.object_collision

    plain = {seed: sample_initial_condition(seed, world.spec.face_length) for seed in (0, 2)}
    assert not collides(plain[0]) and collides(plain[2])  # seed 2's first draw puts the chassis on the obstacle
    assert collision_free_start(world, (3.0, 0.0), 0) == plain[0]  # a free start is kept as drawn
    redrawn = collision_free_start(world, (3.0, 0.0), 2)
    assert redrawn != plain[2] and not collides(redrawn)
    assert collision_free_start(world, (3.0, 0.0), 2) == redrawn  # the same seed, the same redraw
    blocked = World(Scenario(obstacles=(Obstacle((-0.7, 0.0), (0.4, 2.0)),)))  # the robot's start is inside it
    with pytest.raises(InputError, match="seed 5: the first 100 Table 4.2 starts all touch an obstacle"):
        collision_free_start(blocked, (3.0, 0.0), 5)


def test_the_obstacles_group_runs_both_scenes_and_reports_them_beside_the_thesis(tmp_path):
    import csv
    import json

    from _cli import run_cli

    from mobipush.experiments import BUILTIN_GROUPS, BUILTIN_SUITES, SuiteConfig, SuiteGroup

    out = tmp_path / "obstacles"
    proc = run_cli("bench", "--suite", "obstacles", "--seeds", "1", "--controllers", "adaptive", "--out", str(out),
                   "--workers", "1", "--json")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["episodes"] == 2 and summary["complete"]
    for member in ("clutter-turn", "clutter-detour"):
        assert len(list((out / member / "episodes").glob("*.json"))) == 1  # each scene resumable on its own
    rows = list(csv.DictReader((out / "episodes.csv").open()))
    assert sorted(r["scene"] for r in rows) == ["clutter-detour", "clutter-turn"]
    table = (out / "summary.md").read_text()
    assert "beside the thesis" in table and "| clutter-detour | (5.5, 0) | adaptive | 1 |" in table
    assert "(0.67)" in table and "(34.7)" in table  # the thesis's Krivic row in brackets
    assert (out / "trajectories.png").stat().st_size > 20000
    bad = run_cli("bench", "--suite", "obstacles", "--goals", "3,0", "--out", str(tmp_path / "x"))
    assert bad.returncode == 2 and "--goals does not apply" in bad.stderr
    assert BUILTIN_GROUPS["obstacles"].members[0].seeds == 30
    with pytest.raises(InputError, match=r"goal \(7.5, 3.5\) is in both 'clutter-turn' and 'gap'"):
        SuiteGroup("twice", (BUILTIN_SUITES["clutter-turn"], SuiteConfig(name="gap", scene="clutter-gap")))


def test_the_corridor_baseline_pushes_slower_and_looks_further():
    from mobipush.control.corridor_planner import CorridorFollower
    from mobipush.registry import ControllerRequest, controller_settings, make_controller

    free = controller_settings("adaptive", ControllerRequest())
    corridor = controller_settings("adaptive", ControllerRequest(scene="clutter-detour"))
    assert free["adaptive"]["push_speed"] == 0.449 and corridor["adaptive"]["push_speed"] == 0.4
    assert corridor["corridor"] == {"scene": "clutter-detour", "lookahead": 1.5, "replan_margin": 1.0,
                                    "reroute_every": 10, "reroute_gain": 0.5}
    follower = make_controller("adaptive", scene="clutter-detour")
    assert isinstance(follower, CorridorFollower) and follower.lookahead == 1.5


def test_the_demo_pushes_to_a_scenes_goals_over_its_costmap(tmp_path):
    from mobipush.demo import run_demo

    scene = tmp_path / "short.toml"
    scene.write_text('name = "short"\ntimeout = 4.0\ngoals = [[2.0, 0.0]]\nbounds = [-1.5, 3.5, -2.0, 2.0]\n'
                     '[[obstacles]]\ncenter = [1.0, 1.3]\nsize = [0.4, 0.4]\n')
    results, table = run_demo(tmp_path / "demo", samples=32, scene=str(scene))
    assert [r.goal for r in results] == [(2.0, 0.0)] and results[0].stop_reason != "collision"
    assert results[0].object[-1, 0] > 0.5 and "| (2, 0) |" in table  # it pushed towards the goal
    assert (tmp_path / "demo" / "demo.png").stat().st_size > 20000


def test_a_corridor_episode_is_the_same_for_the_same_seed(tmp_path):
    """Planning, the corridor MPPI's sampling and the world all follow the seed (the Voronoi grid's own
    determinism is tested in test_planning)."""
    from mobipush.experiments import run_episode
    from mobipush.experiments.suites import SuiteConfig
    from mobipush.registry import ControllerRequest, default_registry

    scene = tmp_path / "post.toml"  # a symmetric scene: two equal ways round the post
    scene.write_text('name = "post"\ntimeout = 6.0\ngoals = [[3.5, 0.0]]\nbounds = [-1.5, 5.0, -2.0, 2.0]\n'
                     '[[obstacles]]\ncenter = [1.9, 0.0]\nsize = [0.3, 0.3]\n')
    suite = SuiteConfig(name="post", scene=str(scene), controllers=("mppi",), seeds=1)
    runs = []
    for _ in range(2):
        controller = default_registry().build("mppi", ControllerRequest(scene=str(scene), samples=32, seed=7))
        runs.append(run_episode(controller, (3.5, 0.0), 10_007, suite.scenario("box"), suite.protocol()))
    assert np.array_equal(runs[0].object, runs[1].object) and np.array_equal(runs[0].commands, runs[1].commands)
    assert np.abs(runs[0].commands).sum() > 1.0  # it did push
