"""Goals with a heading: the success rule and yaw error against hand values, the guide curve and its heading
field, the final-heading critic, point goals untouched, baselines refused (not applicable), suites and the CLI."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest
import torch
from _cli import run_cli

from mobipush.control.critics import GoalAngle, GoalHeading, RolloutView
from mobipush.control.pose_goal import PoseGuide, dubins_path, hermite_path
from mobipush.control.push_cost import PushCost, PushCostWeights
from mobipush.core.episode import EpisodeProtocol, episode_result, goal_label, pose_goal, yaw_error
from mobipush.errors import InputError
from mobipush.experiments.suites import BUILTIN_SUITES, POSE_GOALS, SuiteConfig


def path_ending_at(x: float, y: float, yaw_deg: float, start_yaw_deg: float = 0.0) -> np.ndarray:
    obj = np.zeros((3, 6))
    obj[0, 2] = math.radians(start_yaw_deg)
    obj[1] = [x / 2, y / 2, 0.0, 0.0, 0.0, 0.0]
    obj[2, 0:3] = [x, y, math.radians(yaw_deg)]
    return obj


def scored(goal, obj: np.ndarray, reason: str = "arrived"):
    return episode_result("mppi", goal, 0, reason, np.zeros((3, 5)), obj, np.zeros((2, 2)), EpisodeProtocol(), 0.1)


def test_a_pose_goal_succeeds_only_with_the_heading_within_its_tolerance():
    obj = path_ending_at(3.0, 0.05, 25.0)
    near = scored((3.0, 0.0, math.radians(30.0)), obj)  # 5 deg off, 0.05 m away
    assert near.success and near.success_at_0_1 and near.yaw_error == pytest.approx(5.0)
    assert near.accuracy == pytest.approx(0.05) and near.goal == (3.0, 0.0, 30.0)
    off = scored((3.0, 0.0, math.radians(40.0)), obj)  # 15 deg off: placed, but not posed
    assert not off.success and not off.success_at_0_2 and off.yaw_error == pytest.approx(15.0)
    assert off.accuracy == pytest.approx(0.05)
    wrapped = scored((3.0, 0.0, math.radians(-170.0)), path_ending_at(3.0, 0.0, 175.0))  # across +-180
    assert wrapped.yaw_error == pytest.approx(15.0)
    point = scored((3.0, 0.0), path_ending_at(3.0, 0.05, 25.0, start_yaw_deg=-10.0))  # no heading asked for
    assert point.success and point.yaw_error == pytest.approx(35.0) and point.goal == (3.0, 0.0)
    assert not scored((3.0, 0.0, math.radians(25.0)), obj, reason="timeout").success
    strict = episode_result("mppi", (3.0, 0.0, math.radians(30.0)), 0, "arrived", np.zeros((3, 5)), obj,
                            np.zeros((2, 2)), EpisodeProtocol(yaw_tolerance=4.0), 0.1)
    assert not strict.success


def test_goal_units_labels_and_bad_goals():
    assert pose_goal((3.0, 0.0, 90.0)) == pytest.approx([3.0, 0.0, math.pi / 2])  # degrees out, radians in
    assert list(pose_goal((3.0, 0.0))) == [3.0, 0.0]
    assert goal_label((3.0, 0.0, -30.0)) == "(3, 0, -30 deg)" and goal_label((2.0, 1.0)) == "(2, 1)"
    assert yaw_error(path_ending_at(1.0, 0.0, 10.0), (1.0, 0.0)) == pytest.approx(10.0)
    with pytest.raises(InputError, match="two or three"):
        pose_goal((3.0, 0.0, 1.0, 2.0))
    with pytest.raises(InputError, match="yaw_tolerance"):
        EpisodeProtocol(yaw_tolerance=0.0)


def path_length(points: np.ndarray) -> float:
    return float(np.sum(np.hypot(*np.diff(points, axis=0).T)))


def test_dubins_paths_against_hand_values():
    """Straight ahead: the segment itself (3 m); a U-turn to (0, 2R) facing back: the left half circle, pi R; from
    (1, 1) facing up to (5, 1) facing down with R = 2: the right half circle, 2 pi, over y = 3; every path ends on
    the goal pose."""
    points, tangents = dubins_path((0.0, 0.0, 0.0), (3.0, 0.0, 0.0), radius=1.0)
    assert path_length(points) == pytest.approx(3.0) and np.allclose(tangents, 0.0)
    points, tangents = dubins_path((0.0, 0.0, 0.0), (0.0, 2.0, math.pi), radius=1.0)
    assert path_length(points) == pytest.approx(math.pi, rel=1e-3) and points[:, 1].max() == pytest.approx(2.0)
    assert points[:, 0].max() == pytest.approx(1.0, abs=1e-3)  # the half circle's far side
    points, _ = dubins_path((1.0, 1.0, math.pi / 2), (5.0, 1.0, -math.pi / 2), radius=2.0)
    assert path_length(points) == pytest.approx(2 * math.pi, rel=1e-3) and points[:, 1].max() == pytest.approx(3.0)
    points, tangents = hermite_path((0.0, 0.0, 0.0), (3.0, 0.0, 0.0), stretch=1.4)  # the Hermite curve: straight
    assert path_length(points) == pytest.approx(3.0) and np.allclose(tangents, 0.0) and np.allclose(points[:, 1], 0)
    points, tangents = hermite_path((0.0, 0.0, 0.0), (2.0, 1.0, 1.0))
    assert points[-1] == pytest.approx([2.0, 1.0]) and tangents[-1] == pytest.approx(1.0)
    for goal in ((2.0, 1.0, -0.5), (3.0, -1.5, 1.0), (0.5, 0.0, 3.0)):
        points, tangents = dubins_path((0.0, 0.0, 0.0), goal, radius=0.8)
        assert points[-1] == pytest.approx(goal[0:2], abs=1e-6)
        assert math.remainder(tangents[-1] - goal[2], math.tau) == pytest.approx(0.0, abs=1e-6)
        assert np.all(np.hypot(*np.diff(points, axis=0).T) < 0.051)  # sampled 5 cm apart at most


def test_the_guide_runs_from_the_start_pose_to_the_goal_pose():
    guide = PoseGuide.between((0.0, 0.0, 0.0), (3.0, 0.0, math.radians(60.0)))
    assert guide.points[0] == pytest.approx([0.0, 0.0]) and guide.points[-1] == pytest.approx([3.0, 0.0])
    assert guide.tangents[0] == pytest.approx(0.0) and guide.tangents[-1] == pytest.approx(math.radians(60.0))
    assert guide.points[:, 1].min() < -0.1  # it swings out below the line to come in at 60 deg
    assert guide.remaining[0] == pytest.approx(path_length(guide.points)) and guide.remaining[-1] == 0.0
    with pytest.raises(InputError, match="pose guide"):
        PoseGuide.between((0.0, 0.0), (3.0, 0.0, 0.0))


def test_the_distance_to_go_runs_along_the_guide():
    """On a U-turn guide the distance to go is the arc left, not the straight distance; past the goal it is the
    plain distance; it is continuous along the curve."""
    guide = PoseGuide.between((0.0, 0.0, 0.0), (0.0, 2.0, math.pi), curve="dubins", radius=1.0)
    xy = torch.tensor([[0.0, 0.0], [1.0, 1.0], [-0.5, 2.0]], dtype=torch.float64)
    d = guide.distance_to_go(xy).tolist()
    assert d == pytest.approx([math.pi, math.pi / 2, 0.5], abs=0.01)
    along = torch.as_tensor(guide.points, dtype=torch.float64)
    steps = np.diff(guide.distance_to_go(along).numpy())
    assert np.all(steps < 0) and np.all(steps > -0.051)


def test_the_heading_field_against_hand_values():
    """A straight guide along +x: on it the field is the tangent (0); 0.5 m to its left, with gain 1, it turns
    right by atan(0.5) = 0.4636 rad; 0.5 m to its right, left by as much."""
    guide = PoseGuide.between((0.0, 0.0, 0.0), (3.0, 0.0, 0.0), gain=1.0)
    points = torch.tensor([[1.0, 0.0], [1.0, 0.5], [1.0, -0.5], [2.9, 0.0]], dtype=torch.float64)
    field = guide.heading(points)
    assert field.tolist() == pytest.approx([0.0, -math.atan(0.5), math.atan(0.5), 0.0], abs=1e-6)
    steep = PoseGuide.between((0.0, 0.0, 0.0), (3.0, 0.0, 0.0), gain=4.0).heading(points[1:2])
    assert float(steep) == pytest.approx(-math.atan(2.0), abs=1e-6)


def rollout_state(obj_xy, obj_yaw: float) -> torch.Tensor:
    state = torch.zeros(1, 14, dtype=torch.float64)
    state[0, 0:2] = torch.tensor(obj_xy) - torch.tensor([0.66, 0.0])  # the robot behind, facing +x
    state[0, 5:7] = torch.tensor(obj_xy)
    state[0, 7] = obj_yaw
    state[0, 12:14] = torch.tensor(obj_xy)
    return state


def test_the_final_heading_critic_against_hand_values():
    """C_h |wrap(theta - psi)| (1 - d / radius): 20 x 0.2 x (1 - 0.5 / 1.0) = 2.0 half a metre out; 0 beyond the
    radius; 0 for a point goal."""
    guide = PoseGuide.between((0.0, 0.0, 0.0), (3.0, 0.0, 0.0))  # straight: the distance to go is plain
    goal = torch.tensor([3.0, 0.0], dtype=torch.float64)
    critic = GoalHeading(20.0, radius=1.0)
    half = RolloutView(rollout_state([2.5, 0.0], 0.2), None, goal, "face", guide)
    assert float(critic(half)) == pytest.approx(20.0 * 0.2 * 0.5)
    far = RolloutView(rollout_state([1.5, 0.0], 0.2), None, goal, "face", guide)
    assert float(critic(far)) == 0.0
    assert float(critic(RolloutView(rollout_state([2.5, 0.0], 0.2), None, goal))) == 0.0
    angle = GoalAngle(20.0, fade_radius=1.0)  # C4 for a pose goal: off the field, unfaded at the goal
    at_goal = RolloutView(rollout_state([3.0, 0.0], 0.3), torch.zeros(1, 2, dtype=torch.float64), goal, "face",
                          guide)
    assert float(angle(at_goal)) == pytest.approx(20.0 * 0.3)


def test_point_goals_keep_the_thesis_terminal_cost_and_pose_goals_add_the_heading():
    cost = PushCost((3.0, 0.0), PushCostWeights())
    final = rollout_state([2.5, 0.0], 0.4)
    assert list(cost.terminal_terms(final)) == ["terminal"] and cost.guide is None
    cost.set_goal((3.0, 0.0, 0.0), start=(0.0, 0.0, 0.0))
    terms = cost.terminal_terms(final)
    assert list(terms) == ["terminal", "heading"] and float(terms["heading"]) == pytest.approx(20.0 * 0.4 * 0.5)
    guide = cost.guide
    cost.set_goal((3.0, 0.0, 0.0), start=(1.0, 1.0, 0.0))  # the same goal: the guide stays
    assert cost.guide is guide
    cost.forget_goal()  # a new episode: the guide starts from the next start
    cost.set_goal((3.0, 0.0, 0.0), start=(1.0, 1.0, 0.0))
    assert cost.guide is not guide and cost.guide.points[0] == pytest.approx([1.0, 1.0])
    cost.set_goal((3.0, 0.0))
    assert list(cost.terminal_terms(final)) == ["terminal"]
    with pytest.raises(InputError, match="guide_gain"):
        PushCostWeights(guide_gain=0.0)


def test_controllers_that_take_no_heading_are_refused_pose_goals():
    from mobipush.experiments import run_episode
    from mobipush.registry import default_registry

    adaptive = default_registry().build("adaptive")
    with pytest.raises(InputError, match="not applicable"):
        run_episode(adaptive, (3.0, 0.0, 0.5), 0)
    suite = BUILTIN_SUITES["poses"]
    assert suite.goals == POSE_GOALS and len(suite.goals) == 24 and suite.controllers == ("mppi",)
    assert {g[2] for g in suite.goals} == {-60.0, -30.0, 30.0, 60.0}
    with pytest.raises(InputError, match="free space only"):
        SuiteConfig(name="x", scene="clutter-turn", goals=((7.5, 3.5, 0.0),))
    with pytest.raises(InputError, match=r"\[x, y, yaw_deg\]"):
        SuiteConfig(name="x", goals=((3.0, 0.0, 0.0, 1.0),))


def test_pose_goals_at_one_spot_are_episodes_of_their_own():
    """Four headings at (3, 0): four episode keys (the record files), and point goals keep their keys."""
    from mobipush.experiments.execution import EpisodeSpec, episode_specs

    keys = {s.key for s in episode_specs(replace(BUILTIN_SUITES["poses"], seeds=2))}
    assert len(keys) == 24 * 2 and "mppi__box__3.00_0.00_yaw-60__10000" in keys
    assert EpisodeSpec("box", (3.0, -1.5), "mppi", 10000).key == "mppi__box__3.00_-1.50__10000"


def test_bench_refuses_baselines_on_pose_goals(tmp_path):
    proc = run_cli("bench", "--suite", "poses", "--controllers", "mppi,sac", "--seeds", "1", "--out",
                   str(tmp_path / "poses"))
    assert proc.returncode == 2 and "sac does not take" in proc.stderr and "not applicable" in proc.stderr
    assert not (tmp_path / "poses" / "episodes").exists() or not list((tmp_path / "poses" / "episodes").iterdir())


def test_push_with_a_heading_places_and_turns_the_box():
    """`push --goal 3,-1.5,-60`: the MPPI brings the box to (3, -1.5) turned -60 degrees (seed 3001: 0.087 m,
    0.3 deg off, arrived after 9.6 s on the machine that wrote this; a pose the held-out run placed in 15 of 15
    pushes, so another CPU's rounding does not decide this test)."""
    proc = run_cli("--threads", "1", "push", "--goal", "3,-1.5,-60", "--seed", "3001", "--json", timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout)
    assert result["goal"] == [3.0, -1.5, -60.0] and result["success"], result
    assert result["yaw_error"] < 10.0 and result["accuracy"] < 0.2
    for bad, message in ((("push", "--goal", "3,0,30,1"), "X,Y or X,Y,YAW_DEG"),
                         (("push", "--goal", "3,0,400"), "[-360, 360]"),
                         (("push", "--goal", "3,0,30", "--controller", "adaptive"), "not applicable"),
                         (("push", "--goal", "7.5,3.5,0", "--scene", "clutter-turn"), "free space only")):
        proc = run_cli(*bad)
        assert proc.returncode == 2 and message in proc.stderr, (bad, proc.stderr[-500:])
