"""Controllers by name: one registry for the CLI, the suites and data collection.

A name maps to a :class:`ControllerEntry`: a factory that builds the controller for a
:class:`ControllerRequest`, and the settings that decide its behaviour (recorded in every episode so that
a resumed suite can tell episodes of other settings). Adding a controller is one registration::

    registry = default_registry()
    registry.register(ControllerEntry("mine", build=lambda req: Mine(req.limits), settings=lambda req: {}))

Third-party packages register theirs through the ``mobipush.controllers`` entry-point group: the entry
point names a :class:`ControllerEntry` (or a zero-argument callable returning one), and
:func:`default_registry` picks it up.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from importlib.metadata import entry_points
from pathlib import Path

import numpy as np

from mobipush.control.adaptive import AdaptiveConfig, AdaptivePushing, VonMisesPrior
from mobipush.control.context_mppi import ContextAdaptingMPPI
from mobipush.control.corridor_cost import ROBOT_FOOTPRINT, CorridorWeights
from mobipush.control.corridor_planner import FOLLOWER_LOOKAHEAD, CorridorFollower, CorridorPlanner
from mobipush.control.critics import critic_overrides
from mobipush.control.mppi import MPPIConfig
from mobipush.control.navigation import NAVIGATION_MPPI, NavigationController
from mobipush.control.push_cost import PushCostWeights
from mobipush.control.pushing import PushingConfig, PushingMPPI, tuned_engine
from mobipush.control.random_walk import SmoothRandomController
from mobipush.control.sac import POLICY_FILE, SACPushing
from mobipush.core.assets import DEFAULT_POLICY, asset_path
from mobipush.core.io import folder_digest
from mobipush.core.protocols import Controller, ReportsSettings
from mobipush.errors import InputError
from mobipush.models.context import ContextEstimator, candidate_contexts, condition, is_contextual, object_context
from mobipush.models.ensemble import GaussianEnsemble, sub_ensemble
from mobipush.models.resolve import load_model, model_folder
from mobipush.planning.corridor import scene_costmap
from mobipush.spec.objects import parse_object_spec
from mobipush.spec.robot import LimitProfile, RobotGeometry
from mobipush.spec.robots import HUSKY, RobotSpec, parse_robot_spec
from mobipush.spec.scenes import load_scene

ENTRY_POINT_GROUP = "mobipush.controllers"


class ControllerError(InputError):
    """An unknown controller name, or a registration that does not fit."""


@dataclass(frozen=True)
class ControllerRequest:
    """What a controller is built for; each factory reads the fields it needs.

    Args:
        limits: limit profile name (``sim`` or ``real``): that profile of the robot.
        obj: the object spec being pushed.
        robot: the robot spec (:mod:`mobipush.spec.robots`; ``husky``, the default, has the shipped profiles).
        seed: seed of the controller's own randomness (MPPI sampling); ``reset(seed)`` reseeds it.
        device: torch device.
        model: dynamics model (mppi): a checkpoint folder, a shipped model's name, or a recipe
            (:func:`~mobipush.models.resolve.model_folder`: ``default``, the object's learned model, else its
            navigation-data model, else the box model; ``navigation``, the latter two; under the ``real``
            limits either recipe first takes the model trained on that profile's data, ``box-real``).
        samples: MPPI samples K (None: the tuned default).
        policy: SAC policy folder or ``default`` (the shipped one).
        scene: a shipped scene or scene file: the controller then plans around its obstacles (mppi: the
            corridor cost of eq 4.16-4.18; adaptive: an intermediate target along the corridor).
        options: controller-specific extras (for third-party controllers).
        arrival_radius: the episode's arrival radius [m] where it differs from the protocol's default 0.09 (mppi:
            where it stops pushing, unless ``options`` set its own); None: the default.
    """

    limits: str = "sim"
    obj: str = "box"
    robot: str = "husky"
    seed: int = 0
    device: str = "cpu"
    model: str = "default"
    samples: int | None = None
    policy: str = "default"
    scene: str | None = None
    options: dict = field(default_factory=dict)
    arrival_radius: float | None = None


@dataclass(frozen=True)
class ControllerEntry:
    """One registered controller.

    Args:
        name: what ``--controller`` and suites call it.
        build: ``build(request) -> Controller``.
        settings: ``settings(request) -> dict``: what only the request knows about how it behaves (which model
            file, its digest), merged over the built controller's own ``settings()`` (a
            :class:`~mobipush.core.protocols.ReportsSettings`); JSON-able, per-episode seeds and the device left
            out. None: the controller's own alone.
        description: one line for help texts.
        pushes: it pushes the object to the goal (``push``, suites); False for collection-only policies.
        takes_heading: it plans for a pose goal's heading (``x, y, yaw``); suites with pose goals refuse the
            others (their tables mark them not applicable), as :func:`~mobipush.core.episode.check_heading_support`
            refuses the built controller.
    """

    name: str
    build: Callable[[ControllerRequest], Controller]
    settings: Callable[[ControllerRequest], dict] | None = None
    description: str = ""
    pushes: bool = True
    takes_heading: bool = False


class ControllerRegistry:
    """Names to :class:`ControllerEntry`; see the module docstring."""

    def __init__(self, entries: list[ControllerEntry] | None = None):
        self._entries: dict[str, ControllerEntry] = {}
        for entry in entries or []:
            self.register(entry)

    def register(self, entry: ControllerEntry, replace: bool = False) -> None:
        """Add ``entry``; an existing name is refused unless ``replace``."""
        if not isinstance(entry, ControllerEntry):
            raise ControllerError(f"a controller registration must be a ControllerEntry, got {type(entry).__name__}")
        if not entry.name or any(c in entry.name for c in " ,:"):
            raise ControllerError(f"controller name {entry.name!r} must be non-empty, without spaces, ',' or ':'")
        if entry.name in self._entries and not replace:
            raise ControllerError(f"controller {entry.name!r} is already registered")
        self._entries[entry.name] = entry

    def names(self, pushing: bool | None = None) -> tuple[str, ...]:
        """Registered names (only pushing controllers with ``pushing=True``), in registration order."""
        return tuple(n for n, e in self._entries.items() if pushing is None or e.pushes == pushing)

    def __contains__(self, name: str) -> bool:
        return name in self._entries

    def entry(self, name: str) -> ControllerEntry:
        try:
            return self._entries[name]
        except KeyError:
            raise ControllerError(f"unknown controller {name!r}; available: {', '.join(self._entries)}") from None

    def build(self, name: str, request: ControllerRequest | None = None) -> Controller:
        """A fresh controller ``name`` for ``request``."""
        return self.entry(name).build(request or ControllerRequest())

    def settings(self, name: str, request: ControllerRequest | None = None, controller: Controller | None = None
                 ) -> dict:
        """The recorded settings of ``name`` for ``request``, as plain JSON: the controller's own (``controller``,
        else one built for the request) with the entry's request facts merged in."""
        request = request or ControllerRequest()
        entry = self.entry(name)
        controller = controller if controller is not None else entry.build(request)
        own = controller.settings() if isinstance(controller, ReportsSettings) else {}
        facts = entry.settings(request) if entry.settings is not None else {}
        return json.loads(json.dumps(merged(own, facts)))

    def load_entry_points(self, group: str = ENTRY_POINT_GROUP) -> None:
        """Register every controller that installed packages declare in the entry-point ``group``."""
        for point in entry_points(group=group):
            target = point.load()
            entry = target if isinstance(target, ControllerEntry) else target() if callable(target) else target
            if not isinstance(entry, ControllerEntry):
                raise ControllerError(f"entry point {point.name!r} ({point.value}) in {group} gives "
                                      f"{type(entry).__name__}, not a ControllerEntry")
            self.register(entry)


# ----------------------------------------------------------------------------- the built-in controllers
TABLE_OPTIONS = ("critics", "mppi", "corridor", "planner")
"""Option tables of the MPPI beyond PushingConfig's fields and ``weights``: ``critics`` (cost terms by name,
:func:`~mobipush.control.critics.critic_overrides`), ``mppi`` (MPPIConfig fields over the tuned ones, and
``scale_to_limits``: false keeps them on a slower profile, :func:`~mobipush.control.pushing.scaled_to_limits`), and
with a scene ``corridor`` (CorridorWeights fields) and ``planner`` (CorridorPlanner's replanning and route
arguments). The adaptive controller takes AdaptiveConfig fields, ``lookahead`` (its corridor follower's) and
``planner``."""
MPPI_MODEL_OPTIONS = ("members", "context", "prior_mass", "prior_friction")
"""mppi options that change the model rather than the controller: ``members``, the first M members of the
ensemble (:func:`~mobipush.models.ensemble.sub_ensemble`; the ensemble-size ablation); ``context``, for a
contextual model (:mod:`mobipush.models.context`): ``known`` (the default: conditioned on the pushed object's
spec) or ``infer`` (the shape from the spec, the mass and friction inferred during the push:
:class:`~mobipush.control.context_mppi.ContextAdaptingMPPI`), starting from ``prior_mass`` [kg] and
``prior_friction`` (default :data:`PRIOR_MASS`, :data:`PRIOR_FRICTION`: the thesis box's; the controller is
not told the object's own)."""
PRIOR_MASS, PRIOR_FRICTION = 4.0, 0.3
CONTEXT_MODES = ("known", "infer")


def robot_limits(request: ControllerRequest) -> str | LimitProfile:
    """The request's limit profile: its name for the Husky (whose profiles are the shipped ones: records keep
    naming them), else that profile of the request's robot."""
    spec = parse_robot_spec(request.robot)
    return request.limits if spec == HUSKY else spec.limits(request.limits)


def _husky_only(request: ControllerRequest, what: str) -> None:
    """Refuse a controller whose shipped artefact knows only the Husky."""
    if parse_robot_spec(request.robot) != HUSKY:
        raise ControllerError(f"{what} was trained for the husky, not for robot {request.robot!r}")


def _check_model_robot(model, request: ControllerRequest) -> None:
    """A model learned with one robot's bumper is refused for another (checkpoints without a robot: the Husky's)."""
    recorded = getattr(model, "metadata", {}).get("robot") or {}
    trained = RobotGeometry.from_record(recorded)
    wanted = parse_robot_spec(request.robot).geometry
    if replace(trained, name="") != replace(wanted, name=""):
        raise ControllerError(f"model {request.model!r} was trained with robot {trained.name!r}; robot "
                              f"{request.robot!r} needs a model trained with it (mobipush learn --robot "
                              f"{request.robot} --obj {request.obj} --out DIR, then --model DIR/model)")


def off_bumper_half_width(geometry: RobotGeometry) -> float:
    """Eq 4.13's half width for a robot other than the thesis's: half the robot's width for a round bumper, which
    spans it (the Husky's 0.335 m), half the plate's for a flat one, beyond which the object's centre is off the
    plate. On tuning seeds 1000-1001 (six goals, the Jackal's round-1 learned model) the plate's half width kept
    10 of 12 pushes against 9 of 12 with the robot's: a small sample; chosen for the geometry's sake."""
    return 0.5 * (geometry.plate_width if geometry.bumper == "flat" else geometry.width)


FLAT_PLATE_WEIGHTS: dict[str, float] = {"c6_off_bumper": 0.0, "c_lead": 20.0, "lead": 1.5}
"""The free-space cost of a robot with a flat plate, over the tuned weights (an explicit weight wins): the plate's
lead (:class:`~mobipush.control.critics.PlateLead`) in place of eq 4.13's off-bumper step. A plate turns a box by
pushing it beyond its end on the side of the turn (the box then pivots about the plate's corner, as the adaptive
controller of Krivic et al. does it); C6 forbade exactly that and the lead asks for it, up to 1.5 half widths out.
Tuning seeds only (``mobipush tune-controller --robot ROBOT``, each robot's shipped model; results/robots/tuning/):
on 3000-3005 x the six goals the lead (at 1.2) took the Jackal from 29 / 36 pushes to 36 / 36 and the flat Husky
from 31 / 36 to 36 / 36; on 3000-3099 the flat Husky's near goal (2, 1) went from 0.80 at 1.2 to 1.00 at 1.5 (a
weaker lead, by a longer fade or a wider turn angle, did worse: 0.69, 0.66), and at 1.5 its other five goals
reached 500 / 500. Between obstacles the corridor's cost stays as it was (the lead reads the straight angle to the
goal, not the corridor's)."""


def robot_cost_weights(robot: RobotSpec, between_obstacles: bool) -> dict[str, float]:
    """The PushCostWeights fields a robot other than the thesis's Husky changes (explicit weights win over them):
    eq 4.13's half width (:func:`off_bumper_half_width`) and, for a flat plate in free space,
    :data:`FLAT_PLATE_WEIGHTS`; none for the Husky."""
    if robot == HUSKY:
        return {}
    flat = FLAT_PLATE_WEIGHTS if robot.geometry.bumper == "flat" and not between_obstacles else {}
    return {"bumper_half_width": off_bumper_half_width(robot.geometry), **flat}


def _pushing_configs(request: ControllerRequest) -> tuple[MPPIConfig, PushingConfig]:
    """The MPPI and pushing configs of a request; its ``options`` may hold PushingConfig fields, ``weights`` (a
    table of PushCostWeights fields over the tuned ones) and :data:`MPPI_MODEL_OPTIONS`."""
    overrides = {**_table_option(request, "mppi"), "seed": request.seed, "device": request.device}
    scale = overrides.pop("scale_to_limits", True)
    if not isinstance(scale, bool):
        raise ControllerError(f"mppi option mppi.scale_to_limits={scale!r} must be true or false")
    if request.samples is not None:
        overrides["samples"] = request.samples
    known = ({f.name for f in fields(PushingConfig)} - {"limits"}) | set(MPPI_MODEL_OPTIONS) | set(TABLE_OPTIONS)
    unknown = sorted(set(request.options) - known)
    if unknown:
        raise ControllerError(f"mppi options {unknown} unknown; known: {', '.join(sorted(known))}")
    options = {k: v for k, v in request.options.items() if k not in MPPI_MODEL_OPTIONS}
    if request.arrival_radius is not None:
        options.setdefault("arrival_radius", request.arrival_radius)
    if "heading" not in options and parse_object_spec(request.obj).kind == "cylinder":
        options["heading"] = "line"  # a cylinder's own angle is how far it rolled
    weights = options.pop("weights", {})
    if not isinstance(weights, dict):
        raise ControllerError(f"mppi option weights={weights!r} must be a table of PushCostWeights fields")
    named, _, disabled = _critic_options(request)
    for table in TABLE_OPTIONS:
        options.pop(table, None)
    weights = {**weights, **named}
    if disabled:
        weights["disabled"] = tuple(dict.fromkeys([*weights.get("disabled", ()), *disabled]))
    robot = parse_robot_spec(request.robot)
    weights = {**robot_cost_weights(robot, between_obstacles=request.scene is not None), **weights}
    try:
        options["weights"] = PushCostWeights(**weights)
    except TypeError as err:
        raise ControllerError(f"mppi option weights: {err}") from None
    try:
        engine, pushing = MPPIConfig(**overrides), PushingConfig(limits=robot_limits(request), **options)
    except TypeError as err:
        raise ControllerError(f"mppi option mppi: {err}") from None
    # carried to a slower profile (the real one): same reach, fewer saturated samples; and at least 3 s ahead
    engine = tuned_engine(pushing.limit_profile, robot.limits("sim"), engine, keep=set(overrides), carry=scale)
    return engine, pushing


def _table_option(request: ControllerRequest, name: str) -> dict:
    """The option table ``name`` of the request ({} when it has none)."""
    table = request.options.get(name, {})
    if not isinstance(table, dict):
        raise ControllerError(f"controller option {name}={table!r} must be a table")
    return table


def _critic_options(request: ControllerRequest) -> tuple[dict, dict, tuple[str, ...]]:
    """The ``critics`` option (a table of critics by name: ``{"variance": {"weight": 0}}``, ``{"overshoot":
    {"enabled": false}}``) as :func:`~mobipush.control.critics.critic_overrides` reads it."""
    critics = request.options.get("critics", {})
    if not isinstance(critics, dict):
        raise ControllerError(f"mppi option critics={critics!r} must be a table of critics by name")
    try:
        return critic_overrides(critics, between_obstacles=request.scene is not None)
    except InputError as err:
        raise ControllerError(f"mppi option critics: {err}") from None


def _corridor_weights(request: ControllerRequest) -> CorridorWeights:
    """The corridor's weights with the ``critics`` option's corridor weights over the tuned ones."""
    _, corridor, _ = _critic_options(request)
    try:
        return CorridorWeights(**{**_table_option(request, "corridor"), **corridor})
    except TypeError as err:
        raise ControllerError(f"mppi option corridor: {err}") from None


def _mppi_model(request: ControllerRequest):
    """The request's dynamics model (with ``members``, its first members only)."""
    model = load_model(request.model, request.device, obj=request.obj, robot=request.robot, limits=request.limits)
    _check_model_robot(model, request)
    members = request.options.get("members")
    if members is None:
        return model
    if not isinstance(model, GaussianEnsemble):
        raise ControllerError(f"mppi option members={members!r} needs an ensemble model; {request.model} is not one")
    return sub_ensemble(model, members)


def _planner(request: ControllerRequest, pushing: PushingConfig | None = None) -> CorridorPlanner | None:
    """The corridor planner of the request's scene, on its known obstacles (None in free space); the ``planner``
    option's arguments over its defaults."""
    if request.scene is None:
        return None
    scene = load_scene(request.scene)
    robot = parse_robot_spec(request.robot)
    footprint = ROBOT_FOOTPRINT if robot == HUSKY else robot.geometry.footprint_points()
    weights = _corridor_weights(request) if pushing is not None else CorridorWeights()
    try:
        return CorridorPlanner(scene_costmap(scene), pushing.weights if pushing else None, weights,
                               device=request.device, footprint=footprint, **_table_option(request, "planner"))
    except TypeError as err:
        raise ControllerError(f"option planner: {err}") from None


def _build_mppi(request: ControllerRequest) -> PushingMPPI | ContextAdaptingMPPI:
    mppi, pushing = _pushing_configs(request)
    model = _mppi_model(request)
    mode = request.options.get("context")
    if mode is not None and mode not in CONTEXT_MODES:
        raise ControllerError(f"mppi option context={mode!r}: choose one of {', '.join(CONTEXT_MODES)}")
    if not is_contextual(model):
        if mode is not None:
            raise ControllerError(f"mppi option context={mode!r} needs a contextual model; {request.model} is not one")
        return PushingMPPI(model, mppi, pushing, planner=_planner(request, pushing))
    priors = {k: request.options[k] for k in ("prior_mass", "prior_friction") if k in request.options}
    if priors and mode != "infer":
        raise ControllerError(f"mppi options {sorted(priors)} apply only with context='infer'")
    context = object_context(request.obj)
    if mode != "infer":
        return PushingMPPI(condition(model, context), mppi, pushing, planner=_planner(request, pushing))
    prior = context.copy()
    prior[3:] = priors.get("prior_mass", PRIOR_MASS), priors.get("prior_friction", PRIOR_FRICTION)
    if not (np.isfinite(prior[3:]).all() and prior[3] > 0 and prior[4] > 0):
        raise ControllerError(f"mppi prior_mass / prior_friction must be positive, got {prior[3:].tolist()}")
    controller = PushingMPPI(condition(model, prior), mppi, pushing, planner=_planner(request, pushing))
    estimator = ContextEstimator(model, candidate_contexts(request.obj), prior=prior)
    return ContextAdaptingMPPI(controller, model, estimator, prior)


def merged(base: dict, extra: dict) -> dict:
    """``base`` with ``extra`` over it, tables merged key by key."""
    out = dict(base)
    for key, value in extra.items():
        out[key] = merged(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def _scene_fact(request: ControllerRequest) -> dict:
    return {"corridor": {"scene": request.scene}} if request.scene is not None else {}


def _mppi_facts(request: ControllerRequest) -> dict:
    """The MPPI's settings that the request alone knows: the model (and its files' digest), its model options,
    the scene."""
    facts = {"model": request.model,
             "model_sha256": _model_digest(request.model, request.obj, request.robot, request.limits)}
    for option in MPPI_MODEL_OPTIONS:
        if option in request.options:
            facts[option] = request.options[option]
    return facts | _scene_fact(request)


def _model_digest(model: str, obj: str | None = None, robot: str = "husky", limits: str = "sim") -> str | None:
    """SHA-256 of a dynamics checkpoint's files (a spec as :func:`~mobipush.models.resolve.model_folder` reads
    it, recipes per object, robot and limit profile); None for no such folder."""
    try:
        folder = model_folder(model, obj, robot, limits)
    except InputError:
        return None
    return folder_digest(folder) if folder.is_dir() else None


CORRIDOR_PUSH_SPEED = 0.4
"""The adaptive controller's push speed between obstacles [m/s] (free space: 0.449; 0.5 when this was tuned):
tuned with the follower's lookahead on seeds 20000-20011 of both clutter scenes, then, with the heading-aware
corridor, on seeds 20016-20047 (docs/tutorials/obstacles.md): 0.3 m/s kept more boxes in the detour (29 / 32
against 24 / 32) but took 45 s in clutter-turn, 10 s more than the thesis's Krivic row; at 0.4 m/s both scenes
are at least as good as that row on the tuning seeds; at 0.5 m/s it cannot turn the box inside the detour's
corridor (22 / 32)."""


def _build_adaptive(request: ControllerRequest):
    controller = AdaptivePushing(_adaptive_config(request))
    planner = _planner(request)
    lookahead = request.options.get("lookahead", FOLLOWER_LOOKAHEAD)
    return controller if planner is None else CorridorFollower(controller, planner, lookahead)


def _adaptive_config(request: ControllerRequest) -> AdaptiveConfig:
    direction = "line" if parse_object_spec(request.obj).kind == "cylinder" else "face"
    defaults = {"push_direction": direction} | ({} if request.scene is None else {"push_speed": CORRIDOR_PUSH_SPEED})
    options = {k: v for k, v in request.options.items() if k not in ("lookahead", "planner")}
    known = {f.name for f in fields(AdaptiveConfig)} - {"limits"}
    unknown = sorted(set(options) - known)
    if unknown:
        raise ControllerError(f"adaptive options {unknown} unknown; known: {', '.join(sorted(known))}, lookahead, "
                              "planner")
    if isinstance(options.get("prior"), dict):
        options["prior"] = VonMisesPrior(**options["prior"])
    return AdaptiveConfig(limits=robot_limits(request), **(defaults | options))


def policy_dir(policy: str) -> Path:
    """The SAC policy folder of ``--policy`` (``default``: the shipped one)."""
    return asset_path(DEFAULT_POLICY) if policy == "default" else Path(policy)


def _build_sac(request: ControllerRequest) -> SACPushing:
    if request.policy == "default":
        _husky_only(request, "the shipped SAC policy")
    return SACPushing(policy_dir(request.policy), limits=robot_limits(request), device=request.device)


def _sac_facts(request: ControllerRequest) -> dict:
    """The policy the request names and its file's digest."""
    file = policy_dir(request.policy) / POLICY_FILE
    digest = hashlib.sha256(file.read_bytes()).hexdigest() if file.is_file() else None
    return {"sac": {"policy": request.policy, "sha256": digest}}


BUILTIN_CONTROLLERS = (
    ControllerEntry("mppi", _build_mppi, _mppi_facts, "learning-based MPPI with the ensemble (section 4.1)",
                    takes_heading=True),
    ControllerEntry("adaptive", _build_adaptive, _scene_fact, "adaptive pushing of Krivic et al. (4.2.1)"),
    ControllerEntry("sac", _build_sac, _sac_facts, "the SAC policy (section 4.2.2)"),
    ControllerEntry("navigation", lambda r: NavigationController(robot_limits(r), NAVIGATION_MPPI),
                    description="MPPI drives the robot to the goal (data collection, section 3.3.1)", pushes=False),
    ControllerEntry("random", lambda r: SmoothRandomController(robot_limits(r), seed=r.seed),
                    description="smooth random commands (data collection)", pushes=False),
)


def default_registry(plugins: bool = True) -> ControllerRegistry:
    """A registry of the built-in controllers and, with ``plugins``, those of installed packages."""
    registry = ControllerRegistry(list(BUILTIN_CONTROLLERS))
    if plugins:
        registry.load_entry_points()
    return registry


def make_controller(name: str, request: ControllerRequest | None = None, **fields) -> Controller:
    """``default_registry().build(name, ControllerRequest(**fields))``."""
    return default_registry().build(name, request or ControllerRequest(**fields))


def controller_settings(name: str, request: ControllerRequest | None = None, **fields) -> dict:
    """``default_registry().settings(name, ControllerRequest(**fields))``."""
    return default_registry().settings(name, request or ControllerRequest(**fields))
