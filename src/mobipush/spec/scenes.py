"""Scenes: static obstacles, goals, a timeout and a limit profile, from TOML files or by shipped name.

A scene file (design.md section 6); everything left out takes its default::

    name = "my-scene"
    timeout = 90.0                        # s, the episode timeout in this scene
    limits = "sim"                        # or "real"
    goals = [[7.5, 3.5]]                  # object goals in W
    bounds = [-2.0, 9.5, -3.0, 6.0]       # x_min, x_max, y_min, y_max of the map [m]
    [[obstacles]]
    center = [3.0, 1.2]                   # m, in W
    size = [1.0, 0.6]                     # m, full lengths before rotation
    yaw = 0.0                             # rad, optional

The episode frame is that of every episode: the object starts at (0, 0) facing +x with the robot behind it.
Nothing here needs the simulator; :class:`mobipush.world.Scenario` takes a scene's obstacles.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mobipush.core.assets import asset_path
from mobipush.errors import InputError

SHIPPED_SCENES = ("clutter-turn", "clutter-detour", "clutter-gap", "lab", "thesis-detour", "thesis-lab")
DEFAULT_BOUNDS = (-2.0, 8.0, -4.0, 4.0)
OBSTACLE_TIMEOUT = 90.0
"""The episode timeout in obstacle scenes [s] (design.md section 2)."""


class SceneError(InputError):
    """A scene that cannot be read: the message names the file and the field."""


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise SceneError(message)


@dataclass(frozen=True)
class Obstacle:
    """A static rectangular obstacle (a wall or a box) on the floor.

    Args:
        center: ``(x, y)`` in W [m].
        size: full ``(length_x, width_y)`` before rotation [m].
        yaw: rotation about z [rad].
        height: [m].
    """

    center: tuple[float, float]
    size: tuple[float, float]
    yaw: float = 0.0
    height: float = 0.5

    def __post_init__(self) -> None:
        _require(len(self.center) == 2 and all(math.isfinite(c) for c in self.center),
                 f"obstacle center={self.center} must be two finite numbers")
        _require(len(self.size) == 2 and all(math.isfinite(s) and s > 0 for s in self.size),
                 f"obstacle size={self.size} must be two positive numbers")
        _require(math.isfinite(self.yaw), f"obstacle yaw={self.yaw} must be finite")
        _require(math.isfinite(self.height) and self.height > 0, f"obstacle height={self.height} must be positive")

    def corners(self) -> np.ndarray:
        """The four footprint corners in W, ``(4, 2)``, counter-clockwise."""
        hx, hy = 0.5 * self.size[0], 0.5 * self.size[1]
        local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return local @ np.array([[c, s], [-s, c]]) + np.asarray(self.center)


def walls(bounds: tuple[float, float, float, float], thickness: float = 0.2) -> tuple[Obstacle, ...]:
    """Four walls whose inner faces are the rectangle ``(x_min, x_max, y_min, y_max)``."""
    x0, x1, y0, y1 = bounds
    t = thickness
    return (Obstacle((0.5 * (x0 + x1), y0 - 0.5 * t), (x1 - x0 + 2 * t, t)),
            Obstacle((0.5 * (x0 + x1), y1 + 0.5 * t), (x1 - x0 + 2 * t, t)),
            Obstacle((x0 - 0.5 * t, 0.5 * (y0 + y1)), (t, y1 - y0)),
            Obstacle((x1 + 0.5 * t, 0.5 * (y0 + y1)), (t, y1 - y0)))


@dataclass(frozen=True)
class Scene:
    """A scene (module docstring).

    Args:
        name: what suites and the CLI call it.
        obstacles: the static obstacles.
        goals: object goals in W [m].
        timeout: the episode timeout [s].
        limits: the limit profile's name.
        bounds: ``(x_min, x_max, y_min, y_max)`` of the map [m]; goals must lie inside.
        walled: the bounds are walls (``[walls]`` in a file adds them as obstacles).
    """

    name: str
    obstacles: tuple[Obstacle, ...] = ()
    goals: tuple[tuple[float, float], ...] = ()
    timeout: float = OBSTACLE_TIMEOUT
    limits: str = "sim"
    bounds: tuple[float, float, float, float] = DEFAULT_BOUNDS
    walled: bool = False
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        where = f"scene {self.source or self.name!r}"
        _require(bool(self.name) and isinstance(self.name, str), f"{where}: name must be a non-empty string")
        _require(math.isfinite(self.timeout) and self.timeout > 0, f"{where}: timeout={self.timeout} must be positive")
        _require(self.limits in ("sim", "real"), f"{where}: limits={self.limits!r} must be 'sim' or 'real'")
        x0, x1, y0, y1 = self.bounds
        _require(x0 < 0 < x1 and y0 < 0 < y1, f"{where}: bounds={self.bounds} must contain the start (0, 0)")
        for goal in self.goals:
            _require(x0 < goal[0] < x1 and y0 < goal[1] < y1, f"{where}: goal {tuple(goal)} lies outside the bounds "
                                                               f"{self.bounds}")


def _floats(value, n: int, where: str) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise SceneError(f"{where} must be {n} numbers, got {value!r}") from None
    _require(len(out) == n and all(math.isfinite(v) for v in out), f"{where} must be {n} finite numbers, got {value!r}")
    return out


def scene_from_dict(data: dict, source: str = "") -> Scene:
    """A :class:`Scene` from the parsed TOML; errors name ``source`` and the field."""
    where = source or str(data.get("name", "scene"))
    known = {"name", "timeout", "limits", "goals", "bounds", "obstacles", "walls"}
    unknown = sorted(set(data) - known)
    _require(not unknown, f"{where}: unknown field(s) {unknown}; known: {sorted(known)}")
    obstacles = []
    for i, ob in enumerate(data.get("obstacles", [])):
        _require(isinstance(ob, dict), f"{where}: obstacles[{i}] must be a table")
        extra = sorted(set(ob) - {"center", "size", "yaw", "height"})
        _require(not extra, f"{where}: obstacles[{i}] has unknown field(s) {extra}")
        _require("center" in ob and "size" in ob, f"{where}: obstacles[{i}] needs center and size")
        try:
            obstacles.append(Obstacle(_floats(ob["center"], 2, f"{where}: obstacles[{i}].center"),
                                      _floats(ob["size"], 2, f"{where}: obstacles[{i}].size"),
                                      float(ob.get("yaw", 0.0)), float(ob.get("height", 0.5))))
        except SceneError as err:
            raise SceneError(f"{where}: obstacles[{i}]: {err}") from None
    bounds = _floats(data.get("bounds", DEFAULT_BOUNDS), 4, f"{where}: bounds")
    walled = bool(data.get("walls", False))
    if walled:
        obstacles.extend(walls(bounds))
    goals = tuple(_floats(g, 2, f"{where}: goals[{i}]") for i, g in enumerate(data.get("goals", [])))
    return Scene(name=str(data.get("name", Path(source).stem or "scene")), obstacles=tuple(obstacles), goals=goals,
                 timeout=float(data.get("timeout", OBSTACLE_TIMEOUT)), limits=str(data.get("limits", "sim")),
                 bounds=bounds, walled=walled, source=source)


def load_scene(name_or_path: str | Path) -> Scene:
    """A shipped scene by name (:data:`SHIPPED_SCENES`) or a scene TOML file.

    Raises:
        SceneError: unknown name, unreadable file, or a bad field (named with the file).
    """
    text = str(name_or_path)
    if text in SHIPPED_SCENES:
        path = asset_path(f"scenes/{text}.toml")
    else:
        path = Path(text)
        if not path.is_file():
            raise SceneError(f"scene {text!r} is neither a shipped scene ({', '.join(SHIPPED_SCENES)}) nor a file")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise SceneError(f"scene file {path}: {err}") from None
    return scene_from_dict(data, str(path))
