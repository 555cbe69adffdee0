import math

import numpy as np
import pytest
import torch

from mobipush import geometry as g


def test_wrap_angle_range_and_values():
    assert g.wrap_angle(3 * math.pi) == pytest.approx(math.pi)
    assert g.wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert g.wrap_angle(0.5 + 4 * math.pi) == pytest.approx(0.5)
    a = np.linspace(-20, 20, 1001)
    w = g.wrap_angle(a)
    assert np.all(w > -math.pi) and np.all(w <= math.pi)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-9)
    t = g.wrap_angle(torch.tensor(a))
    np.testing.assert_allclose(t.numpy(), w, atol=1e-9)


def test_robot_in_object_frame_hand_computed():
    # object at (1, 2) facing +90 deg; robot at (1, 1) facing +90 deg, driving 0.5 m/s, turning 0.2 rad/s
    obj = np.array([1.0, 2.0, math.pi / 2, 0.0, 0.0, 0.1])
    robot = np.array([1.0, 1.0, math.pi / 2, 0.5, 0.2])
    rel = g.robot_in_object_frame(robot, obj)
    # the robot is 1 m behind the object along the object's x axis, driving along it
    np.testing.assert_allclose(rel, [-1.0, 0.0, 0.0, 0.5, 0.0, 0.1], atol=1e-12)


def test_object_velocity_and_command_in_object_frame():
    obj = np.array([0.0, 0.0, math.pi / 4, 1.0, 1.0, 0.3])
    np.testing.assert_allclose(g.object_velocity_in_object_frame(obj), [math.sqrt(2), 0.0, 0.3], atol=1e-12)
    cmd = g.command_in_object_frame(np.array([0.4, 0.1]), np.array(math.pi / 2), np.array(0.0))
    np.testing.assert_allclose(cmd, [0.0, 0.4, 0.1], atol=1e-12)


def test_delta_round_trip_numpy_and_torch_batched():
    rng = np.random.default_rng(0)
    delta = rng.normal(size=(4, 3, 6))
    theta = rng.uniform(-3, 3, size=(4, 3))
    world = g.object_delta_to_world(delta, theta)
    np.testing.assert_allclose(g.object_delta_to_object_frame(world, theta), delta, atol=1e-12)
    tw = g.object_delta_to_world(torch.tensor(delta), torch.tensor(theta))
    assert isinstance(tw, torch.Tensor) and tw.shape == (4, 3, 6)
    np.testing.assert_allclose(tw.numpy(), world, atol=1e-12)


def test_delta_to_world_hand_computed():
    # a step of 0.1 m forward in the object frame of an object facing +y moves it +y in the world
    d = g.object_delta_to_world(np.array([0.1, 0.0, 0.05, 0.2, 0.0, 0.01]), np.array(math.pi / 2))
    np.testing.assert_allclose(d, [0.0, 0.1, 0.05, 0.0, 0.2, 0.01], atol=1e-12)
    nxt = g.apply_object_delta(np.array([0.0, 0.0, math.pi - 0.01, 0, 0, 0]), np.array([0, 0, 0.03, 0, 0, 0]))
    assert nxt[2] == pytest.approx(-math.pi + 0.02)


def test_point_frame_round_trip():
    rng = np.random.default_rng(1)
    p, f, th = rng.normal(size=(10, 2)), rng.normal(size=(10, 2)), rng.uniform(-3, 3, 10)
    np.testing.assert_allclose(g.point_to_world(g.point_in_frame(p, f, th), f, th), p, atol=1e-12)
