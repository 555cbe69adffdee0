import math

import numpy as np
import pytest

from mobipush.core.state import sample_initial_condition
from mobipush.errors import InputError
from mobipush.spec.objects import ObjectSpecError, parse_object_spec
from mobipush.spec.scenes import SceneError
from mobipush.world import (
    FrictionVariability,
    Obstacle,
    PoseNoise,
    Scenario,
    ScenarioError,
    World,
    WorldInputError,
)

STILL = FrictionVariability.none()


def push(world, command, seconds):
    state = world.state
    for _ in range(round(seconds / world.control_dt)):
        state = world.step(command)
    return state


def test_reset_places_robot_in_contact_behind_object():
    world = World(Scenario(friction=STILL))
    s = world.reset(goal=(3.0, 0.0))
    assert s.in_contact and 0.0 < s.contact_gap < 0.002
    # centred contact: robot-object distance = bumper radius + half depth = 0.66 m
    assert s.robot[0] == pytest.approx(-0.661, abs=2e-3) and s.robot[1] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(s.object, 0.0, atol=1e-9)
    assert s.time == 0.0


def test_centred_straight_push_moves_box_forward_with_little_drift():
    world = World(Scenario(friction=STILL))
    world.reset(goal=(3.0, 0.0))
    s = push(world, (0.3, 0.0), 3.0)
    assert 0.7 <= s.object[0] <= 1.0
    assert abs(s.object[1]) < 0.03 and abs(math.degrees(s.object[2])) < 3.0
    assert s.in_contact


@pytest.mark.parametrize("offset,sign", [(-0.15, 1.0), (0.15, -1.0)])
def test_off_centre_push_turns_box_as_voting_theorem_predicts(offset, sign):
    # robot on the box's -y side: the push line passes right of the centre of friction -> counter-clockwise
    world = World(Scenario(friction=STILL))
    world.reset(goal=(3.0, 0.0), contact_offset=offset)
    s = push(world, (0.3, 0.0), 2.0)
    assert sign * s.object[2] > math.radians(10.0)


def test_robot_never_slides_sideways():
    world = World(Scenario(friction=STILL))
    world.reset(goal=(3.0, 1.0), contact_offset=0.2, object_angle=0.4)
    worst = 0.0
    for k in range(60):
        world.step((0.5, 0.5 * math.sin(0.3 * k)))
        worst = max(worst, abs(world.lateral_velocity()))
    assert worst < 0.01


def test_velocity_tracking_respects_acceleration_limits():
    world = World(Scenario(friction=STILL))
    world.reset()
    s = world.step((0.5, 0.0))
    # the drive lags its ramped target by about m / kv = 14 ms, i.e. ~0.015 m/s at 1 m/s^2
    assert s.robot[3] == pytest.approx(world.limits.accel_max * 0.1, abs=0.025)
    assert s.robot[3] <= world.limits.accel_max * 0.1 + 1e-3
    for _ in range(9):
        s = world.step((0.5, 0.0))
    assert s.robot[3] == pytest.approx(0.5, abs=0.01)


def test_friction_variability_changes_outcomes_and_is_reproducible():
    def final_x(seed):
        world = World(Scenario(seed=seed))
        world.reset(contact_offset=0.1)
        return push(world, (0.4, 0.0), 3.0).object[:3]

    a, b, c = final_x(1), final_x(1), final_x(2)
    np.testing.assert_array_equal(a, b)
    assert np.max(np.abs(a - c)) > 1e-3
    worlds = [World(Scenario(seed=s)) for s in range(5)]
    frictions = {round(w.reset().friction, 6) for w in worlds}
    assert len(frictions) == 5
    still = World(Scenario(seed=3, friction=STILL))
    still.reset()
    assert push(still, (0.3, 0.0), 1.0).friction == pytest.approx(0.3)


def test_friction_drifts_within_episode():
    world = World(Scenario(seed=0, friction=FrictionVariability(episode_spread=0.0, drift_std=0.2)))
    world.reset()
    values = [world.step((0.2, 0.0)).friction for _ in range(50)]
    assert np.std(values) > 0.005 and min(values) > 0.0


def test_contact_lost_when_robot_turns_away():
    world = World(Scenario(friction=STILL))
    world.reset()
    s = push(world, (0.0, 0.5), 3.0)
    assert not s.in_contact and abs(s.contact_angle) > math.radians(35.0)


def test_obstacle_contact_flags():
    wall = Obstacle(center=(1.0, 0.0), size=(0.2, 2.0))
    world = World(Scenario(friction=STILL, obstacles=(wall,)))
    s = world.reset()
    assert not s.object_collision and not s.robot_collision
    s = push(world, (0.3, 0.0), 3.0)
    assert s.object_collision and not s.robot_collision
    assert s.object[0] < 0.9  # the wall stops the box


def test_initial_condition_sampler_ranges_and_determinism():
    draws = [sample_initial_condition(s, 0.48) for s in range(200)]
    assert all(abs(d.robot_angle) <= math.radians(5) for d in draws)
    assert all(abs(d.object_angle) <= math.radians(30) for d in draws)
    assert all(abs(d.contact_offset) <= 0.24 for d in draws)
    assert sample_initial_condition(7, 0.48) == sample_initial_condition(7, 0.48)
    assert max(d.object_angle for d in draws) > math.radians(25)


def test_pose_noise_off_by_default_and_seeded_when_on():
    exact = World(Scenario(friction=STILL)).reset()
    noisy1 = World(Scenario(friction=STILL, pose_noise=PoseNoise(0.01, 0.01))).reset()
    noisy2 = World(Scenario(friction=STILL, pose_noise=PoseNoise(0.01, 0.01))).reset()
    np.testing.assert_allclose(exact.object[:3], 0.0, atol=1e-12)
    assert np.any(np.abs(noisy1.object[:2]) > 1e-5)
    np.testing.assert_array_equal(noisy1.object, noisy2.object)


@pytest.mark.parametrize("spec", ["extra-box", "cylinder", "box:length=0.6,mass=2", "cylinder:radius=0.15,mass=1"])
def test_other_objects_can_be_pushed(spec):
    world = World(Scenario(obj=spec, friction=STILL))
    s0 = world.reset()
    assert s0.in_contact
    s = push(world, (0.3, 0.0), 2.0)
    assert s.object[0] > 0.3


def test_presets_match_thesis():
    box = parse_object_spec("box")
    assert (box.length, box.width, box.height, box.mass, box.friction) == (0.48, 0.32, 0.32, 4.0, 0.3)


@pytest.mark.parametrize("spec,needle", [
    ("sphere", "unknown object"),
    ("box:mass=-1", "mass"),
    ("box:colour=red", "colour"),
    ("box:length=abc", "length"),
    ("cylinder:radius=nan", "radius"),
    ("box:friction=0", "friction"),
    ("", "non-empty"),
])
def test_bad_object_specs_rejected(spec, needle):
    with pytest.raises(ObjectSpecError, match=needle):
        parse_object_spec(spec)


@pytest.mark.parametrize("kwargs,needle", [
    ({"seed": -1}, "seed"),
    ({"limits": "fast"}, "limit profile"),
    ({"timestep": 0.03}, "timestep"),
    ({"bumper_friction": 0.0}, "bumper_friction"),
    ({"friction": "lots"}, "friction"),
])
def test_bad_scenarios_rejected(kwargs, needle):
    with pytest.raises(ScenarioError, match=needle):
        Scenario(**kwargs)


def test_bad_world_input_rejected():
    world = World(Scenario(friction=STILL))
    with pytest.raises(RuntimeError):
        world.step((0.1, 0.0))
    world.reset()
    with pytest.raises(WorldInputError, match="command"):
        world.step((float("nan"), 0.0))
    with pytest.raises(WorldInputError, match="contact_offset"):
        world.reset(contact_offset=0.5)
    with pytest.raises(WorldInputError, match="goal"):
        world.reset(goal=(1.0, float("inf")))
    with pytest.raises(SceneError, match="obstacle size"):  # obstacles live in mobipush.spec.scenes, without MuJoCo
        Obstacle(center=(0, 0), size=(-1, 1))


def test_top_down_render():
    from mobipush.world.render import TopDownRenderer

    world = World(Scenario(friction=STILL))
    world.reset(goal=(2.0, 0.0))
    with TopDownRenderer(world, width=160, height=120) as renderer:
        image = renderer.render()
    assert image.shape == (120, 160, 3) and image.dtype == np.uint8
    assert image.std() > 5  # not a blank frame


def test_lidar_sees_obstacles_not_the_robot_or_the_object():
    from mobipush.world import LidarConfig

    wall = Obstacle(center=(3.0, 0.0), size=(0.2, 4.0))
    world = World(Scenario(obstacles=(wall,), seed=3))
    state = world.reset(goal=(2.0, 0.0))
    angles, ranges = world.scan(LidarConfig(beams=8))
    assert angles == pytest.approx(np.linspace(-math.pi, math.pi, 8, endpoint=False))
    # straight ahead, through the pushed box: the wall's face at x = 2.9, from the robot centre
    assert ranges[4] == pytest.approx(2.9 - state.robot[0], abs=1e-6)
    assert np.isinf(ranges[[0, 1, 2, 3, 5, 6, 7]]).all()  # the wall ends at y = +-2: the 45-deg beams miss it
    noisy = LidarConfig(beams=8, noise_std=0.01)
    a = World(Scenario(obstacles=(wall,), seed=3))
    b = World(Scenario(obstacles=(wall,), seed=3))
    a.reset(goal=(2.0, 0.0), seed=5)
    b.reset(goal=(2.0, 0.0), seed=5)
    assert a.scan(noisy)[1][4] == b.scan(noisy)[1][4] != ranges[4]  # seeded noise
    with pytest.raises(InputError, match="beams"):
        LidarConfig(beams=0)
