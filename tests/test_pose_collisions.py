"""Collisions scored from poses (mobipush.planning.collisions): hand cases against the thesis-lab's obstacle and
walls, agreement with the simulation's own contact flags, the controller loop's collision stop and the rescoring
of a recorded push."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mobipush.core.episode import EpisodeProtocol
from mobipush.core.state import PushState
from mobipush.data import Dataset
from mobipush.errors import InputError
from mobipush.planning.collisions import PoseCollisions, circle_overlaps_convex, convex_overlap
from mobipush.ros.push_loop import PushControlLoop
from mobipush.ros.recorder import EpisodeRecorder, recorded_episode_result
from mobipush.spec.robot import SIM_LIMITS
from mobipush.spec.scenes import load_scene
from mobipush.world import Scenario, World

# thesis-lab: the obstacle spans x 2.9..3.5, y 1.0..1.6; the lower wall's inner face is y = -1.0. The box's half
# extents in its own frame are 0.16 m along x (the pushed faces are its long sides) and 0.24 m along y; the Husky's
# chassis is 0.67 m wide and its round bumper reaches 0.5 m ahead of the robot's centre.
FAR_ROBOT, FAR_OBJECT = (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)


@pytest.fixture(scope="module")
def lab() -> PoseCollisions:
    return PoseCollisions("thesis-lab")


def test_overlap_tests_by_hand():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    assert convex_overlap(square, square + [0.99, 0.0]) and not convex_overlap(square, square + [1.01, 0.0])
    diamond = np.array([[0.0, -1.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]]) * 0.5
    # a diamond beside the square's corner (1, 1): the axis-aligned projections overlap, the diamond's edge separates
    assert not convex_overlap(square, diamond + [1.45, 1.45]) and convex_overlap(square, diamond + [1.2, 1.2])
    assert convex_overlap(square[::-1], square + [0.5, 0.5])  # either winding
    assert circle_overlaps_convex(np.array([0.5, 0.5]), 0.01, square)  # the centre inside
    assert circle_overlaps_convex(np.array([1.2, 0.5]), 0.21, square) and not circle_overlaps_convex(
        np.array([1.2, 0.5]), 0.19, square)
    # beyond a corner the nearest point is the corner: sqrt(0.2^2 + 0.2^2) = 0.283
    assert not circle_overlaps_convex(np.array([1.2, 1.2]), 0.28, square)
    assert circle_overlaps_convex(np.array([1.2, 1.2]), 0.29, square)


@pytest.mark.parametrize("scene, obj, robot", [("thesis-lab", "box", "husky"), ("thesis-detour", "cylinder", "husky"),
                                               ("clutter-gap", "box", "husky-flat"), ("thesis-lab", "box", "jackal")])
def test_pose_collisions_agree_with_mujocos_contacts_on_random_poses(scene, obj, robot):
    """The same answer as MuJoCo's collision detection on the simulated world's geometry (a round or a flat bumper,
    a box or a cylinder), for 300 robot and object poses drawn over the whole map (about half of them touch)."""
    layout = load_scene(scene)
    world = World(Scenario(obj=obj, robot=robot, obstacles=layout.obstacles))
    check = PoseCollisions(layout, obj=obj, robot=robot)
    rng = np.random.default_rng(0)
    x0, x1, y0, y1 = layout.bounds
    touching = 0
    for _ in range(300):
        robot_pose, object_pose = (np.array([rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(-np.pi, np.pi)])
                                   for _ in range(2))
        world.display(robot_pose, object_pose)
        mujoco.mj_collision(world.model, world.data)
        _, robot_hit, object_hit = world._contacts()
        assert check(robot_pose, object_pose) == (robot_hit, object_hit), (robot_pose, object_pose)
        touching += robot_hit or object_hit
    assert 30 < touching < 270  # both answers were tested


def test_the_object_touches_the_obstacle_once_its_face_reaches_it(lab):
    assert lab(FAR_ROBOT, FAR_OBJECT) == (False, False)
    assert lab(FAR_ROBOT, (2.73, 1.3, 0.0)) == (False, False)  # face at 2.89: 1 cm short
    assert lab(FAR_ROBOT, (2.75, 1.3, 0.0)) == (False, True)  # face at 2.91: 1 cm in
    # turned 90 degrees the long side faces the obstacle: 0.24 m half extent
    assert lab(FAR_ROBOT, (2.65, 1.3, np.pi / 2)) == (False, False)
    assert lab(FAR_ROBOT, (2.67, 1.3, np.pi / 2)) == (False, True)


def test_the_robot_touches_a_wall_with_its_chassis_and_the_obstacle_with_its_bumper(lab):
    assert lab((1.0, -0.655, 0.0), (3.0, 0.0, 0.0)) == (False, False)  # chassis side 5 mm above the wall
    assert lab((1.0, -0.675, 0.0), (3.0, 0.0, 0.0)) == (True, False)
    assert lab((2.38, 1.3, 0.0), FAR_OBJECT) == (False, False)  # bumper front at 2.88
    assert lab((2.42, 1.3, 0.0), FAR_OBJECT) == (True, False)


def test_bad_poses_and_paths_are_refused(lab):
    with pytest.raises(InputError, match="robot pose"):
        lab((np.nan, 0.0, 0.0), FAR_OBJECT)
    with pytest.raises(InputError, match="object"):
        lab.first_collision(np.zeros((3, 3)), np.zeros((2, 6)))


def test_first_collision_finds_the_first_touching_row(lab):
    xs = np.arange(2.61, 2.81, 0.02)  # the object's face crosses 2.9 between x = 2.73 and 2.75
    obj = np.column_stack([xs, np.full_like(xs, 1.3), np.zeros_like(xs)])
    robot = np.tile([0.0, 0.0, 0.0], (len(xs), 1))
    assert lab.first_collision(robot, obj) == int(np.argmax(xs > 2.741))
    assert lab.first_collision(robot[:5], obj[:5]) is None


def test_pose_collisions_match_the_simulations_contact_flags():
    """Drive the robot straight into the lab's lower wall: the first state the simulation flags and the first
    state whose poses touch the wall are at most one period apart (contacts within a millimetre flicker
    between the two: MuJoCo's contacts of a step are those of its positions before the last substep)."""
    scene = load_scene("thesis-lab")
    world = World(Scenario(obj="box", obstacles=scene.obstacles))
    state = world.reset(goal=(5.5, 0.0), robot_angle=-np.pi / 2, object_angle=-np.pi / 2)
    check = PoseCollisions(scene)
    flagged = posed = None
    for k in range(60):
        state = world.step((0.3, 0.0))
        if flagged is None and (state.robot_collision or state.object_collision):
            flagged = k
        if posed is None and any(check(state.robot[0:3], state.object[0:3])):
            posed = k
        if flagged is not None and posed is not None:
            break
    assert flagged is not None and posed is not None
    assert abs(flagged - posed) <= 1
    assert state.object_collision  # the box, ahead of the robot, meets the wall first


def _state(t: float, robot_xy, obj_xy) -> PushState:
    return PushState.from_poses(np.array([*robot_xy, 0.0, 0.2, 0.0]), np.array([*obj_xy, 0.0, 0.2, 0.0, 0.0]), t,
                                np.array([5.5, 1.3]))


class _Forward:
    diagnostics = type("D", (), {"warning": None, "failed": None, "done": False, "info": {}})()

    def reset(self, seed=None) -> None:
        pass

    def act(self, state, goal) -> np.ndarray:
        return np.array([0.2, 0.0])


def _into_the_obstacle(steps: int = 12):
    """States of a push along y = 1.3, the bumper on the box, whose box is 1 cm into the obstacle (its face at
    x = 2.9) first on state 7 (x = 2.75)."""
    return [_state(0.1 * k, (2.61 + 0.02 * k - 0.66, 1.3), (2.61 + 0.02 * k, 1.3)) for k in range(steps)]


def test_the_control_loop_stops_on_a_collision_seen_in_the_poses(lab):
    protocol = EpisodeProtocol(timeout=30.0, settle_radius=None, stall_radius=None, contact_loss_time=None)
    blind = PushControlLoop(_Forward(), SIM_LIMITS, protocol)
    seeing = PushControlLoop(_Forward(), SIM_LIMITS, protocol, collisions=lab)
    for loop in (blind, seeing):
        loop.set_goal((5.5, 1.3))
    stopped_at = None
    for k, state in enumerate(_into_the_obstacle()):
        assert blind.on_state(state, now=state.time).status == "running"
        out = seeing.on_state(state, now=state.time)
        if out.status == "finished":
            stopped_at = k
            assert out.reason == "collision" and not np.any(out.command)
            break
    assert stopped_at == 7


def test_a_recorded_push_is_rescored_at_its_first_collision(tmp_path, lab):
    recorder = EpisodeRecorder(tmp_path / "ds")
    recorder.start((5.5, 1.3), seed=4)
    states = _into_the_obstacle()
    for state in states:
        recorder.state(state)
        recorder.command((0.2, 0.0))
    recorder.finish("timeout")
    for k in range(1, 80):  # the rest phase: the box stands still
        if recorder.state(_state(states[-1].time + 0.1 * k, (2.83 - 0.66, 1.3), (2.83, 1.3))):
            break
    assert len(Dataset.open(tmp_path / "ds").arrays()["robot"]) > len(states)
    as_recorded = recorded_episode_result(tmp_path / "ds", 0)
    rescored = recorded_episode_result(tmp_path / "ds", 0, collisions=lab)
    assert as_recorded.stop_reason == "timeout" and rescored.stop_reason == "collision"
    assert len(rescored.object) == 8 and rescored.object[-1, 0] == pytest.approx(2.75, abs=1e-6)
    assert rescored.steps == 7 and not rescored.success
    ignoring = recorded_episode_result(tmp_path / "ds", 0, EpisodeProtocol(stop_on_collision=False), collisions=lab)
    assert ignoring.stop_reason == "timeout"


def test_the_controller_node_stops_on_collisions_in_a_scene_unless_told_not_to():
    from mobipush.ros.nodes.push_controller import build_loop

    def params(values):
        return lambda name, default, kind: kind(values.get(name, default))

    with_scene, _ = build_loop(params({"controller": "adaptive", "scene": "thesis-lab"}))
    assert isinstance(with_scene.collisions, PoseCollisions) and with_scene.collisions.scene.name == "thesis-lab"
    off, _ = build_loop(params({"controller": "adaptive", "scene": "thesis-lab", "collision_stop": False}))
    free, _ = build_loop(params({"controller": "adaptive"}))
    assert off.collisions is None and free.collisions is None
