"""Matplotlib drawings of pushing trajectories (Figure 5.3 style): outlines of robot and object over time."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Polygon, Wedge

from mobipush.spec.objects import ObjectSpec
from mobipush.spec.robot import PLATE_DEPTH, RobotGeometry
from mobipush.spec.scenes import Obstacle
from mobipush.viz.style import BUMPER_COLOUR, GOAL_COLOUR, OBSTACLE_COLOUR, ROBOT_COLOUR


def _transform(points: np.ndarray, x: float, y: float, theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return points @ np.array([[c, s], [-s, c]]) + np.array([x, y])


def object_outline(spec: ObjectSpec, pose: np.ndarray) -> np.ndarray:
    """Footprint polygon ``(N, 2)`` of the object at ``pose = [x, y, theta, ...]``."""
    if spec.kind == "box":
        hx, hy = 0.5 * spec.width, 0.5 * spec.length
        local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    else:
        a = np.linspace(0, 2 * math.pi, 40, endpoint=False)
        local = spec.radius * np.stack([np.cos(a), np.sin(a)], axis=1)
    return _transform(local, pose[0], pose[1], pose[2])


def robot_outline(robot: RobotGeometry, pose: np.ndarray) -> np.ndarray:
    """Chassis polygon ``(4, 2)`` of the robot at ``pose = [x, y, theta, ...]``."""
    hx, hy, off = 0.5 * robot.chassis_length, 0.5 * robot.width, robot.chassis_offset
    local = np.array([[hx - off, hy], [-hx - off, hy], [-hx - off, -hy], [hx - off, -hy]])
    return _transform(local, pose[0], pose[1], pose[2])


def _bumper_patch(robot: RobotGeometry, pose: np.ndarray, alpha: float):
    """The usable bumper: the round one's arc, or the flat plate."""
    if robot.bumper == "flat":
        front, half = robot.bumper_reach, 0.5 * robot.plate_width
        local = np.array([[front, half], [front - PLATE_DEPTH, half], [front - PLATE_DEPTH, -half], [front, -half]])
        return Polygon(_transform(local, pose[0], pose[1], pose[2]), closed=True, color=BUMPER_COLOUR, alpha=alpha)
    th, arc = math.degrees(pose[2]), math.degrees(robot.bumper_arc)
    return Wedge(pose[0:2], robot.bumper_radius, th - arc, th + arc, width=0.03, color=BUMPER_COLOUR, alpha=alpha)


def plot_trajectory(
    ax: Axes,
    robot_states: np.ndarray,
    object_states: np.ndarray,
    spec: ObjectSpec,
    goal: Sequence[float] | None = None,
    robot: RobotGeometry | None = None,
    every: int = 10,
    color: str = "tab:blue",
    obstacles: Sequence[Obstacle] = (),
    goal_tolerance: float = 0.05,
    label: str | None = None,
) -> None:
    """Draw one episode: centre paths, outlines every ``every`` steps, the bumper arc and the goal.

    Args:
        ax: matplotlib axes to draw on.
        robot_states: ``(T, 5)`` robot states.
        object_states: ``(T, 6)`` object states.
        spec: the object's spec (for its outline).
        goal: ``(2,)`` goal in W, or a record's pose goal ``(x, y, yaw [deg])`` (drawn with an arrow).
        robot: robot geometry (default Husky).
        every: outline spacing in steps.
    """
    robot = robot or RobotGeometry()
    robot_states = np.asarray(robot_states)
    object_states = np.asarray(object_states)
    for obs in obstacles:
        ax.add_patch(Polygon(obs.corners(), closed=True, color=OBSTACLE_COLOUR))
    idx = sorted(set(range(0, len(robot_states), max(every, 1))) | {len(robot_states) - 1})
    for k, i in enumerate(idx):
        alpha = 0.25 + 0.75 * (k + 1) / len(idx)
        ax.add_patch(Polygon(robot_outline(robot, robot_states[i]), closed=True, fill=False,
                             ec=ROBOT_COLOUR, lw=0.6, alpha=alpha))
        ax.add_patch(_bumper_patch(robot, robot_states[i], alpha))
        ax.add_patch(Polygon(object_outline(spec, object_states[i]), closed=True, fill=False,
                             ec=color, lw=0.9, alpha=alpha))
    ax.plot(robot_states[:, 0], robot_states[:, 1], color=ROBOT_COLOUR, lw=1.0, ls="--")
    ax.plot(object_states[:, 0], object_states[:, 1], color=color, lw=1.5, label=label)
    if goal is not None:
        ax.add_patch(Circle(goal[0:2], goal_tolerance, color=GOAL_COLOUR, alpha=0.6))
        ax.plot(goal[0], goal[1], "x", color=GOAL_COLOUR, ms=8)
        if len(goal) == 3:  # a pose goal (records: yaw in degrees): an arrow along the heading asked for
            yaw = np.radians(goal[2])
            ax.annotate("", xy=(goal[0] + 0.4 * np.cos(yaw), goal[1] + 0.4 * np.sin(yaw)), xytext=(goal[0], goal[1]),
                        arrowprops={"arrowstyle": "->", "color": GOAL_COLOUR, "lw": 1.5}, annotation_clip=False)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.autoscale_view()


def trajectory_key(obstacles: bool = False, goal_tolerance: float = 0.05) -> list[Artist]:
    """Legend entries for the marks :func:`plot_trajectory` draws (the object's path carries the episode's own
    label): pass them to ``ax.legend(handles=...)``."""
    handles: list[Artist] = [
        Line2D([], [], color=ROBOT_COLOUR, lw=1.0, ls="--", label="robot path (base centre)"),
        Patch(fill=False, ec=ROBOT_COLOUR, lw=0.6, label="robot outline (fainter = earlier)"),
        Patch(color=BUMPER_COLOUR, label="bumper (usable arc or plate)"),
        Patch(fill=False, ec="tab:blue", lw=0.9, label="object outline (in its path's colour)"),
        Line2D([], [], color=GOAL_COLOUR, marker="x", ls="none", ms=7, label=f"goal ({100 * goal_tolerance:g} cm "
                                                                              "disc)"),
    ]
    if obstacles:
        handles.append(Patch(color=OBSTACLE_COLOUR, label="obstacle"))
    return handles
