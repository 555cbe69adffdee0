"""Figures of pushing episodes (Figure 5.3 style)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from mobipush.experiments.episode import EpisodeResult  # noqa: E402
from mobipush.figures import save_figure  # noqa: E402
from mobipush.world.objects import ObjectSpec  # noqa: E402
from mobipush.world.plot import plot_trajectory  # noqa: E402

_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink")


def plot_episodes(results: Sequence[EpisodeResult], spec: ObjectSpec, path: str | Path, title: str | None = None,
                  every: int = 15) -> Path:
    """All episodes on one set of axes: outlines over time, centre paths and goals."""
    fig, ax = plt.subplots(figsize=(9, 6))
    for i, r in enumerate(results):
        label = f"({r.goal[0]:g}, {r.goal[1]:g}): {r.stop_reason}, {r.accuracy:.2f} m, {r.time:.1f} s"
        plot_trajectory(ax, r.robot, r.object, spec, goal=r.goal, every=every, color=_COLOURS[i % len(_COLOURS)],
                        label=label)
    ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return save_figure(fig, path)
