"""The simulator-free core: the import boundary, the Controller and Plant contracts and the one episode loop."""

import json
import subprocess
import sys

import numpy as np
import pytest

from mobipush.core import (
    OWN_STOP,
    ContactLossTimer,
    Controller,
    Diagnostics,
    EpisodeProtocol,
    Plant,
    PushState,
    StopRule,
    run_plant_episode,
)
from mobipush.errors import InputError
from mobipush.spec.robot import SIM_LIMITS


def test_core_control_models_and_registry_import_no_simulator():
    code = ("import sys, mobipush.core, mobipush.control, mobipush.models, mobipush.registry\n"
            "import json; print(json.dumps(sorted(m for m in ('mujoco', 'gymnasium', 'stable_baselines3') "
            "if m in sys.modules)))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == []


def test_the_robot_side_loads_no_training_code_and_no_dataset_format():
    """The push controller node with its MPPI built loads neither the trainer, the dataset format (pyarrow), the
    learning loop nor the simulator: a robot's computer needs none of them."""
    code = ("import sys, mobipush.ros.nodes.push_controller\n"
            "from mobipush.registry import ControllerRequest, default_registry\n"
            "default_registry().build('mppi', ControllerRequest(samples=8))\n"
            "heavy = ('pyarrow', 'mujoco', 'gymnasium', 'stable_baselines3', 'optuna', 'mobipush.models.training', "
            "'mobipush.models.workflow', 'mobipush.data.dataset', 'mobipush.learning', 'mobipush.collection')\n"
            "import json; print(json.dumps(sorted(m for m in heavy if m in sys.modules)))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == []


def test_the_state_has_one_home_and_no_old_names():
    """PushState lives in the core (``mobipush.PushState`` is it); the world, which returns it, no longer re-exports
    it or the initial conditions, and the old ``mobipush.world.objects`` module is gone."""
    import importlib.util

    import mobipush
    import mobipush.world

    assert mobipush.PushState is mobipush.core.PushState is PushState
    assert not hasattr(mobipush.world, "PushState") and not hasattr(mobipush.world, "InitialCondition")
    assert importlib.util.find_spec("mobipush.world.objects") is None


class PointPlant:
    """A plant without a simulator: the object sits 0.66 m ahead of the robot and moves with it while the
    robot's y stays inside ``contact_band``; ``wall_x`` is an obstacle."""

    control_dt = 0.1

    def __init__(self, contact_band=(-1.0, 1.0), wall_x=None, creep=None):
        self.contact_band, self.wall_x, self.creep = contact_band, wall_x, creep
        self.limits = SIM_LIMITS
        self._state = None

    @property
    def state(self):
        return self._state

    def reset(self, goal, **placement):
        self._t = 0.0
        self._robot = np.zeros(5)
        self._object = np.array([0.66, 0.0, 0.0, 0.0, 0.0, 0.0])
        self._goal = np.asarray(goal, dtype=float)
        self._state = self._make(True)
        return self._state

    def _make(self, contact):
        hit = self.wall_x is not None and self._object[0] >= self.wall_x
        return PushState(robot=self._robot.copy(), object=self._object.copy(), time=round(self._t, 10),
                         in_contact=contact, contact_gap=0.0, contact_angle=0.0, touching=contact,
                         robot_collision=False, object_collision=bool(hit), friction=0.3, goal=self._goal)

    def step(self, command):
        v, w = self.limits.clip_command(command)
        self._t += self.control_dt
        self._robot[0] += v * self.control_dt
        self._robot[1] += w * self.control_dt  # a crude sideways drift, to lose contact on purpose
        contact = self.contact_band[0] <= self._robot[1] <= self.contact_band[1]
        if contact:
            step = v * self.control_dt if self.creep is None else self.creep(self._t)
            self._object[0] += step
            self._object[3] = v
        else:
            self._object[3] = 0.0
        self._state = self._make(contact)
        return self._state


class Scripted:
    """A controller that always sends one command; done after ``done_after`` calls."""

    def __init__(self, command, done_after=None):
        self.command, self.done_after = np.asarray(command, dtype=float), done_after
        self.diagnostics = Diagnostics()
        self.calls = 0

    def reset(self, seed=None):
        self.calls = 0
        self.diagnostics.clear()

    def act(self, state, goal):
        self.calls += 1
        self.diagnostics.done = self.done_after is not None and self.calls > self.done_after
        return self.command


def test_contracts_are_met_by_world_and_every_registered_controller():
    from mobipush.registry import default_registry
    from mobipush.world import World

    world, plant = World(), PointPlant()
    world.reset(goal=(3.0, 0.0))
    plant.reset(goal=(3.0, 0.0))
    assert isinstance(world, Plant) and isinstance(plant, Plant)
    registry = default_registry()
    for name in registry.names():
        controller = registry.build(name)
        assert isinstance(controller, Controller), name
        assert isinstance(controller.diagnostics, Diagnostics), name


def test_reached_at_the_first_period_inside_the_radius():
    plant = PointPlant()
    plant.reset(goal=(1.0, 0.0))
    result = run_plant_episode(plant, Scripted((0.5, 0.0)), (1.0, 0.0), EpisodeProtocol(rest_timeout=0.0, **OWN_STOP))
    # the object starts 0.34 m short and moves 0.05 m per period: inside 0.05 m after 6 periods (0.04 m)
    assert result.stop_reason == "reached" and result.steps == 6 and result.success
    assert result.accuracy == pytest.approx(0.04) and result.time == pytest.approx(0.6)
    assert result.path_length_object == pytest.approx(0.30) and result.path_length_robot == pytest.approx(0.30)


def test_the_shared_stop_ends_every_controllers_push_on_arrival_or_a_stall():
    plant = PointPlant()
    plant.reset(goal=(1.0, 0.0))
    arrived = run_plant_episode(plant, Scripted((0.5, 0.0)), (1.0, 0.0),
                                EpisodeProtocol(rest_timeout=0.0, arrival_radius=0.12))
    # 0.34 m short, 0.05 m per period: 0.09 m after 5 periods, inside 0.12 m; the 0.05 m 'reached' comes later
    assert arrived.stop_reason == "arrived" and arrived.steps == 5 and arrived.success
    # 0.44 m short; 0.05 m per period for three periods (0.29 m), then 1.5 mm per period: more than the settle
    # rule's 1 mm, so never settled; the stall window (1.5 s, inside 0.4 m from 0.1 s on) first starts after the
    # fast periods at t = 1.8 s (from 0.3 s): 15 x 1.5 mm = 0.0225 m < 0.03 m closer, stalled
    creep = PointPlant(creep=lambda t: 0.05 if t < 0.35 else 0.0015)
    creep.reset(goal=(1.1, 0.0))
    stalled = run_plant_episode(creep, Scripted((0.2, 0.0)), (1.1, 0.0), EpisodeProtocol(rest_timeout=0.0))
    assert stalled.stop_reason == "stalled" and stalled.steps == 18 and stalled.success
    creep.reset(goal=(1.1, 0.0))
    own = run_plant_episode(creep, Scripted((0.2, 0.0)), (1.1, 0.0),
                            EpisodeProtocol(timeout=3.0, rest_timeout=0.0, **OWN_STOP))
    assert own.stop_reason == "timeout" and own.steps == 30  # each controller's own stop: this one never stops
    with pytest.raises(InputError, match="stall_window"):
        EpisodeProtocol(stall_window=0.0)


def test_contact_lost_after_the_allowed_time_only():
    plant = PointPlant(contact_band=(-0.05, 0.05))
    plant.reset(goal=(5.0, 0.0))
    result = run_plant_episode(plant, Scripted((0.3, 0.5)), (5.0, 0.0), EpisodeProtocol(rest_timeout=0.0))
    # y grows 0.05 per period: off the band from period 2 on; lost once off for more than 0.5 s, at period 7
    assert result.stop_reason == "contact_lost" and result.steps == 7 and not result.success


def test_settled_once_no_progress_for_the_settle_time():
    plant = PointPlant(creep=lambda t: 0.05 if t < 0.35 else 0.00005)
    plant.reset(goal=(1.5, 0.0))
    result = run_plant_episode(plant, Scripted((0.2, 0.0)), (1.5, 0.0), EpisodeProtocol(rest_timeout=0.0))
    # three periods of progress, then 0.5 mm/s, under the 1 mm tolerance per settle time: settled 1.0 s later
    assert result.stop_reason == "settled" and result.steps == 3 + 10


def test_collision_and_timeout_and_the_controllers_own_stop():
    plant = PointPlant(wall_x=0.8)
    plant.reset(goal=(3.0, 0.0))
    assert run_plant_episode(plant, Scripted((0.5, 0.0)), (3.0, 0.0), EpisodeProtocol(rest_timeout=0.0)).stop_reason == \
        "collision"
    plant = PointPlant()
    plant.reset(goal=(30.0, 0.0))
    timeout = run_plant_episode(plant, Scripted((0.1, 0.0)), (30.0, 0.0), EpisodeProtocol(timeout=2.0, rest_timeout=0.0))
    assert timeout.stop_reason == "timeout" and timeout.steps == 20
    plant.reset(goal=(30.0, 0.0))
    own = run_plant_episode(plant, Scripted((0.1, 0.0), done_after=4), (30.0, 0.0),
                      EpisodeProtocol(stop_when_done=True, rest_timeout=0.0))
    assert own.stop_reason == "done" and own.steps == 4


def test_rest_phase_stops_the_robot_and_observer_sees_every_push_period():
    plant = PointPlant()
    plant.reset(goal=(1.0, 0.0))
    seen = []
    result = run_plant_episode(plant, Scripted((0.5, 0.0)), (1.0, 0.0), EpisodeProtocol(**OWN_STOP),
                         observer=lambda s, u, s2: seen.append((s.time, tuple(u), s2.time)))
    assert len(seen) == 6 and seen[0] == (0.0, (0.5, 0.0), 0.1)
    assert np.all(result.commands[6:] == 0.0) and len(result.commands) > 6  # stopped, then at rest


def test_contact_loss_timer_and_stop_rule_by_hand():
    timer = ContactLossTimer(0.5, 0.1)
    assert [timer.update(c) for c in (False,) * 5] == [False] * 5
    assert timer.update(False) and not timer.update(True)  # 0.6 s off: lost; back on: reset
    rule = StopRule(EpisodeProtocol(reach_radius=None, settle_radius=None, contact_loss_time=None, **OWN_STOP),
                    (1.0, 0.0), 0.1)
    plant = PointPlant()
    rule.start(plant.reset(goal=(1.0, 0.0)))
    assert all(rule.update(plant.step((0.5, 0.0))) is None for _ in range(10))  # every rule off


def test_bad_protocol_and_goal_rejected():
    with pytest.raises(InputError, match="timeout"):
        EpisodeProtocol(timeout=0.0)
    with pytest.raises(InputError, match="contact_loss_time"):
        EpisodeProtocol(contact_loss_time=-1.0)
    plant = PointPlant()
    plant.reset(goal=(1.0, 0.0))
    with pytest.raises(InputError, match="goal"):
        run_plant_episode(plant, Scripted((0.5, 0.0)), (float("nan"), 0.0))
