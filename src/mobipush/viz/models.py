"""Figures of model accuracy (Figure 5.1 / A.1): mean +- std error per prediction step."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mobipush.models.evaluation import Evaluation
from mobipush.viz.style import COLOURS, integer_steps, new_figure, save_figure, styled


@styled
def plot_errors(results: Sequence[Evaluation], path: str | Path, title: str | None = None) -> Path:
    """Position and angle error against the prediction step for one or more models, saved to ``path``: the mean
    over the test windows as a line, +-1 standard deviation across windows as a shaded band."""
    from matplotlib.patches import Patch

    fig, (ax_p, ax_a) = new_figure(1, 2, figsize=(11, 4))
    for i, r in enumerate(results):
        steps = np.arange(1, r.horizon + 1)
        colour = COLOURS[i % len(COLOURS)]
        for ax, mean, std in ((ax_p, r.position_error_mm, r.position_error_std_mm),
                              (ax_a, r.angle_error_deg, r.angle_error_std_deg)):
            mean, std = np.asarray(mean), np.asarray(std)
            ax.plot(steps, mean, marker="o", ms=3, color=colour, label=f"{r.model}: mean")
            ax.fill_between(steps, np.maximum(mean - std, 0), mean + std, color=colour, alpha=0.15)
    band = Patch(color="0.5", alpha=0.25, label="+-1 std across test windows")
    ax_p.set_ylabel("position error [mm]")
    ax_a.set_ylabel("angle error [deg]")
    for ax in (ax_p, ax_a):
        ax.set_xlabel("prediction step (1 step = 0.1 s)")
        integer_steps(ax)
        handles, _ = ax.get_legend_handles_labels()
        ax.legend(handles=[*handles, band])
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)
