"""Safety properties of every registered controller (what a robot relies on): for random and adversarial states
and goals (NaN, inf, huge values, stale or backwards times, the object far off the bumper, the goal behind the
robot) ``act`` never raises and returns a finite command inside the controller's limits, or zero."""

import math
import warnings
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mobipush.core import PushState
from mobipush.errors import InputError
from mobipush.registry import default_registry
from mobipush.spec.robot import SIM_LIMITS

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


AGE = st.one_of(st.floats(0, 2, allow_nan=False), st.sampled_from([math.nan, math.inf, -1.0, 1e12]))


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(robot=st.lists(st.floats(-20, 20, allow_nan=False), min_size=5, max_size=5),
       obj=st.lists(st.floats(-20, 20, allow_nan=False), min_size=6, max_size=6), age=AGE)
def test_any_state_age_gives_a_safe_command_and_old_ones_give_zero(controllers, robot, obj, age):
    from dataclasses import replace

    from mobipush.control.inputs import STALE_AGE

    state = replace(_state(robot, obj, 1.0), age=age)
    for name, controller in controllers.items():
        controller.reset(0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            command = np.asarray(controller.act(state, (3.0, 0.0)), dtype=float)
        assert command.shape == (2,) and np.all(np.isfinite(command)), (name, command)
        assert np.all(command >= SIM_LIMITS.command_low - 1e-9) and np.all(command <= SIM_LIMITS.command_high + 1e-9)
        if not (age <= STALE_AGE):  # NaN and inf count as stale
            assert not np.any(command), (name, age, command)


FAULTS = st.fixed_dictionaries({}, optional={
    "pose_noise": st.tuples(st.floats(0, 0.5), st.floats(0, 45)),
    "dropout": st.tuples(st.floats(0, 0.95), st.floats(0.01, 10)),
    "latency": st.floats(0, 2),
    "friction_patch": st.floats(0.05, 10),
    "mass": st.floats(0.05, 10),
    "friction": st.floats(0.05, 3),
    "shove": st.floats(-100, 100),
})


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(faults=FAULTS, seed=st.integers(0, 2**31 - 1), goal=st.sampled_from([(1.0, 0.0), (1.0, 1.0), (-1.0, 0.5)]))
def test_no_fault_at_any_severity_gives_a_bad_command_or_an_exception(controllers, faults, seed, goal):
    from mobipush.core import EpisodeProtocol
    from mobipush.experiments.episode import run_episode
    from mobipush.faults import FaultConfig
    from mobipush.world import Scenario

    scenario = Scenario(faults=FaultConfig.from_mapping(faults))
    protocol = EpisodeProtocol(timeout=1.5, rest_timeout=0.0)
    for name, controller in controllers.items():
        watched = _Watched(controller)  # the loop clips what it applies: check what the controller answered
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = run_episode(watched, goal, seed, scenario, protocol, name=name)
        commands = np.array(watched.answers)
        assert commands.shape == (result.steps, 2) and np.all(np.isfinite(commands)), (name, faults)
        assert np.all(commands >= SIM_LIMITS.command_low - 1e-9) and np.all(commands <= SIM_LIMITS.command_high + 1e-9)
        assert np.all(np.isfinite(result.object)), (name, faults)


class _Watched:
    """A controller that keeps every answer of the one it wraps."""

    def __init__(self, inner):
        self.inner, self.answers = inner, []

    @property
    def diagnostics(self):
        return self.inner.diagnostics

    def reset(self, seed=None):
        self.inner.reset(seed)

    def act(self, state, goal):
        answer = np.asarray(self.inner.act(state, goal), dtype=float)
        self.answers.append(answer.copy())
        return answer


def test_the_mppi_stops_when_no_sampled_plan_has_a_finite_cost():
    """A model gone bad (NaN weights: every rollout and cost NaN) gives zero and a warning, not the engine's
    fallback, the nominal forward push at 0.45 m/s; alone and in a batch."""
    import torch

    from mobipush.control.batched import BatchedPlanner
    from mobipush.control.pushing import PushingMPPI
    from mobipush.core.state import PushState
    from mobipush.models import GaussianEnsemble

    model = GaussianEnsemble().eval()
    with torch.no_grad():
        model.weights[-1].fill_(float("nan"))
    controller = PushingMPPI(model)
    state = PushState.from_poses(np.array([-0.66, 0.0, 0.0, 0.2, 0.0]), np.zeros(6), time=0.1)
    with pytest.warns(RuntimeWarning, match="NaN or inf cost"):
        command = controller.act(state, (3.0, 0.0))
    assert np.array_equal(command, np.zeros(2)) and "NaN or inf cost" in controller.last_warning
    planner = BatchedPlanner([controller, controller.sibling()])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        commands = planner.act([(0, state, (3.0, 0.0)), (1, state, (2.0, 1.0))])
    assert all(np.array_equal(c, np.zeros(2)) for c in commands.values())


def test_the_mppi_reports_failure_after_max_invalid_steps_and_the_episode_stops():
    """A model that returns NaN: every step gives zero and a warning; after ``max_invalid_steps`` in a row the
    controller reports failure and the episode ends as ``controller_failed`` (alone, in a batch, and on the robot
    side's loop), having commanded nothing but zero."""
    import torch

    from mobipush.control.pushing import PushingConfig, PushingMPPI
    from mobipush.core.episode import FAILED_STOP, EpisodeProtocol, run_plant_episode
    from mobipush.experiments.batched import BatchJob, batch_controllers, run_batch
    from mobipush.models import GaussianEnsemble
    from mobipush.ros.push_loop import PushControlLoop, push_status
    from mobipush.spec.robot import SIM_LIMITS
    from mobipush.world import World

    model = GaussianEnsemble().eval()
    with torch.no_grad():
        model.weights[-1].fill_(float("nan"))
    with pytest.raises(InputError, match="max_invalid_steps"):
        PushingConfig(max_invalid_steps=0)
    controller = _Watched(PushingMPPI(model, pushing=PushingConfig(max_invalid_steps=3)))
    world = World()
    world.reset(goal=(3.0, 0.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        result = run_plant_episode(world, controller, (3.0, 0.0), EpisodeProtocol())
    assert result.stop_reason == FAILED_STOP and len(controller.answers) == 3
    assert all(np.array_equal(a, np.zeros(2)) for a in controller.answers)
    assert "3 steps in a row" in controller.inner.diagnostics.failed
    controller.inner.reset(0)
    assert controller.inner.diagnostics.failed is None  # a new episode starts clean
    loop = PushControlLoop(controller.inner, SIM_LIMITS)
    loop.set_goal((3.0, 0.0))
    state = world.state
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        outs = [loop.on_state(replace(state, time=state.time + 0.1 * k), state.time + 0.1 * k) for k in range(4)]
    assert outs[-1].status == "finished" and outs[-1].reason == FAILED_STOP
    assert push_status(loop, "mppi")["state"] == "failed"
    pair = batch_controllers(PushingMPPI(model, pushing=PushingConfig(max_invalid_steps=2)), 2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        batch = run_batch([BatchJob(c, (3.0, 0.0), seed) for seed, c in enumerate(pair)])
    assert [r.stop_reason for r in batch] == [FAILED_STOP, FAILED_STOP] and all(r.steps == 2 for r in batch)
