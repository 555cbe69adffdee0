"""Experiments: the episode protocol, suites, reports."""

from mobipush.experiments.episode import EpisodeProtocol, EpisodeResult, path_length, pushing_time, run_episode

__all__ = ["EpisodeProtocol", "EpisodeResult", "path_length", "pushing_time", "run_episode"]
