"""The learning loop's curves: success, accuracy and 20-step model error against the data collected."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from mobipush.viz.style import COLOURS, new_figure, save_figure, styled


@styled
def plot_learning_rounds(runs: Mapping[str, Sequence], path: str | Path, title: str | None = None) -> Path:
    """Three panels against the samples collected so far, one line per run (keyed by a label, e.g. the
    object), each point a round (:class:`~mobipush.learning.RoundResult`): closed-loop success rate, mean
    accuracy of the successful pushes, and the 20-step position error on the held-out data."""
    fig, axes = new_figure(1, 3, figsize=(13, 3.8))
    panels = (("success", "closed-loop success rate"), ("accuracy", "accuracy [m] (successful pushes)"),
              ("position_error_mm", "20-step position error [mm]"))
    for i, (label, rounds) in enumerate(runs.items()):
        samples = np.array([r.samples for r in rounds], dtype=float)
        for ax, (field, _) in zip(axes, panels):
            values = np.array([getattr(r, field) for r in rounds], dtype=float)
            ax.plot(samples, values, "o-", color=COLOURS[i % len(COLOURS)], label=label)
            for r, x, y in zip(rounds, samples, values):
                ax.annotate(str(r.round), (x, y), textcoords="offset points", xytext=(3, 4), fontsize=7)
    for ax, (_, ylabel) in zip(axes, panels):
        ax.set_xlabel("samples collected (all rounds so far)")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[0].set_ylim(-0.05, 1.05)
    axes[0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)
