"""The look every mobipush figure shares, and saving figures without leaving a half-written file behind.

Plotting functions are decorated with :func:`styled` (they draw inside :data:`STYLE`), make their figure with
:func:`new_figure`, take their colours from :data:`COLOURS` / :func:`controller_colour`, and end with
:func:`save_figure` (tight bounding box, atomic rename). No pyplot: a figure draws on matplotlib's Agg canvas
whatever backend the session has chosen, opens no window and needs no closing, and importing mobipush switches
no backend.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import matplotlib
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

STYLE: dict = {
    "figure.dpi": 100,
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.fontsize": 8,
    "legend.framealpha": 0.9,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "savefig.bbox": "tight",
    "savefig.pad_inches": 0.08,
}
"""matplotlib settings of every figure."""

COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")
"""Series colours, in order."""

CONTROLLER_COLOURS = {"mppi": "tab:blue", "adaptive": "tab:orange", "sac": "tab:green"}
GOAL_COLOUR = "tab:red"
ROBOT_COLOUR = "0.3"
BUMPER_COLOUR = "0.1"
OBSTACLE_COLOUR = "0.45"

F = TypeVar("F", bound=Callable)


def styled(draw: F) -> F:
    """Run a plotting function inside :data:`STYLE`."""

    @functools.wraps(draw)
    def wrapper(*args, **kwargs):
        with matplotlib.rc_context(STYLE):
            return draw(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


def new_figure(nrows: int = 1, ncols: int = 1, figsize: tuple[float, float] | None = None,
               constrained_layout: bool = False, **subplots) -> tuple[Figure, Axes | object]:
    """A figure and its axes: ``Figure.subplots(nrows, ncols, **subplots)`` (an ``Axes``, or an array of them)."""
    fig = Figure(figsize=figsize, layout="constrained" if constrained_layout else None)
    return fig, fig.subplots(nrows, ncols, **subplots)


def controller_colour(name: str, index: int = 0) -> str:
    """The colour of a controller: fixed for the shipped ones, else the ``index``-th series colour."""
    return CONTROLLER_COLOURS.get(name, COLOURS[index % len(COLOURS)])


def integer_steps(ax: Axes) -> None:
    """Whole-number ticks on the x axis (prediction steps, episodes)."""
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))


def save_figure(fig, path: str | Path, dpi: int = 120) -> Path:
    """Write ``fig`` to a temporary file next to ``path`` (tight bounding box) and rename it into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    with matplotlib.rc_context(STYLE):
        fig.savefig(tmp, dpi=dpi)
    tmp.replace(path)
    return path
