"""Faults of a real lab (mobipush.faults, design.md section 8): their spelling, each fault's effect measured against
its setting, what the controller sees versus what is scored, and the controllers' answers to old states."""

import json
import math
import warnings
from dataclasses import replace

import numpy as np
import pytest
from _cli import run_cli

from mobipush.core import EpisodeProtocol, PushState, run_plant_episode
from mobipush.faults import DelayedPlant, FaultConfig, FaultError, SensorChannel, dropout_start_probability, fault_layers
from mobipush.spec.robot import SIM_LIMITS
from mobipush.world import FrictionVariability, Scenario, World

DT = 0.1


def _state(t: float, x: float = 0.0) -> PushState:
    return PushState(robot=np.array([x - 0.66, 0.0, 0.0, 0.5, 0.0]), object=np.array([x, 0.0, 0.0, 0.5, 0.0, 0.0]),
                     time=round(t, 10), in_contact=True, contact_gap=0.0, contact_angle=0.0, touching=True,
                     robot_collision=False, object_collision=False, friction=0.3)


def _stream(channel: SensorChannel, periods: int, speed: float = 0.5):
    """Feed states of an object moving at ``speed`` along x; return (true, seen) pairs."""
    pairs = [(_state(0.0), channel.start(_state(0.0)))]
    for k in range(1, periods + 1):
        true = _state(k * DT, speed * k * DT)
        pairs.append((true, channel.observe(true)))
    return pairs


# ---------------------------------------------------------------------------- spelling
def test_fault_options_parse_round_trip_and_label():
    faults = FaultConfig.parse(["pose_noise=0.005,1", "dropout=0.1, 0.3", "latency=0.1", "mass=1.5", "shove=-2"])
    assert faults.pose_noise == (0.005, 1.0) and faults.dropout == (0.1, 0.3) and faults.latency == 0.1
    assert faults.shove == -2.0 and faults.friction_patch is None
    assert FaultConfig.from_mapping(json.loads(json.dumps(faults.to_dict()))) == faults
    assert FaultConfig.from_mapping({"dropout": [0.1, 0.3]}).dropout == (0.1, 0.3)  # a TOML list
    assert faults.label() == "pose_noise=0.005,1 dropout=0.1,0.3 latency=0.1 mass=1.5 shove=-2"
    assert FaultConfig().label() == "clean" and not FaultConfig().active
    assert faults.senses and not FaultConfig(mass=2.0).senses


@pytest.mark.parametrize("options, words", [
    (["foo=1"], "unknown fault key"),
    (["latency"], "KEY=VALUE"),
    (["latency=0.1", "latency=0.2"], "twice"),
    (["latency=-0.1"], "latency"),
    (["latency=nan"], "latency"),
    (["pose_noise=0.005"], "pose_noise"),
    (["pose_noise=1,1"], "position std"),
    (["dropout=1.0,0.3"], "dropout rate"),
    (["dropout=0.1,0"], "max burst"),
    (["mass=0"], "mass"),
    (["friction_patch=abc"], "friction_patch"),
    (["shove=1e6"], "shove"),
])
def test_bad_fault_values_are_refused_by_name(options, words):
    with pytest.raises(FaultError, match=words):
        FaultConfig.parse(options)


def test_a_mass_factor_that_leaves_the_object_range_is_refused():
    with pytest.raises(ValueError, match="mass"):
        _ = Scenario(obj="box:length=0.48,width=0.32,height=0.32,mass=100,friction=0.3",
                     faults=FaultConfig(mass=5.0)).physical_spec


# ---------------------------------------------------------------------------- sensing
def test_dropout_start_probability_matches_hand_computed_values():
    assert dropout_start_probability(0.1, 1.0) == pytest.approx(1 / 9)  # 1 dropped in 1 + 9 periods
    assert dropout_start_probability(0.1, 2.0) == pytest.approx(0.1 / 1.8)
    assert dropout_start_probability(0.0, 3.0) == 0.0
    assert dropout_start_probability(0.9, 1.0) == 1.0


def test_dropouts_have_the_rate_and_burst_length_asked_for_and_report_the_pose_age():
    channel = SensorChannel(FaultConfig(dropout=(0.1, 0.3)), seed=3, dt=DT)
    pairs = _stream(channel, 20_000)
    held = [seen.age > 1e-9 for _, seen in pairs[1:]]
    assert np.mean(held) == pytest.approx(0.1, abs=0.01)
    bursts, run = [], 0
    for h in held + [False]:
        if h:
            run += 1
        elif run:
            bursts.append(run)
            run = 0
    assert max(bursts) == 3 and min(bursts) == 1  # up to 0.3 s at 0.1 s periods
    for true, seen in pairs[1:200]:
        assert seen.time == true.time  # stamped now ...
        assert seen.object[0] == pytest.approx(true.object[0] - 0.5 * seen.age)  # ... with the held pose's age


def test_latency_hands_over_the_state_that_old_exactly_between_periods_too():
    for latency, lag in ((0.1, 0.1), (0.25, 0.25), (0.05, 0.05)):
        pairs = _stream(SensorChannel(FaultConfig(latency=latency), seed=0, dt=DT), 30)
        for true, seen in pairs[5:]:
            assert seen.age == pytest.approx(lag)
            assert seen.object[0] == pytest.approx(true.object[0] - 0.5 * lag)
    true, seen = _stream(SensorChannel(FaultConfig(latency=0.2), seed=0, dt=DT), 1)[1]
    assert seen.object[0] == 0.0  # before the episode began the object stood at its start


def test_pose_noise_has_the_asked_standard_deviations():
    channel = SensorChannel(FaultConfig(pose_noise=(0.005, 1.0)), seed=1, dt=DT)
    pairs = _stream(channel, 5000)
    dx = np.array([seen.object[0] - true.object[0] for true, seen in pairs])
    dth = np.array([seen.robot[2] - true.robot[2] for true, seen in pairs])
    assert dx.std() == pytest.approx(0.005, rel=0.05) and abs(dx.mean()) < 3e-4
    assert dth.std() == pytest.approx(math.radians(1.0), rel=0.05)
    assert np.all([seen.age == 0.0 for _, seen in pairs])


def test_the_sensing_stream_is_fixed_by_the_seed():
    def seen(seed):
        return [s.object[0] for _, s in _stream(SensorChannel(FaultConfig(pose_noise=(0.01, 1), dropout=(0.2, 0.5)),
                                                              seed=seed, dt=DT), 100)]
    assert seen(4) == seen(4) and seen(4) != seen(5)


# ---------------------------------------------------------------------------- acting late
class WholePeriodPlant:
    """Records the command it is stepped with (no ``advance``: whole periods only)."""

    control_dt = DT
    limits = SIM_LIMITS

    def __init__(self):
        self.applied, self._t = [], 0.0

    @property
    def state(self):
        return _state(self._t)

    def reset(self, goal, **placement):
        self._t = 0.0
        return self.state

    def step(self, command):
        self.applied.append(np.asarray(command, dtype=float).copy())
        self._t = round(self._t + DT, 10)
        return self.state


def test_a_delayed_plant_applies_each_command_that_much_later():
    inner = WholePeriodPlant()
    plant = DelayedPlant(inner, 0.2)
    for k in range(5):
        plant.step((0.1 * (k + 1), 0.0))
    assert [float(c[0]) for c in inner.applied] == pytest.approx([0.0, 0.0, 0.1, 0.2, 0.3])


def test_a_fractional_command_delay_switches_inside_the_period():
    def distance(delay):
        world = World(Scenario(friction=FrictionVariability.none()))
        world.reset(goal=(3.0, 0.0))
        plant = DelayedPlant(world, delay) if delay else world
        x0 = world.state.robot[0]
        for _ in range(10):  # past the acceleration ramp
            plant.step((0.5, 0.0))
        return world.state.robot[0] - x0

    now, half, whole = distance(0.0), distance(0.05), distance(0.1)
    assert now > half > whole > 0
    # a later start loses about 0.5 m/s x the delay once the ramp has settled
    assert now - whole == pytest.approx(0.05, abs=0.015) and now - half == pytest.approx(0.025, abs=0.01)


# ---------------------------------------------------------------------------- physical faults
def test_mass_and_friction_faults_change_the_simulated_object_not_the_named_one():
    scenario = Scenario(faults=FaultConfig(mass=1.5, friction=0.5), friction=FrictionVariability.none())
    world = World(scenario)
    assert scenario.object_spec.mass == 4.0 and world.spec.mass == pytest.approx(6.0)
    assert world.model.body("object").mass[0] == pytest.approx(6.0)
    assert world.reset(goal=(3.0, 0.0)).friction == pytest.approx(0.15)


def _push_straight(scenario: Scenario, periods: int = 70) -> list[PushState]:
    world = World(scenario)
    states = [world.reset(goal=(3.0, 0.0))]
    for _ in range(periods):
        states.append(world.step((0.5, 0.0)))
    return states


def test_the_friction_patch_lies_across_the_path_from_30_to_70_percent_of_the_way():
    states = _push_straight(Scenario(faults=FaultConfig(friction_patch=2.0), friction=FrictionVariability.none()))
    for s in states[1:]:
        inside = 0.9 <= s.object[0] <= 2.1
        assert s.friction == pytest.approx(0.6 if inside else 0.3), s.object[0]
    assert any(s.friction == pytest.approx(0.6) for s in states) and states[-1].object[0] > 2.2


def test_a_shove_pushes_the_object_sideways_once_half_way():
    shoved = _push_straight(Scenario(faults=FaultConfig(shove=2.0), friction=FrictionVariability.none()), 40)
    clean = _push_straight(Scenario(friction=FrictionVariability.none()), 40)
    vy = np.array([s.object[4] for s in shoved])
    k = int(np.argmax(vy))
    assert vy[k] == pytest.approx(clean[k].object[4] + 2.0 / 4.0, abs=1e-6)  # J / m, to the left of the path
    assert shoved[k].object[0] >= 1.5 > shoved[k - 1].object[0]
    assert max(abs(s.object[4]) for s in clean) < 0.1


def test_faults_leave_the_start_and_the_floor_of_the_seed_as_in_the_clean_run():
    from mobipush.experiments.episode import collision_free_start

    def start(faults):
        world = World(Scenario(seed=7, faults=faults))
        collision_free_start(world, (3.0, 0.0), 7)
        return world.state

    clean, faulty = start(None), start(FaultConfig(pose_noise=(0.01, 2.0), dropout=(0.2, 0.5), latency=0.1))
    assert np.array_equal(clean.robot, faulty.robot) and clean.friction == faulty.friction


# ---------------------------------------------------------------------------- the episode loop
class Recorder:
    """A controller that drives straight and remembers what it saw."""

    def __init__(self):
        from mobipush.core import Diagnostics

        self.diagnostics = Diagnostics()
        self.seen = []

    def reset(self, seed=None):
        self.seen.clear()

    def act(self, state, goal):
        self.seen.append(state)
        return np.array([0.4, 0.0])


def test_the_controller_sees_the_faulty_state_and_the_record_keeps_the_true_one():
    world = World(Scenario(seed=2, faults=FaultConfig(pose_noise=(0.02, 0.0), latency=0.1)))
    world.reset(goal=(3.0, 0.0))
    plant, sensor = fault_layers(world, world.scenario.faults, 2)
    controller = Recorder()
    truth = []
    result = run_plant_episode(plant, controller, (3.0, 0.0), EpisodeProtocol(timeout=3.0, settle_radius=None,
                                                                         rest_timeout=0.0),
                         observer=lambda s, c, n: truth.append(n), sensor=sensor)
    assert np.array_equal(result.object[1:], np.array([s.object for s in truth]))
    seen_x = np.array([s.object[0] for s in controller.seen[2:]])
    true_x = result.object[1:len(controller.seen) - 1, 0]  # 0.1 s older: one period
    assert np.std(seen_x - true_x) == pytest.approx(0.02, rel=0.3)
    assert all(s.age == pytest.approx(0.1) for s in controller.seen[1:])
    first_move = next(i for i, c in enumerate(result.commands) if c[0] > 0)
    moved = next(i for i, o in enumerate(result.robot) if o[3] > 1e-3)
    assert moved >= first_move + 2  # the command acts 0.1 s late


# ---------------------------------------------------------------------------- the controllers' answers
@pytest.fixture(scope="module")
def controllers():
    from mobipush.registry import ControllerRequest, default_registry

    registry = default_registry(plugins=False)
    return {name: registry.build(name, ControllerRequest(samples=32) if name == "mppi" else ControllerRequest())
            for name in registry.names(pushing=True)}


def test_a_state_older_than_the_stale_timeout_gives_zero_and_one_warning_per_kind(controllers):
    state = _state(1.0)
    old = replace(state, age=0.6)
    for name, controller in controllers.items():
        controller.reset(0)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            for _ in range(3):
                assert not np.any(controller.act(old, (3.0, 0.0))), name
            assert "stale" in controller.diagnostics.warning
            controller.act(replace(state, object=np.full(6, np.nan)), (3.0, 0.0))
        kinds = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
        assert len(kinds) == 2 and "stale" in kinds[0] and "NaN" in kinds[1], (name, kinds)
        assert np.any(controller.act(replace(state, age=0.3), (3.0, 0.0))), name  # young enough: it pushes


def test_the_mppi_plans_from_the_state_predicted_over_its_age(controllers):
    mppi = controllers["mppi"]
    mppi.reset(0)
    robot, obj = np.array([-0.66, 0.0, 0.0, 0.45, 0.0]), np.array([0.0, 0.0, 0.0, 0.45, 0.0, 0.0])
    assert np.array_equal(mppi.predicted_start(robot, obj, 0.0)[0:11], np.concatenate([robot, obj]))
    for _ in range(3):
        mppi._sending(np.array([0.45, 0.0]))
    ahead = mppi.predicted_start(robot, obj, 0.2)
    assert ahead[0] == pytest.approx(-0.66 + 0.09, abs=0.005)  # two periods at 0.45 m/s
    assert 0.05 < ahead[5] < 0.12  # the model pushes the box along
    off = replace(mppi.pushing, compensate_age=False)
    assert off.compensate_age is False


def test_compensation_can_be_switched_off_per_suite():
    from mobipush.experiments.execution import ControllerCache
    from mobipush.experiments.suites import SuiteConfig
    from mobipush.registry import ControllerError

    suite = SuiteConfig(name="x", controllers=("mppi",), controller_options={"mppi": {"compensate_age": False}})
    settings = ControllerCache(suite).settings("mppi", "box")
    assert settings["pushing"]["compensate_age"] is False
    with pytest.raises(ValueError, match="controllers the suite does not run"):
        SuiteConfig(name="x", controllers=("mppi",), controller_options={"sac": {}})
    bad = SuiteConfig(name="x", controllers=("mppi",), controller_options={"mppi": {"warp": 9}})
    with pytest.raises(ControllerError, match="warp"):
        ControllerCache(bad).settings("mppi", "box")


# ---------------------------------------------------------------------------- suites and the command line
def test_suite_faults_are_validated_recorded_and_merged_with_mocap_noise(tmp_path):
    from mobipush.experiments import load_suite

    file = tmp_path / "s.toml"
    file.write_text('goals = [[2.0, 1.0]]\nseeds = 1\n[faults]\nlatency = 0.1\ndropout = [0.1, 0.3]\n')
    suite = load_suite(file)
    assert suite.faults == {"latency": 0.1, "dropout": [0.1, 0.3]}
    assert suite.scenario("box").faults == FaultConfig(latency=0.1, dropout=(0.1, 0.3))
    file.write_text('[faults]\nlatnecy = 0.1\n')
    with pytest.raises(ValueError, match="latnecy"):
        load_suite(file)
    real = load_suite("real-profile")
    assert real.fault_config().pose_noise == pytest.approx((0.001, 0.3))


def test_a_small_fault_sweep_runs_reports_and_pairs_with_the_clean_run(tmp_path):
    from mobipush.experiments import BUILTIN_SWEEPS, report_sweep, run_sweep
    from mobipush.experiments.fault_sweeps import FAULT_FAMILIES

    sweep = replace(BUILTIN_SWEEPS["faults"].with_overrides(seeds=2, goals=[(1.5, 0.0)], controllers=["adaptive"]),
                    families=tuple(f for f in FAULT_FAMILIES if f.key == "latency"))
    assert [m.name for m in sweep.members] == ["clean", "latency-mild", "latency-moderate", "latency-severe"]
    run_sweep(sweep, tmp_path)
    summary = report_sweep(sweep, tmp_path)
    assert summary["complete"] and len(summary["rows"]) == 4
    record = json.loads(next((tmp_path / "latency-severe" / "episodes").glob("*.json")).read_text())
    assert record["faults"] == {"latency": 0.2}
    severe = summary["rows"][-1]
    def successes(member: str) -> dict:
        files = (tmp_path / member / "episodes").glob("*.json")
        return {(r["seed"], tuple(r["goal"])): r["success"] for r in map(json.loads, (f.read_text() for f in files))}

    clean, faulty = successes("clean"), successes("latency-severe")
    assert severe["severity"] == "severe"  # pairs: the seeds where both the clean and the faulty push succeeded
    assert severe["paired_pairs"] == sum(clean[key] and faulty[key] for key in clean)
    assert (tmp_path / "degradation.png").stat().st_size > 10_000
    assert "| latency | severe | 200 ms | adaptive |" in (tmp_path / "summary.md").read_text()


def test_push_takes_faults_and_refuses_bad_ones():
    ok = run_cli("push", "--goal", "1.5,0", "--controller", "adaptive", "--fault", "latency=0.1",
                 "--fault", "mass=1.5", "--json")
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["faults"] == {"latency": 0.1, "mass": 1.5}
    bad = run_cli("push", "--goal", "1.5,0", "--fault", "dropout=2,0.3")
    assert bad.returncode == 2 and bad.stdout == "" and "dropout rate" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1


# ---------------------------------------------------------------------------- the actuation delay, inferred
def _replayed_speeds(lag: int, periods: int = 30):
    """Commands of a push that speeds up, turns and slows down, and the speeds a base with ``lag`` periods of
    actuation delay would measure (the acceleration ramp of the sim limits)."""
    step = SIM_LIMITS.accel_bounds * DT
    commands = [np.array([min(0.5, 0.05 * k), 0.3 if 10 <= k < 16 else 0.0]) for k in range(periods)]
    speeds, speed = [], np.zeros(2)
    for k in range(periods):
        held = commands[k - lag] if k - lag >= 0 else np.zeros(2)
        speed = speed + np.clip(held - speed, -step, step)
        speeds.append(speed.copy())
    return commands, speeds


@pytest.mark.parametrize("lag", [0, 1, 2, 3])
def test_the_delay_estimator_finds_the_delay_of_a_replayed_base(lag):
    from mobipush.control.delay import ActuationDelayEstimator

    estimator = ActuationDelayEstimator(SIM_LIMITS)
    commands, speeds = _replayed_speeds(lag)
    estimator.measured(0.0, 0.0, 0.0)
    for k, (command, speed) in enumerate(zip(commands, speeds)):
        estimator.sent(k * DT, command)
        estimator.measured((k + 1) * DT, *speed)
    assert estimator.periods == lag
    errors = estimator.replay_errors()
    assert errors[lag] == pytest.approx(0.0, abs=1e-12) and np.all(np.delete(errors, lag) > 1e-3)


def test_the_delay_estimator_keeps_its_estimate_while_a_steady_push_says_nothing():
    from mobipush.control.delay import ActuationDelayEstimator

    estimator = ActuationDelayEstimator(SIM_LIMITS, window=10)
    commands, speeds = _replayed_speeds(2)
    estimator.measured(0.0, 0.0, 0.0)
    for k, (command, speed) in enumerate(zip(commands, speeds)):
        estimator.sent(k * DT, command)
        estimator.measured((k + 1) * DT, *speed)
    for k in range(30, 60):  # a steady 0.5 m/s push: every delay replays it alike
        estimator.sent(k * DT, (0.5, 0.0))
        estimator.measured((k + 1) * DT, 0.5, 0.0)
    assert estimator.periods == 2


def test_resuming_accepts_records_from_before_a_setting_existed_only_at_its_default(tmp_path):
    from mobipush.experiments import run_suite
    from mobipush.experiments.runner import EPISODE_DIR
    from mobipush.experiments.suites import SuiteConfig

    suite = SuiteConfig(name="x", goals=((1.5, 0.0),), seeds=2, controllers=("mppi",), samples=32)
    run_suite(suite, tmp_path)
    files = sorted((tmp_path / EPISODE_DIR).glob("*.json"))
    record = json.loads(files[0].read_text())
    del record["settings"]["pushing"]["estimate_delay"]  # as written before the setting existed
    files[0].write_text(json.dumps(record))
    files[1].unlink()
    assert len(run_suite(suite, tmp_path)) == 2  # the missing field's default is today's value: resumed
    other = SuiteConfig(name="x", goals=((1.5, 0.0),), seeds=2, controllers=("mppi",), samples=32,
                        controller_options={"mppi": {"estimate_delay": True}})
    (tmp_path / "suite.json").unlink()  # only the settings check stands between the two runs now
    with pytest.raises(ValueError, match="estimate_delay"):
        run_suite(other, tmp_path)


def test_pose_noise_is_one_model_in_radians_for_the_world_and_the_fault_channel():
    """The world's mocap noise and the sensing fault's share PoseNoise: three draws per pose (x, y, then theta,
    wrapped), the fault's degrees converted once."""
    import math

    from mobipush.errors import InputError
    from mobipush.faults.noise import PoseNoise
    from mobipush.world import PoseNoise as WorldPoseNoise

    assert WorldPoseNoise is PoseNoise
    noise = PoseNoise.from_degrees(0.01, 2.0)
    assert noise.angle_std == math.radians(2.0)
    robot, obj = np.array([0.0, 0.0, math.pi - 1e-3, 0.3, 0.0]), np.array([0.6, 0.0, 0.0, 0, 0, 0])
    noisy_robot, noisy_obj = robot.copy(), obj.copy()
    noise.apply(np.random.default_rng(7), noisy_robot, noisy_obj)
    draws = np.random.default_rng(7)
    for before, after in ((robot, noisy_robot), (obj, noisy_obj)):
        dx, dy = draws.normal(0.0, 0.01, 2)
        dtheta = draws.normal(0.0, math.radians(2.0))
        assert after[0:2] == pytest.approx(before[0:2] + [dx, dy])
        assert after[2] == pytest.approx(math.remainder(before[2] + dtheta, 2 * math.pi))
        assert np.array_equal(after[3:], before[3:])  # velocities untouched
    with pytest.raises(InputError, match="angle_std"):
        PoseNoise(0.01, -1.0)
