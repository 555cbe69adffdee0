"""Figures 3.6-3.8 of a dataset: what preprocessing keeps (``mobipush inspect-data --plot``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.patches import Circle

from mobipush.data.preprocess import ContactFilter, contact_mask, spike_mask
from mobipush.geometry import point_in_frame
from mobipush.spec.robot import RobotGeometry
from mobipush.viz.style import COLOURS, ROBOT_COLOUR, new_figure, save_figure, styled


@styled
def plot_preprocessing(robot: np.ndarray, obj: np.ndarray, path: str | Path, title: str = "",
                       contact: ContactFilter | None = None) -> Path:
    """The thesis's Figures 3.6-3.8 for rows ``robot (N, 5)`` and ``object (N, 6)``: the object's position in
    the robot frame before and after the contact filter (eq 3.16-3.17, Figure 3.6), and the object's (Figure 3.7)
    and robot's (Figure 3.8) linear and angular velocities before (every row, grey) and after preprocessing (the
    rows that pass the contact and spike filters, coloured), saved to ``path``."""
    contact = contact or ContactFilter()
    touching = contact_mask(robot, obj, contact)
    kept = touching & spike_mask(robot, obj)
    relative = point_in_frame(obj[:, 0:2], robot[:, 0:2], robot[:, 2])
    fig, axes = new_figure(3, 2, figsize=(12, 10))
    radius = RobotGeometry().bumper_radius
    for ax, mask, label in ((axes[0, 0], np.ones(len(robot), bool), "before"), (axes[0, 1], touching, "after")):
        ax.add_patch(Circle((0.0, 0.0), radius, color="tab:red", fill=False, lw=2))
        ax.scatter(relative[mask, 0], relative[mask, 1], s=4, color=COLOURS[0], alpha=0.5)
        ax.set_aspect("equal")
        ax.set_xlabel("object x in R [m]")
        ax.set_ylabel("object y in R [m]")
        ax.set_title(f"Fig. 3.6 object relative to the robot, {label} ({int(mask.sum())} rows)")
    index = np.arange(len(robot))
    series = ((axes[1, 0], np.hypot(obj[:, 3], obj[:, 4]), "Fig. 3.7 object speed [m/s]"),
              (axes[1, 1], obj[:, 5], "Fig. 3.7 object angular velocity [rad/s]"),
              (axes[2, 0], robot[:, 3], "Fig. 3.8 robot forward velocity [m/s]"),
              (axes[2, 1], robot[:, 4], "Fig. 3.8 robot angular velocity [rad/s]"))
    for ax, values, label in series:
        ax.plot(index, values, color=ROBOT_COLOUR, lw=3.0, alpha=0.35, label="before (every row)")  # shows under "after"
        ax.plot(index, np.where(kept, values, np.nan), color=COLOURS[0], lw=1.0, label="after (kept rows)")
        ax.set_title(label)
        ax.set_xlabel("row")
        ax.legend(loc="upper right")
    fig.suptitle(title or f"preprocessing: {int(kept.sum())} of {len(robot)} rows kept")
    fig.tight_layout()
    return save_figure(fig, path)
