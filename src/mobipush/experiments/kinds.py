"""Every experiment is one kind of thing: an :class:`Experiment` has a name, member suites with their folders, the
command line's overrides, and one way to run and one to report it, whatever it is made of: a suite
(:class:`~mobipush.experiments.suites.SuiteConfig`), a suite group (scenes), a fault sweep, an ablation study or a
robot group. :data:`BUILTIN_EXPERIMENTS` names the built-in ones; :func:`load_experiment` reads a name or a suite
file. ``mobipush bench`` knows only this module.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from mobipush.errors import InputError
from mobipush.experiments.ablations import BUILTIN_STUDIES, AblationStudy, report_study, run_study
from mobipush.experiments.fault_sweeps import BUILTIN_SWEEPS, FaultSweep, report_sweep, run_sweep
from mobipush.experiments.groups import BUILTIN_GROUPS, SuiteGroup, report_group, run_group
from mobipush.experiments.robots import RobotGroup, load_suite_or_robots, report_robot_group
from mobipush.experiments.runner import report_suite, run_suite
from mobipush.experiments.suites import BUILTIN_SUITES, SuiteConfig
from mobipush.spec.robots import parse_robot_spec

Config = SuiteConfig | SuiteGroup | FaultSweep | AblationStudy | RobotGroup
"""What an experiment is made of."""


@dataclass(frozen=True)
class Kind:
    """How one kind of experiment runs and reports (``run(config, out, workers=, progress=, **options)``,
    ``report(config, out, figures=)``) and whether its members live in folders of their own."""

    name: str
    run: Callable[..., list[dict]]
    report: Callable[..., dict]
    nested: bool


KINDS: dict[type, Kind] = {
    SuiteConfig: Kind("suite", run_suite, report_suite, nested=False),
    SuiteGroup: Kind("suite group", run_group, report_group, nested=True),
    FaultSweep: Kind("fault sweep", run_sweep, report_sweep, nested=True),
    AblationStudy: Kind("ablation study", run_study, report_study, nested=True),
    RobotGroup: Kind("robot group", run_group, report_robot_group, nested=True),
}
"""Each kind of experiment by the type of its config."""


@dataclass(frozen=True)
class Experiment:
    """One experiment, whatever its kind."""

    config: Config

    def __post_init__(self) -> None:
        if type(self.config) not in KINDS:
            raise TypeError(f"no experiment kind for {type(self.config).__name__}")

    @property
    def kind(self) -> Kind:
        return KINDS[type(self.config)]

    @property
    def name(self) -> str:
        return self.config.name

    @property
    def members(self) -> tuple[SuiteConfig, ...]:
        """The suites it runs (a suite is its own one member)."""
        return self.config.members if self.kind.nested else (self.config,)

    def folders(self, out: Path) -> list[tuple[SuiteConfig, Path]]:
        """Each member suite and the folder its records go to under ``out``."""
        out = Path(out)
        return [(m, out / m.name) for m in self.members] if self.kind.nested else [(self.config, out)]

    def with_overrides(self, seeds: int | None = None, goals=None, controllers=None,
                       first_seed: int | None = None) -> Experiment:
        """The command line's ``--seeds``, ``--goals``, ``--controllers`` and ``--block`` (its first seed; a kind
        refuses what does not apply)."""
        return Experiment(self.config.with_overrides(seeds=seeds, goals=goals, controllers=controllers,
                                                      first_seed=first_seed))

    def with_robot(self, robot: str) -> Experiment:
        """Every member with ``robot`` (``--robot``); refused where the experiment names its robots itself or varies
        something else per member (sweeps, studies)."""
        parse_robot_spec(robot)
        if isinstance(self.config, SuiteConfig):
            return Experiment(replace(self.config, robot=robot))
        if isinstance(self.config, SuiteGroup):
            return Experiment(replace(self.config, members=tuple(replace(m, robot=robot) for m in self.config.members)))
        raise InputError(f"--robot applies to a suite or a suite group; {self.name!r} is a {self.kind.name}, which "
                         "names its robots or varies its members itself")

    def with_arrival_radius(self, radius: float) -> Experiment:
        """Every member with the shared stop's ``arrival_radius`` (``--arrival-radius``); refused where the experiment
        varies its members itself (sweeps, studies)."""
        if isinstance(self.config, SuiteConfig):
            return Experiment(replace(self.config, arrival_radius=radius))
        if isinstance(self.config, SuiteGroup):
            return Experiment(replace(self.config, members=tuple(replace(m, arrival_radius=radius)
                                                                 for m in self.config.members)))
        raise InputError(f"--arrival-radius applies to a suite or a suite group; {self.name!r} is a "
                         f"{self.kind.name}, which varies its members itself")

    def run(self, out: str | Path, workers: int = 1, progress: Callable[[int, int, str], None] | None = None,
            **options) -> list[dict]:
        """Run what ``out`` does not hold yet (resumably); ``options``: the runner's batch, precision, backend,
        address and device."""
        return self.kind.run(self.config, out, workers=workers, progress=progress, **options)

    def report(self, out: str | Path, figures: bool = True) -> dict:
        """Write its summaries (and figures) from the records in ``out``; the summary as a dict."""
        return self.kind.report(self.config, out, figures=figures)


def _builtin() -> dict[str, Config]:
    named: dict[str, Config] = {}
    for table in (BUILTIN_SUITES, BUILTIN_GROUPS, BUILTIN_SWEEPS, BUILTIN_STUDIES):
        clash = sorted(set(named) & set(table))
        if clash:
            raise RuntimeError(f"built-in experiments share the names {clash}")
        named.update(table)
    return named


BUILTIN_EXPERIMENTS: dict[str, Config] = _builtin()
"""Every built-in experiment by name: the suites, suite groups, fault sweeps and ablation studies."""


def load_experiment(name_or_path: str | Path) -> Experiment:
    """A built-in experiment by name, or a suite file (``robots = [...]`` in it: a robot group).

    Raises:
        InputError: an unknown name, or a suite file that is missing, unreadable or wrong (it says what).
    """
    if str(name_or_path) in BUILTIN_EXPERIMENTS:
        return Experiment(BUILTIN_EXPERIMENTS[str(name_or_path)])
    try:
        return Experiment(load_suite_or_robots(name_or_path))
    except InputError as err:
        if not Path(name_or_path).exists():
            raise InputError(f"experiment {str(name_or_path)!r} is neither a built-in one "
                             f"({', '.join(BUILTIN_EXPERIMENTS)}) nor a suite file") from None
        raise err
