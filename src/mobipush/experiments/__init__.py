"""Experiments: the episode protocol, suites, the parallel resumable runner, reports and figures."""

from mobipush.core.episode import EpisodeProtocol, EpisodeResult, path_length, pushing_time
from mobipush.experiments.ablations import BUILTIN_STUDIES, AblationStudy, report_study, run_study
from mobipush.experiments.episode import run_episode
from mobipush.experiments.execution import EpisodeSpec, episode_specs
from mobipush.experiments.fault_sweeps import BUILTIN_SWEEPS, FaultSweep, report_sweep, run_sweep
from mobipush.experiments.groups import BUILTIN_GROUPS, SuiteGroup, report_group, run_group
from mobipush.experiments.kinds import BUILTIN_EXPERIMENTS, Experiment, load_experiment
from mobipush.experiments.runner import load_records, report_suite, run_suite
from mobipush.experiments.suites import BUILTIN_SUITES, SuiteConfig, load_suite

__all__ = [
    "AblationStudy", "BUILTIN_EXPERIMENTS", "BUILTIN_GROUPS", "BUILTIN_STUDIES", "BUILTIN_SUITES", "BUILTIN_SWEEPS",
    "EpisodeProtocol", "EpisodeResult", "EpisodeSpec", "Experiment", "FaultSweep", "SuiteConfig", "SuiteGroup",
    "episode_specs", "load_records", "load_experiment", "load_suite", "path_length", "pushing_time", "report_group",
    "report_study", "report_suite", "report_sweep", "run_episode", "run_group", "run_study", "run_suite",
    "run_sweep",
]
