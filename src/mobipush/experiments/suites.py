"""Experiment suites: which goals, seeds, objects, limits and controllers an experiment runs.

A suite is a small typed config. Three come built in (thesis chapter 5 and Appendix B); users add their
own as a TOML file with the same fields, e.g. ``configs/suites/example.toml``::

    name = "my-suite"
    goals = [[3.0, 0.0], [2.0, 1.0]]
    seeds = 10
    objects = ["box", "cylinder"]
    controllers = ["mppi", "adaptive"]
    limits = "sim"
    pose_noise = false
    model = "default"   # the MPPI's: a recipe, a shipped model or a checkpoint folder
    policy = "default"  # the SAC's: the shipped one or a train-sac folder

    [faults]            # optional: design.md section 8's keys (mobipush.faults)
    latency = 0.1
    dropout = [0.1, 0.3]

Every controller runs on exactly the same seeds: seed ``first_seed + i`` fixes the Table 4.2 initial
condition, the friction draw and the pose noise of episode ``i`` for all controllers alike.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from mobipush.control.sac import POLICY_FILE
from mobipush.core.episode import (
    DEFAULT_ARRIVAL_RADIUS,
    OWN_STOP,
    THESIS_GOALS,
    EpisodeProtocol,
    arrival_stop,
    check_goal_reach,
    checked_arrival_radius,
)
from mobipush.core.seeds import DEVELOPMENT_SEEDS
from mobipush.errors import InputError
from mobipush.faults import FaultConfig
from mobipush.registry import default_registry, policy_dir
from mobipush.spec.objects import parse_object_spec
from mobipush.spec.scenes import load_scene
from mobipush.world import PoseNoise, Scenario

STOP_RULES = ("shared", "own")
"""A suite's ``stop``: the harness's shared arrival and stall stop, or each controller's own."""
MOCAP_NOISE = PoseNoise(position_std=0.001, angle_std=math.radians(0.3))
"""Pose noise of a motion-capture system in the ``real-profile`` suite (sub-millimetre to millimetre)."""
MOCAP_NOISE_FAULT = FaultConfig(pose_noise=(MOCAP_NOISE.position_std, math.degrees(MOCAP_NOISE.angle_std)))
""":data:`MOCAP_NOISE` as a sensing fault: what ``pose_noise = true`` adds to a suite's faults."""


@dataclass(frozen=True)
class SuiteConfig:
    """One experiment: the product goals x objects x controllers x seeds.

    Args:
        name: suite name (the default output folder is ``results/<name>``).
        goals: goal points ``(x, y)`` in W [m].
        seeds: number of seeds per goal, object and controller.
        first_seed: the first seed; the suite uses ``first_seed .. first_seed + seeds - 1`` (default: the
            development block's 10000; ``mobipush bench --block evaluation`` moves it to the held-out block,
            :mod:`mobipush.core.seeds`).
        objects: object specs (``box``, ``extra-box``, ``cylinder`` or a parametrised spec).
        controllers: controller names (``mppi``, ``adaptive``, ``sac``).
        limits: limit profile of the robot and the controllers: ``sim`` or ``real``.
        pose_noise: add motion-capture noise (:data:`MOCAP_NOISE`) to the poses the controllers see; the
            records keep the true poses.
        model: the MPPI's dynamics model: a checkpoint folder, a shipped model's name, or a recipe resolved per
            object (:func:`mobipush.models.resolve.model_folder`): ``default``, each object's learned model,
            else its navigation-data model, else the box model; ``navigation``, the latter two.
        samples: the MPPI's K (None: the tuned default).
        policy: the SAC policy: a ``mobipush train-sac`` folder, or ``default`` (the shipped one).
        scene: a shipped scene or a scene TOML file (:mod:`mobipush.spec.scenes`): its obstacles, its timeout, and
            its goals and limits unless the suite gives its own. None: free space.
        faults: design.md section 8's faults as a mapping (a TOML ``[faults]`` table), e.g.
            ``{"latency": 0.1}``; kept normalised (:meth:`mobipush.faults.FaultConfig.to_dict`).
        controller_options: per controller, settings that differ from its defaults (the registry's
            ``ControllerRequest.options``), e.g. ``{"mppi": {"compensate_age": False}}`` (a TOML
            ``[controller_options.mppi]`` table); they are recorded with the controller's settings.
        stop: ``shared``: the harness stops every controller under the same arrival and stall rule
            (:class:`~mobipush.core.EpisodeProtocol`); ``own``: each stops itself (the MPPI at 0.09 m or a stall,
            the baselines never), as before the rule was shared.
        robot: the robot spec (:mod:`mobipush.spec.robots`): its world, its limit profiles, and the controllers built for
            it (the MPPI's model must have been learned with it). One robot per suite.
        arrival_radius: the shared stop's arrival radius [m] (0.09 as before; below the protocol's 0.05 m reach
            radius that one shrinks with it): the push ends once the object is this close to the goal, and the MPPI
            stops pushing there under either stop rule. The precise-placement suites use 0.03.
    """

    name: str
    goals: tuple[tuple[float, float], ...] | None = None
    seeds: int = 30
    first_seed: int = DEVELOPMENT_SEEDS.start
    objects: tuple[str, ...] = ("box",)
    controllers: tuple[str, ...] = ("mppi", "adaptive", "sac")
    limits: str | None = None
    pose_noise: bool = False
    model: str = "default"
    samples: int | None = None
    policy: str = "default"
    scene: str | None = None
    faults: dict | None = None
    controller_options: dict | None = None
    stop: str = "shared"
    robot: str = "husky"
    arrival_radius: float = DEFAULT_ARRIVAL_RADIUS

    def __post_init__(self) -> None:
        object.__setattr__(self, "arrival_radius", checked_arrival_radius(self.arrival_radius, "suite arrival_radius"))
        if self.stop not in STOP_RULES:
            raise InputError(f"suite stop={self.stop!r}: choose one of {', '.join(STOP_RULES)}")
        if not self.name or any(c in self.name for c in "/\\"):
            raise InputError(f"suite name {self.name!r} must be a plain, non-empty name")
        scene = load_scene(self.scene) if self.scene is not None else None
        if self.goals is None:
            object.__setattr__(self, "goals", scene.goals if scene is not None and scene.goals else THESIS_GOALS)
        if self.limits is None:
            object.__setattr__(self, "limits", scene.limits if scene is not None else "sim")
        goals = tuple(tuple(float(v) for v in g) for g in self.goals)
        if not goals or any(len(g) not in (2, 3) or not all(math.isfinite(v) for v in g) for g in goals):
            raise InputError(f"suite goals {list(self.goals)} must be a non-empty list of finite [x, y] or "
                             f"[x, y, yaw_deg] goals")
        if any(len(g) == 3 for g in goals) and self.scene is not None:
            raise InputError(f"suite goals {list(self.goals)}: goals with a heading are planned in free space only "
                             f"(scene {self.scene!r})")
        object.__setattr__(self, "goals", goals)
        if not (isinstance(self.seeds, int) and self.seeds > 0):
            raise InputError(f"suite seeds={self.seeds!r} must be a positive integer")
        if not (isinstance(self.first_seed, int) and self.first_seed >= 0):
            raise InputError(f"suite first_seed={self.first_seed!r} must be a non-negative integer")
        object.__setattr__(self, "objects", tuple(self.objects))
        object.__setattr__(self, "controllers", tuple(self.controllers))
        if not self.objects:
            raise InputError("suite objects must not be empty")
        for spec in self.objects:
            parse_object_spec(spec)  # raises a clear error on a bad spec
        available = default_registry().names(pushing=True)
        unknown = [c for c in self.controllers if c not in available]
        if not self.controllers or unknown:
            raise InputError(f"suite controllers {list(self.controllers)}: unknown {unknown}; "
                             f"available: {', '.join(available)}")
        if not (policy_dir(str(self.policy)) / POLICY_FILE).is_file():
            raise InputError(f"suite policy={self.policy!r} must be 'default' or a SAC policy folder (with "
                             f"{POLICY_FILE}); none there")
        if self.samples is not None and not (isinstance(self.samples, int) and self.samples > 0):
            raise InputError(f"suite samples={self.samples!r} must be a positive integer")
        if self.limits not in ("sim", "real"):
            raise InputError(f"suite limits={self.limits!r} must be 'sim' or 'real'")
        if self.faults is not None:
            if not isinstance(self.faults, dict):
                raise InputError(f"suite faults={self.faults!r} must be a table of design.md section 8's keys")
            object.__setattr__(self, "faults", FaultConfig.from_mapping(self.faults).to_dict() or None)
        if self.controller_options is not None:
            options = self.controller_options
            if not (isinstance(options, dict) and all(isinstance(v, dict) for v in options.values())):
                raise InputError(f"suite controller_options={options!r} must map controller names to tables")
            strays = sorted(set(options) - set(self.controllers))
            if strays:
                raise InputError(f"suite controller_options name controllers the suite does not run: {strays}")
        v_max, timeout = self.scenario(self.objects[0]).limit_profile.v_max, self.protocol().timeout
        for goal in self.goals:
            check_goal_reach(goal, v_max, timeout)

    @property
    def seed_list(self) -> list[int]:
        return list(range(self.first_seed, self.first_seed + self.seeds))

    def scenario(self, obj: str) -> Scenario:
        """The world of this suite for one object (the seed is set per episode)."""
        obstacles = load_scene(self.scene).obstacles if self.scene is not None else ()
        return Scenario(obj=obj, limits=self.limits, obstacles=obstacles, faults=self.fault_config(), robot=self.robot)

    def fault_config(self) -> FaultConfig | None:
        """The episodes' faults: the ``faults`` table, with the mocap noise of ``pose_noise = true`` (a table's
        own ``pose_noise`` wins); None for a clean suite."""
        faults = FaultConfig.from_mapping(self.faults)
        if self.pose_noise and faults.pose_noise is None:
            faults = MOCAP_NOISE_FAULT.merged(faults)
        return faults if faults.active else None

    def protocol(self) -> EpisodeProtocol:
        """The episode protocol: design.md section 2 and the shared stop (unless ``stop = "own"``), with the scene's
        timeout in a scene."""
        timeout = {"timeout": load_scene(self.scene).timeout} if self.scene is not None else {}
        if self.stop == "own":
            return EpisodeProtocol(**timeout, **OWN_STOP)
        return EpisodeProtocol(**timeout, **arrival_stop(self.arrival_radius))

    def with_overrides(self, seeds: int | None = None, goals=None, controllers=None,
                       first_seed: int | None = None) -> SuiteConfig:
        """The suite with the CLI's ``--seeds``, ``--goals``, ``--controllers`` and ``--block`` (``first_seed``)
        applied."""
        changes: dict = {}
        if first_seed is not None:
            changes["first_seed"] = first_seed
        if seeds is not None:
            changes["seeds"] = seeds
        if goals is not None:
            changes["goals"] = tuple(goals)
        if controllers is not None:
            changes["controllers"] = tuple(controllers)
        return replace(self, **changes)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["goals"] = [list(g) for g in self.goals]
        d["objects"], d["controllers"] = list(self.objects), list(self.controllers)
        if d["arrival_radius"] == DEFAULT_ARRIVAL_RADIUS:  # suite files from before the setting have none
            del d["arrival_radius"]
        return d


POSE_YAWS: tuple[float, ...] = (-60.0, -30.0, 30.0, 60.0)
"""The goal headings of the ``poses`` suite [deg]."""

POSE_GOALS: tuple[tuple[float, float, float], ...] = tuple((x, y, yaw) for x, y in THESIS_GOALS for yaw in POSE_YAWS)
"""The ``poses`` suite's goals ``(x, y, yaw [deg])``: every thesis goal at every :data:`POSE_YAWS` heading."""

BUILTIN_SUITES: dict[str, SuiteConfig] = {
    "free": SuiteConfig(name="free"),
    "clutter-turn": SuiteConfig(name="clutter-turn", scene="clutter-turn", controllers=("mppi", "adaptive")),
    "clutter-detour": SuiteConfig(name="clutter-detour", scene="clutter-detour", controllers=("mppi", "adaptive")),
    "objects": SuiteConfig(name="objects", objects=("cylinder", "extra-box")),
    "real-profile": SuiteConfig(name="real-profile", limits="real", pose_noise=True),
    "thesis-detour": SuiteConfig(name="thesis-detour", scene="thesis-detour", controllers=("mppi", "adaptive")),
    "thesis-lab": SuiteConfig(name="thesis-lab", scene="thesis-lab", controllers=("mppi", "adaptive"),
                              pose_noise=True),
    "clutter-gap": SuiteConfig(name="clutter-gap", scene="clutter-gap", controllers=("mppi", "adaptive")),
    "poses": SuiteConfig(name="poses", goals=POSE_GOALS, controllers=("mppi",)),
}
"""``free``: Table 5.2; ``objects``: Tables B.2-B.3 (other objects, the MPPI with each object's default model,
the learned one); ``real-profile``: the real robot's limits of section 5.2.2 with motion-capture noise;
``thesis-detour``: Table 5.3's hard scene as the thesis describes it (cramped, a detour as long as its);
``thesis-lab``: Table 5.6's analogue (the 9.0 x 4.0 m lab with its obstacle, the real limits, motion-capture
noise); ``clutter-gap``: our harder two-box layout. ``clutter-turn`` and ``clutter-detour`` are our easier
scenes (``obstacles``, the development tables). ``poses``: the six thesis goals, each with the yaws of
:data:`POSE_YAWS` (success needs the heading within the protocol's 10 degrees); the MPPI only: the adaptive
controller and SAC push to points, so pose goals are not applicable to them (their tables say so)."""


def read_suite_file(path: str | Path) -> dict:
    """A suite TOML file's fields (``name`` defaults to the file's stem), unchecked.

    Raises:
        InputError: a missing or unreadable file, or invalid TOML.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"suite {str(path)!r} is neither a built-in suite ({', '.join(BUILTIN_SUITES)}) nor a file")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"suite file {path} is not valid TOML: {exc}") from None
    data.setdefault("name", path.stem)
    return data


def suite_from_fields(data: dict, where: str | Path) -> SuiteConfig:
    """A :class:`SuiteConfig` of a suite file's fields (``where`` names the file in errors).

    Raises:
        InputError: an unknown field or a bad value.
    """
    known = set(SuiteConfig.__dataclass_fields__)
    unknown = sorted(set(data) - known)
    if unknown:
        hint = " (a suite with several robots runs with mobipush bench)" if "robots" in unknown else ""
        raise InputError(f"suite file {where}: unknown field(s) {unknown}; known: {sorted(known)}{hint}")
    try:
        return SuiteConfig(**data)
    except TypeError as exc:
        raise InputError(f"suite file {where}: {exc}") from None


def load_suite(name_or_path: str | Path) -> SuiteConfig:
    """A built-in suite by name, or a suite TOML file (see the module docstring).

    Raises:
        InputError: an unknown name, a missing or unreadable file, an unknown field or a bad value.
    """
    if str(name_or_path) in BUILTIN_SUITES:
        return BUILTIN_SUITES[str(name_or_path)]
    return suite_from_fields(read_suite_file(name_or_path), name_or_path)
