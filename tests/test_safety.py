"""Safety properties of every registered controller (what a robot relies on): for random and adversarial states
and goals (NaN, inf, huge values, stale or backwards times, the object far off the bumper, the goal behind the
robot) ``act`` never raises and returns a finite command inside the controller's limits, or zero."""

import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mobipush.core import PushState
from mobipush.registry import default_registry
from mobipush.robot import SIM_LIMITS

ODD = st.sampled_from([math.nan, math.inf, -math.inf, 1e12, -1e12, 1e-300])
NUMBER = st.one_of(st.floats(-20, 20, allow_nan=False), ODD)


def _state(robot, obj, time):
    return PushState.from_poses(np.array(robot, dtype=float), np.array(obj, dtype=float), time=time)


@pytest.fixture(scope="module")
def controllers():
    registry = default_registry(plugins=False)
    built = {name: registry.build(name) for name in registry.names()}
    for name in ("mppi",):  # fewer samples: the property is about inputs, not plan quality
        built[name] = registry.build(name, __import__("mobipush.registry", fromlist=["ControllerRequest"])
                                     .ControllerRequest(samples=32))
    return built


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(robot=st.lists(NUMBER, min_size=5, max_size=5), obj=st.lists(NUMBER, min_size=6, max_size=6),
       goal=st.tuples(NUMBER, NUMBER), time=st.one_of(st.floats(-5, 100, allow_nan=False), ODD))
def test_every_controller_returns_a_safe_command_for_any_state(controllers, robot, obj, goal, time):
    state = _state(robot, obj, time)
    for name, controller in controllers.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                command = np.asarray(controller.act(state, goal), dtype=float)
            except ValueError as err:  # a bad goal may be refused as bad input (InputError), never anything else
                assert "goal" in str(err), (name, err)
                continue
        assert command.shape == (2,) and np.all(np.isfinite(command)), (name, command)
        low, high = SIM_LIMITS.command_low, SIM_LIMITS.command_high
        assert np.all(command >= low - 1e-9) and np.all(command <= high + 1e-9), (name, command)


def test_non_finite_states_give_zero(controllers):
    good_robot, good_obj = [-0.66, 0.0, 0.0, 0.0, 0.0], [0.0] * 6
    for bad in (math.nan, math.inf):
        for where in ("robot", "object"):
            robot, obj = list(good_robot), list(good_obj)
            (robot if where == "robot" else obj)[0] = bad
            for name, controller in controllers.items():
                controller.reset(0)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    command = controller.act(_state(robot, obj, 0.1), (3.0, 0.0))
                assert not np.any(command), (name, where, bad, command)
