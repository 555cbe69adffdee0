"""The SAC learning curve: evaluation reward and success against training steps, one line per run."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from mobipush.viz.style import COLOURS, new_figure, save_figure, styled


@styled
def plot_learning_curves(curves: Mapping[str, Mapping[str, np.ndarray]], path: str | Path,
                         title: str | None = None) -> Path:
    """Mean evaluation reward (+-1 std over the evaluation's episodes) and success rate against environment
    steps, for each run's log as :func:`~mobipush.envs.sac_training.read_learning_curve` gives it (keyed by a
    label); saved to ``path``."""
    fig, (ax_r, ax_s) = new_figure(1, 2, figsize=(11, 4))
    for i, (label, log) in enumerate(curves.items()):
        colour = COLOURS[i % len(COLOURS)]
        steps = np.asarray(log["timesteps"], dtype=float)
        rewards = np.asarray(log["results"], dtype=float)
        mean, std = rewards.mean(axis=1), rewards.std(axis=1)
        ax_r.plot(steps, mean, color=colour, label=label)
        ax_r.fill_between(steps, mean - std, mean + std, color=colour, alpha=0.15, lw=0)
        if "successes" in log:
            ax_s.plot(steps, np.asarray(log["successes"], dtype=float).mean(axis=1), color=colour, label=label)
    ax_r.set_xlabel("environment steps")
    ax_r.set_ylabel("evaluation reward (eq 4.32-4.34)")
    ax_s.set_xlabel("environment steps")
    ax_s.set_ylabel("evaluation success rate")
    ax_s.set_ylim(-0.05, 1.05)
    for ax in (ax_r, ax_s):
        ax.grid(alpha=0.3)
        ax.ticklabel_format(axis="x", style="sci", scilimits=(3, 3))
    ax_r.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)
