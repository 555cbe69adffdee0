"""Filming episodes: keep the controller's plans during a push, then render and encode the record
(:mod:`mobipush.viz.video`)."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mobipush.core.episode import EpisodeResult
from mobipush.core.protocols import Controller
from mobipush.core.state import CONTROL_PERIOD, PushState
from mobipush.viz.video import EpisodeFilm, VideoConfig, VideoWriter, episode_shots, framing
from mobipush.world import Scenario


@dataclass
class PlanLog:
    """An episode observer that keeps the controller's planned object path ``(H, 2)`` at every period (None
    for a controller without ``planned_path``)."""

    controller: Controller
    plans: list[np.ndarray | None] = field(default_factory=list)

    def __call__(self, _state: PushState, _command: np.ndarray, _next_state: PushState) -> None:
        planned = getattr(self.controller, "planned_path", None)
        plan = planned() if planned is not None else None
        self.plans.append(None if plan is None else np.asarray(plan)[:, 2:4].copy())


@dataclass(frozen=True)
class Clip:
    """One filmed episode: its record, the plans kept while it ran and an optional corridor guide ``(N, 2)``."""

    result: EpisodeResult
    plans: Sequence[np.ndarray | None] = ()
    guide: np.ndarray | None = None


def clip_frames(clip: Clip, scenario: Scenario, config: VideoConfig) -> Iterator[np.ndarray]:
    """The frames of one clip, the top view framed on the whole push."""
    r = clip.result
    points = np.vstack([r.robot[:, 0:2], r.object[:, 0:2], np.asarray(r.goal, dtype=float)[None]])
    center, extent = framing(points, aspect=config.width / config.height)
    with EpisodeFilm(scenario, config, center=center, extent=extent) as film:
        yield from film.frames(episode_shots(r.robot, r.object, r.goal, CONTROL_PERIOD, clip.plans, clip.guide))


def save_video(clips: Sequence[Clip], scenario: Scenario, paths: str | Path | Sequence[str | Path],
               config: VideoConfig | None = None) -> int:
    """Film the clips one after another into each of ``paths`` (.mp4 or .gif; rendered once for all of them);
    returns the number of frames."""
    config = config or VideoConfig()
    paths = [paths] if isinstance(paths, str | Path) else list(paths)
    with ExitStack() as stack:
        writers = [stack.enter_context(VideoWriter(p, config.fps)) for p in paths]
        for clip in clips:
            for frame in clip_frames(clip, scenario, config):
                for writer in writers:
                    writer.append(frame)
    return writers[0].frames if writers else 0
