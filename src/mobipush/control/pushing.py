"""``PushingMPPI``: the learning-based pushing controller (thesis section 4.1.2).

MPPI rolls out K command sequences with the unicycle robot and the ensemble-mean object
(:class:`~mobipush.control.push_dynamics.PushRollout`), scores them with eq 4.8-4.15
(:class:`~mobipush.control.push_cost.PushCost`) and applies the first command. The controller sees a
:class:`~mobipush.world.PushState` and a goal, exactly what the real robot's state estimator gives it.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Collection
from dataclasses import asdict, dataclass, field, replace

import numpy as np
import torch

from mobipush.control.corridor_planner import CorridorPlanner
from mobipush.control.delay import ActuationDelayEstimator
from mobipush.control.inputs import state_age
from mobipush.control.mppi import MPPI, SCENARIO_COSTS, MPPIConfig
from mobipush.control.push_cost import HEADINGS, PushCost, PushCostWeights
from mobipush.control.push_dynamics import PROPAGATIONS, PushRollout, member_mean, rollout_state
from mobipush.control.release import ReleaseStop
from mobipush.control.shell import ControllerShell
from mobipush.control.threads import AUTO, EpisodeThreadPolicy, use_threads
from mobipush.core.episode import ProgressWatch
from mobipush.core.state import CONTROL_PERIOD
from mobipush.errors import InputError
from mobipush.spec.robot import SIM_LIMITS, LimitProfile, limit_profile

MAX_COMPENSATED_PERIODS = 20
"""Longest age a plan compensates (:attr:`PushingConfig.compensate_age`), in control periods (2 s)."""

REST_SETTLE_PERIODS = 3
"""Control periods the :attr:`PushingConfig.predicted_rest` rollout runs on after the robot has stopped."""

DEFAULT_SAMPLES = MPPIConfig.samples
"""K of the default controller (README, "Tuning the controller": more samples did not help here)."""


def scaled_to_limits(config: MPPIConfig, limits: LimitProfile, tuned: LimitProfile,
                     keep: Collection[str] = ()) -> MPPIConfig:
    """Engine settings tuned for the profile ``tuned`` (a robot's simulated one), carried to ``limits``.

    On a slower profile the plan keeps its reach: the horizon T grows by ``tuned.v_max / limits.v_max`` (rounded;
    20 steps at 0.5 m/s become 33 at the real Husky's 0.3 m/s, 1.0 m ahead at full speed either way), and each
    command's noise sigma shrinks with its range (``limits.v_max / tuned.v_max``, ``limits.omega_max /
    tuned.omega_max``), so as few samples saturate at the bounds as where it was tuned. On tuning seeds 3000-3011
    under the real limits this took the MPPI from 0.986 success and 0.140 m to 1.00 and 0.095 m, and in the
    thesis's lab from 0.375 success to 1.00 (docs/tutorials/tune-controller.md, "Under the real robot's limits").
    Fields in ``keep`` (set explicitly) stay; the profile ``tuned`` itself gives ``config`` unchanged.
    """
    changes: dict = {}
    if "horizon" not in keep and limits.v_max != tuned.v_max:
        changes["horizon"] = max(1, int(round(config.horizon * tuned.v_max / limits.v_max)))
    ratios = (limits.v_max / tuned.v_max, limits.omega_max / tuned.omega_max)
    if "noise_sigma" not in keep and ratios != (1.0, 1.0) and len(config.noise_sigma) == 2:
        changes["noise_sigma"] = tuple(round(s * r, 6) for s, r in zip(config.noise_sigma, ratios, strict=True))
    return replace(config, **changes) if changes else config


LOOKAHEAD = 3.0
"""Every plan sees at least this far ahead [s]: T >= 30 steps of the 0.1 s period, where the thesis plans 20 (2 s).

Between obstacles since release 4: in the thesis's cramped detour scene a box set off turned away from the way up
to the gap needs a push that turns it further before it turns back, which a 2 s plan never sees (it pushes the box
into the block and holds it there); on tuning seeds 20000-20023 there, T = 30 succeeded in 17 of 24 pushes against
9 of 24 (docs/tutorials/obstacles.md). In free space since release 6: near the goal a 2 s plan turns the box onto
the line to the goal too late and the push stalls beside it; on tuning seeds 3000-3011 at the six goals (72 pushes),
T = 30 took the mean accuracy from 0.034 to 0.017 m at the 0.09 m arrival radius and from 0.037 to 0.013 m at
0.03 m, the stalls from 6 to 2 and from 16 to 2, in the same time (docs/tutorials/tune-controller.md, "How far
ahead"). A profile that plans further already (the real limits' carried 33 steps) keeps its own."""


def horizon_for_lookahead(config: MPPIConfig, keep: Collection[str] = ()) -> MPPIConfig:
    """``config`` with its horizon raised to :data:`LOOKAHEAD` where it is shorter (a horizon set explicitly,
    named in ``keep``, stays)."""
    least = int(round(LOOKAHEAD / CONTROL_PERIOD))
    if "horizon" in keep or config.horizon >= least:
        return config
    return replace(config, horizon=least)


def tuned_engine(limits: LimitProfile, tuned: LimitProfile, config: MPPIConfig | None = None,
                 keep: Collection[str] = (), carry: bool = True) -> MPPIConfig:
    """The engine settings a push under ``limits`` plans with: ``config`` (default: :class:`MPPIConfig`'s, tuned
    under ``tuned``, a robot's simulated profile) carried to the profile (:func:`scaled_to_limits`, unless
    ``carry`` is false) and looking at least :data:`LOOKAHEAD` ahead (:func:`horizon_for_lookahead`); fields named
    in ``keep`` (set explicitly) stay as given. The Husky's: T = 30 under the simulated limits, 33 under the
    real ones."""
    engine = config or MPPIConfig()
    if carry:
        engine = scaled_to_limits(engine, limits, tuned, keep)
    return horizon_for_lookahead(engine, keep)


@dataclass(frozen=True)
class PushingConfig:
    """Settings of :class:`PushingMPPI` beyond the MPPI engine's.

    Args:
        weights: C1..C8 of eq 4.9-4.15.
        limits: ``"sim"``, ``"real"`` or a :class:`LimitProfile`: the command bounds.
        stale_timeout: a state older than this (its ``age``), or whose time has not advanced for this long
            (wall clock), is stale [s].
        matmul_dtype: precision of the rollout's matmuls (``auto`` picks bfloat16 on CPUs that have it).
        nominal_command: ``(v, omega)`` that fills the command sequence at a reset and after each shift:
            a brisk straight push, so a fresh plan starts by pushing rather than standing still.
        arrival_radius: inside this object-goal distance the controller stops pushing and lets the object
            come to rest [m]; 0 pushes until the episode ends. Creeping the last centimetres costs seconds
            and gains little (README, "Tuning the controller").
        stall_radius: inside this object-goal distance [m] the controller also stops once the object has
            come less than ``stall_progress`` [m] closer over the last ``stall_window`` [s] of state time:
            it is then nudging a box that passes the goal to the side, which gains millimetres per second.
            0 turns the rule off. The stop holds until :meth:`PushingMPPI.reset` or a new goal.
        compensate_age: plan from the state predicted for the moment the command acts: the state's ``age``
            (latency, a dropout) plus ``command_delay``, rolled forward with the model under the commands
            already sent (whole control periods, rounded). Off: plan from the state as it is.
        command_delay: the robot's known actuation delay [s] (0: none known).
        estimate_delay: also infer the actuation delay while pushing, from how the measured speeds follow the
            commands sent (:class:`~mobipush.control.delay.ActuationDelayEstimator`), and plan over it too.
        propagation: how the rollout propagates the ensemble: ``mean`` (eq 4.2), ``members`` (trajectory
            sampling), ``moments`` (moment matching) or ``each-member`` (every sample under each member on its
            own, scored by ``member_cost``; :class:`~mobipush.control.push_dynamics.PushRollout`).
        member_cost: with ``each-member`` propagation, a sample's cost from its members' costs: ``worst`` (the
            highest: the choice among K samples cannot favour one that a single member overrates, the winner's
            curse of many samples) or ``mean`` (the expected cost over the members).
        heading: the object heading of the cost's angle terms: ``face`` (a box) or ``line`` (robot to object
            centre; a cylinder), :class:`~mobipush.control.push_cost.PushCost`.
        threads: torch's thread count while this controller plans (process-wide): None leaves it as it is (the
            command line's ``--threads``; reproducible), N sets it at each reset, ``"auto"`` chooses it per episode
            from the step times measured in earlier ones (:class:`~mobipush.control.threads.EpisodeThreadPolicy`:
            one thread when other processes load the cores, two when they are free, the 10 Hz period as the
            budget); for a live robot, not for experiments, whose records must share one thread count.
        feasible_sampling: sample only command sequences the base can follow: each command within the profile's
            acceleration bounds times the control period of the one before, starting from the last command sent
            (the simulated and a real base ramp so). Off: samples jump anywhere within the velocity bounds, and
            the rollout predicts changes of speed the base cannot make in one period (under the real profile's
            0.5 m/s^2 and 1.0 rad/s^2, 0.05 m/s and 0.1 rad/s a period).
        predicted_rest: stop pushing (``arrival_radius``) once the object is predicted to come to rest within the
            radius if the robot stopped now: the model rolled forward under the command ramping from the last one
            sent down to zero within the profile's acceleration bounds (the base pushes on while it brakes: about
            v^2 / 2a, 9 cm from 0.3 m/s at 0.5 m/s^2), plus :data:`REST_SETTLE_PERIODS` for the object to settle.
            Off: stop once the object itself is within the radius, and let it slide past.
        max_invalid_steps: after this many steps in a row without one sampled plan of finite cost (each gives
            zero and a warning), the controller reports failure (``diagnostics.failed``) and the episode stops
            with the stop reason ``controller_failed``.
    """

    weights: PushCostWeights = field(default_factory=PushCostWeights)
    limits: str | LimitProfile = "sim"
    stale_timeout: float = 0.5
    matmul_dtype: str = "auto"
    nominal_command: tuple[float, float] = (0.45, 0.0)
    arrival_radius: float = 0.09
    stall_radius: float = 0.4
    stall_window: float = 1.5
    stall_progress: float = 0.03
    compensate_age: bool = True
    command_delay: float = 0.0
    estimate_delay: bool = False
    propagation: str = "mean"
    member_cost: str = "worst"
    heading: str = "face"
    threads: int | str | None = None
    max_invalid_steps: int = 5
    feasible_sampling: bool = False
    predicted_rest: bool = False

    def __post_init__(self) -> None:
        if not (isinstance(self.max_invalid_steps, int) and self.max_invalid_steps >= 1):
            raise InputError(f"max_invalid_steps={self.max_invalid_steps!r} must be an integer >= 1")
        if not (self.threads is None or self.threads == AUTO
                or (isinstance(self.threads, int) and not isinstance(self.threads, bool) and self.threads >= 0)):
            raise InputError(f"threads={self.threads!r} must be None, an integer >= 0 (0: all cores) or 'auto'")
        if self.heading not in HEADINGS:
            raise InputError(f"heading={self.heading!r}: choose one of {', '.join(HEADINGS)}")
        if self.propagation not in PROPAGATIONS:
            raise InputError(f"propagation={self.propagation!r}: choose one of {', '.join(PROPAGATIONS)}")
        if self.member_cost not in SCENARIO_COSTS:
            raise InputError(f"member_cost={self.member_cost!r}: choose one of {', '.join(SCENARIO_COSTS)}")
        if not (math.isfinite(self.stale_timeout) and self.stale_timeout > 0):
            raise InputError(f"stale_timeout={self.stale_timeout} must be positive")
        for name in ("arrival_radius", "stall_radius", "stall_progress", "command_delay"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"{name}={value} must be >= 0")
        if not (math.isfinite(self.stall_window) and self.stall_window > 0):
            raise InputError(f"stall_window={self.stall_window} must be positive")

    @property
    def limit_profile(self) -> LimitProfile:
        return limit_profile(self.limits)


class PushingMPPI(ControllerShell):
    """Learning-based MPPI pushing; a :class:`~mobipush.core.Controller`. It takes point goals ``(x, y)`` and, in
    free space, pose goals ``(x, y, yaw)`` (:mod:`mobipush.control.pose_goal`).

    Args:
        model: any :class:`~mobipush.models.interface.StepDynamics`: the probabilistic ensemble
            (``mobipush.models.default_model()``) takes the fused fast path, other architectures (LSTM, MDN,
            analytical) the generic batched one.
        config: MPPI engine settings, used as given (default: the tuned ones for ``pushing``'s limits,
            :func:`tuned_engine`, as the CLI and the registry build them: T = 30 under the simulated limits;
            ``MPPIConfig.thesis()`` for the thesis's).
        pushing: :class:`PushingConfig`.
        clock: wall clock for the stale-state check (injectable for tests).
        planner: a :class:`~mobipush.control.corridor_planner.CorridorPlanner` for pushing between
            obstacles: the cost then has the corridor terms of eq 4.16-4.18, replanned when the object leaves
            the corridor. None: free space (eq 4.8-4.15).
    """

    takes_heading = True

    def __init__(self, model, config: MPPIConfig | None = None, pushing: PushingConfig | None = None,
                 clock: Callable[[], float] = time.monotonic, planner: CorridorPlanner | None = None):
        self.model = model
        self.planner = planner
        self.pushing = pushing or PushingConfig()
        self.config = config or tuned_engine(self.pushing.limit_profile, SIM_LIMITS)
        super().__init__(self.pushing.limits, self.pushing.stale_timeout)
        self.cost = PushCost((0.0, 0.0), self.pushing.weights, self.pushing.heading, release=self._release())
        self.rollout = PushRollout(model, matmul_dtype=self.pushing.matmul_dtype, propagation=self.pushing.propagation)
        self.engine = MPPI(self.rollout, self.cost.running_cost, self.cost.terminal_cost,
                           self.limits.command_low, self.limits.command_high, self.config,
                           u_init=self.pushing.nominal_command,
                           rate_limit=(self.limits.accel_bounds * CONTROL_PERIOD
                                       if self.pushing.feasible_sampling else None),
                           scenario_cost=self.pushing.member_cost)
        self._clock = clock
        self._last_time: float | None = None
        self._last_change = clock()
        self._goal = np.full(2, np.nan)
        self._progress = ProgressWatch(self.pushing.stall_radius, self.pushing.stall_window,
                                        self.pushing.stall_progress)
        self._sent: deque[np.ndarray] = deque(maxlen=MAX_COMPENSATED_PERIODS)
        self.delay = ActuationDelayEstimator(self.limits)
        self._now = 0.0
        self._planning_cost = self.cost
        self._share_sums, self._shared_steps, self._invalid_steps = {}, 0, 0
        self._plan_dtypes: set[str] = set()
        self.thread_policy = EpisodeThreadPolicy(budget=CONTROL_PERIOD) if self.pushing.threads == AUTO else None

    def _release(self) -> ReleaseStop | None:
        """The push's end for the cost (``weights.c_release`` > 0 and an arrival radius): arrival at this
        controller's ``arrival_radius``, braking at the profile's ``accel_max``."""
        weight, radius = self.pushing.weights.c_release, self.pushing.arrival_radius
        if weight <= 0 or radius <= 0:
            return None
        return ReleaseStop(weight, radius, self.limits.accel_max)

    def set_model(self, model) -> None:
        """Plan with ``model`` from the next step on (online adaptation swaps in a model conditioned on what it
        learnt); the warm start and the episode's state are kept."""
        self.model = model
        self.rollout = PushRollout(model, matmul_dtype=self.pushing.matmul_dtype, propagation=self.pushing.propagation)
        self.engine.dynamics = self.rollout

    @classmethod
    def thesis(cls, model, pushing: PushingConfig | None = None, **overrides) -> PushingMPPI:
        """The controller with the thesis's MPPI values (:meth:`MPPIConfig.thesis`) and our cost."""
        return cls(model, MPPIConfig.thesis(**overrides), pushing)

    def sibling(self) -> PushingMPPI:
        """A controller with this one's model (the same object), settings and planner configuration and a state
        of its own: another episode of a batch (:class:`mobipush.control.batched.BatchedPlanner`)."""
        planner = self.planner.sibling() if self.planner is not None else None
        return PushingMPPI(self.model, self.config, self.pushing, self._clock, planner)

    def settings(self) -> dict:
        """The engine's and the pushing settings (and the corridor planner's), as the records keep them."""
        engine = {k: v for k, v in asdict(self.config).items() if k not in ("seed", "device")}
        pushing = asdict(self.pushing)
        if pushing["threads"] is None:  # the process's thread count, which the provenance records
            del pushing["threads"]
        if not pushing["weights"]["disabled"]:  # records before critics could be switched off have none
            del pushing["weights"]["disabled"]
        for name in ("feasible_sampling", "predicted_rest"):  # nor those from before these settings
            if not pushing[name]:
                del pushing[name]
        if pushing["propagation"] != "each-member":  # the member cost scores each-member rollouts only
            del pushing["member_cost"]
        settings = {"mppi": engine, "pushing": pushing}
        if self.planner is not None:
            settings["corridor"] = {**asdict(self.planner.corridor_weights), **self.planner.settings()}
        return settings

    def restart(self, seed: int | None = None) -> None:
        """Start a new episode: forget the warm start and the state history; reseed the sampler with ``seed``
        (the episode then depends on the seed alone)."""
        self.engine.reset(seed)
        self._last_time = None
        self._last_change = self._clock()
        self._progress.clear()
        self._sent.clear()
        self._invalid_steps = 0
        self._share_sums: dict[str, float] = {}
        self._shared_steps = 0
        self._plan_dtypes = set()
        self.delay.clear()
        self.cost.forget_goal()  # a pose goal's guide starts where the next episode's object does
        self._goal = np.full(2, np.nan)
        if self.planner is not None:
            self.planner.clear()
        if self.thread_policy is not None:
            use_threads(self.thread_policy.choose())
        elif self.pushing.threads is not None:
            use_threads(self.pushing.threads)

    def unusable_state(self) -> None:
        self.engine.reset()
        self._sending(np.zeros(2))

    def _stop(self, kind: str, reason: str) -> np.ndarray:
        self.engine.reset()
        return self._sending(self.safety_stop(kind, reason))

    def _sending(self, command: np.ndarray) -> np.ndarray:
        """Remember a command as sent (for :meth:`predicted_start` and the delay estimate) and return it."""
        self._sent.append(np.asarray(command, dtype=float).copy())
        if self.pushing.estimate_delay:
            self.delay.sent(self._now, command)
        return command

    def decide(self, state, robot: np.ndarray, obj: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """Plan from the state (compensated for its age) and return the plan's first command; zero once arrived or
        stalled, and a safety stop for a state whose ``time`` has not advanced for ``stale_timeout``."""
        command, start = self._plan_start(state, robot, obj, goal)
        if command is not None:
            return command
        if self.thread_policy is None:
            planned = self.engine.command(start)
        else:
            began = time.perf_counter()
            planned = self.engine.command(start)
            self.thread_policy.record(time.perf_counter() - began)
        self.note_plan_dtype(self.rollout.last_dtype)
        return self.finish(planned)

    def note_plan_dtype(self, dtype: str | None) -> None:
        """Count the matmul dtype a plan of this episode ran in (:meth:`episode_report`); a batched planner, whose
        shared rollout is not this controller's, says it here."""
        if dtype is not None:
            self._plan_dtypes.add(dtype)

    def prepare(self, state, goal) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The first half of :meth:`act`: ``(command, None)`` when no plan is needed (a safety stop, arrival,
        a stall), else ``(None, start)`` with the rollout start ``(14,)`` to plan from, the cost set to the goal
        (or the corridor). :meth:`finish` turns the plan's first command into the answer."""
        admitted = self.admit(state, goal)
        if admitted is None:
            return np.zeros(2), None
        return self._plan_start(state, *admitted)

    def _plan_start(self, state, robot: np.ndarray, obj: np.ndarray, goal: np.ndarray
                    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """:meth:`prepare` after the safety gate."""
        now = self._clock()
        if self._last_time is not None and state.time <= self._last_time:
            if now - self._last_change > self.pushing.stale_timeout:
                return self._stop("stale", f"state is stale (time {state.time} s has not advanced for "
                                  f"{now - self._last_change:.2f} s)"), None
        else:
            self._last_time, self._last_change = float(state.time), now
        age = state_age(state)
        self._now = float(state.time)
        if self.pushing.estimate_delay:
            self.delay.measured(self._now - age, float(robot[3]), float(robot[4]))
        start = self.predicted_start(robot, obj, age)
        obj = start[5:11]
        if goal.shape != self._goal.shape or not np.array_equal(goal, self._goal):
            self._progress.clear()
            self._goal = goal.copy()
        if self.planner is not None:
            if len(goal) == 3:
                raise InputError("a goal heading is planned in free space only: between obstacles the corridor MPPI "
                                 "takes a point goal X,Y")
            cost, _ = self.planner.cost_for(obj[0:2], goal, obj[2])
            self.engine.running_cost, self.engine.terminal_cost = cost.running_cost, cost.terminal_cost
            self._planning_cost = cost
        else:
            self.cost.set_goal(goal, start=obj[0:3])
            self._planning_cost = self.cost
        distance = float(np.hypot(*(goal[0:2] - obj[0:2])))
        arriving = distance < self.pushing.arrival_radius
        if self.pushing.predicted_rest and not arriving:
            arriving = self.rest_distance(start, goal[0:2]) < self.pushing.arrival_radius
        if arriving or self._progress.stalled(float(state.time), distance):
            self.engine.reset()
            self.diagnostics.done = True
            return self._sending(np.zeros(2)), None
        self.diagnostics.done = False
        if self.engine.rate_limit is not None:
            last = self._sent[-1] if self._sent else np.zeros(2)
            self.engine.previous = torch.as_tensor(last, dtype=self.engine.dtype, device=self.engine.device)
        return None, start

    def finish(self, command: np.ndarray) -> np.ndarray:
        """The plan's first command, clipped to the limits (the second half of :meth:`act`); zero and a warning
        when no sampled plan had a finite cost (the engine's own fallback, ``u_init``, is the nominal forward push,
        no safe command for a robot whose model or state has gone bad)."""
        step = self.engine.last
        if step is not None and not step.valid:
            self._invalid_steps += 1
            if self._invalid_steps >= self.pushing.max_invalid_steps:
                self.diagnostics.failed = (f"no sampled plan had a finite cost in {self._invalid_steps} steps in a "
                                           "row (the model or the state has gone bad)")
            return self._stop("no_plan", "every sampled plan had a NaN or inf cost")
        self._invalid_steps = 0
        if step is not None:
            self._note_cost_terms(step)
        return self._sending(self.limits.clip_command(command))

    def _note_cost_terms(self, step) -> None:
        """Each critic's cost of the chosen plan (the highest-weighted sample) in ``diagnostics.cost_terms``, and its
        share of the plan's cost towards :meth:`episode_report`; ``control`` is MPPI's own control cost."""
        best = int(torch.argmax(step.weights))
        terms = self._planning_cost.sample_breakdown(self._deciding_rows(best))
        total = float(step.costs[best])
        if self.config.control_cost:
            terms["control"] = total - sum(terms.values())
        self.diagnostics.cost_terms = terms
        if total > 0:
            for name, value in terms.items():
                self._share_sums[name] = self._share_sums.get(name, 0.0) + value / total
            self._shared_steps += 1

    def _deciding_rows(self, sample: int) -> list[int]:
        """The rollout rows whose cost is sample ``sample``'s: its own row; with scenarios (``each-member``) the
        worst member's row for a ``worst`` member cost, every member's row for ``mean``."""
        per_scenario = self.engine.scenario_costs
        if per_scenario is None:
            return [sample]
        k = per_scenario.shape[1]
        if self.engine.scenario_cost == "worst":
            return [int(torch.argmax(per_scenario[:, sample])) * k + sample]
        return [m * k + sample for m in range(per_scenario.shape[0])]

    def _plan_states(self, step) -> torch.Tensor:
        """The last plan's sampled trajectories ``(K, T, 14)``: with scenarios, each sample's mean over them."""
        return member_mean(step.states, step.states.shape[0] // step.actions.shape[0])

    def episode_report(self) -> dict:
        """What the push's plans were made of: ``cost_shares``, each cost term's mean share of the chosen plan's
        cost over the steps that planned (names as :mod:`mobipush.control.critics`'s; the corridor's between
        obstacles); and once it has planned, ``matmul_dtype``, the precision its rollouts ran in (what
        ``matmul_dtype="auto"`` resolved to on this machine; ``bfloat16+float32`` if both)."""
        steps = max(self._shared_steps, 1)
        report: dict = {"cost_shares": {name: round(total / steps, 6) for name, total in self._share_sums.items()}}
        if self._plan_dtypes:
            report["matmul_dtype"] = "+".join(sorted(self._plan_dtypes))
        return report

    def predicted_start(self, robot: np.ndarray, obj: np.ndarray, age: float) -> np.ndarray:
        """The rollout start ``(14,)`` to plan from: the state's robot ``(5,)`` and object ``(6,)``, rolled forward
        over ``age + command_delay`` (plus the estimated delay with ``estimate_delay``; whole periods) with the
        model and the commands sent in that time (zero before the first), when ``compensate_age`` is on; the state
        itself otherwise."""
        start = rollout_state(robot, obj)
        estimated = self.delay.periods * CONTROL_PERIOD if self.pushing.estimate_delay else 0.0
        delay = self.pushing.command_delay + estimated
        periods = int(round((age + delay) / CONTROL_PERIOD))
        if not self.pushing.compensate_age or periods <= 0:
            return start
        periods = min(periods, MAX_COMPENSATED_PERIODS)
        sent = list(self._sent)[-periods:]
        commands = [np.zeros(2)] * (periods - len(sent)) + sent
        x0 = self.engine.checked_state(start)
        actions = torch.as_tensor(np.array(commands), dtype=x0.dtype, device=x0.device).unsqueeze(0)
        with torch.inference_mode():
            end = member_mean(self.rollout.rollout(x0, actions), self.rollout.scenarios)[0, -1]
            end = end.cpu().numpy().astype(float)
        if not np.all(np.isfinite(end)):
            return start
        return rollout_state(end[0:5], end[5:11])

    def braking_commands(self) -> np.ndarray:
        """``(N, 2)`` the commands of a stop now: from the last command sent down to zero within the profile's
        acceleration bounds, a control period each, then :data:`REST_SETTLE_PERIODS` of zero."""
        last = self._sent[-1] if self._sent else np.zeros(2)
        step = self.limits.accel_bounds * CONTROL_PERIOD
        periods = int(np.ceil(np.max(np.abs(last) / step) - 1e-9))
        ramp = [np.sign(last) * np.maximum(np.abs(last) - step * (k + 1), 0.0) for k in range(periods)]
        return np.array(ramp + [np.zeros(2)] * REST_SETTLE_PERIODS)

    def rest_distance(self, start: np.ndarray, goal: np.ndarray) -> float:
        """How far from ``goal (2,)`` the model predicts the object comes to rest from the rollout start ``(14,)``
        if the robot stopped now (:meth:`braking_commands`); inf when the prediction is not finite."""
        x0 = self.engine.checked_state(start)
        actions = torch.as_tensor(self.braking_commands(), dtype=x0.dtype, device=x0.device).unsqueeze(0)
        with torch.inference_mode():
            rest = member_mean(self.rollout.rollout(x0, actions), self.rollout.scenarios)[0, -1, 5:7]
            rest = rest.cpu().numpy().astype(float)
        return float(np.hypot(*(goal - rest))) if np.all(np.isfinite(rest)) else math.inf

    def planned_path(self) -> np.ndarray | None:
        """The plan of the last :meth:`act`: ``(T, 4)`` robot ``x, y`` and object ``x, y`` in W along the
        highest-weighted sample (what a ROS node shows as its planned trajectory); None before the first plan."""
        step = self.engine.last
        if step is None:
            return None
        best = int(torch.argmax(step.weights))
        states = self._plan_states(step)[best]
        return states[:, [0, 1, 5, 6]].detach().cpu().numpy().astype(float)

    def sampled_object_paths(self, count: int) -> np.ndarray | None:
        """``(S, T, 2)`` the object's path along the ``count`` lowest-cost samples of the last plan; None before it."""
        step = self.engine.last
        if step is None:
            return None
        order = np.argsort(step.costs.detach().cpu().numpy())[:count]
        return self._plan_states(step)[order][:, :, 5:7].detach().cpu().numpy().astype(float)

    def plan_summary(self) -> dict[str, float]:
        """The last plan's ``best_cost``, ``mean_cost``, ``effective_samples`` (1 / sum w^2) and its chosen plan's
        cost terms as ``cost.NAME``; {} before the first plan."""
        step = self.engine.last
        if step is None:
            return {}
        weights = step.weights
        summary = {"best_cost": float(step.costs.min()), "mean_cost": float(step.costs.mean()),
                   "effective_samples": float(1.0 / (weights * weights).sum())}
        terms = self.diagnostics.cost_terms or {}
        return summary | {f"cost.{name}": value for name, value in terms.items()}

    @property
    def corridor(self):
        """The corridor the planner pushes along now (None in free space, or before the first plan)."""
        return self.planner.corridor if self.planner is not None else None
