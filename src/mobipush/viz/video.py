"""Videos of a push: every recorded state drawn by MuJoCo's renderer from above and from behind the robot, with
the goal, the object's path so far and the controller's planned trajectory drawn into the scene.

The film is made from an episode's record (:class:`~mobipush.core.EpisodeResult` trajectories and the plans an
observer kept), so recording a video changes nothing in the episode itself. Encoding is imageio's: MP4 through
imageio-ffmpeg (which ships its own ffmpeg), GIF through Pillow.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from mobipush.errors import InputError
from mobipush.world.scenario import Scenario
from mobipush.world.world import World

VIDEO_SUFFIXES = (".mp4", ".gif")
GOAL_RGBA = np.array([0.85, 0.1, 0.1, 0.9], dtype=np.float32)
PLAN_RGBA = np.array([0.1, 0.45, 0.95, 0.9], dtype=np.float32)
TRAIL_RGBA = np.array([0.2, 0.65, 0.3, 0.9], dtype=np.float32)
GUIDE_RGBA = np.array([0.55, 0.55, 0.55, 0.8], dtype=np.float32)


@dataclass(frozen=True)
class VideoConfig:
    """How a push is filmed.

    Args:
        width, height: size of each view [px] (multiples of 16 keep H.264 from resizing).
        views: ``"top"`` (orthographic, from above, fixed over the episode) and/or ``"chase"`` (behind the robot).
        fps: frames per second; one frame per control period, so 10 is real time.
        chase_distance: camera distance behind the robot [m].
        chase_elevation: camera elevation [deg] (negative looks down).
    """

    width: int = 512
    height: int = 384
    views: tuple[str, ...] = ("top", "chase")
    fps: float = 10.0
    chase_distance: float = 4.5
    chase_elevation: float = -32.0

    def __post_init__(self) -> None:
        if not (16 <= self.width <= 1024 and 16 <= self.height <= 1024):
            raise InputError(f"video view size {self.width}x{self.height} must be within 16..1024 px")
        unknown = [v for v in self.views if v not in ("top", "chase")]
        if not self.views or unknown:
            raise InputError(f"video views {list(self.views)}: choose from 'top' and 'chase'")
        if not (math.isfinite(self.fps) and 0.5 <= self.fps <= 120):
            raise InputError(f"video fps={self.fps} must be in [0.5, 120]")


@dataclass(frozen=True)
class Shot:
    """What one frame shows: poses ``(x, y, theta)``, the goal, and the paths drawn in (each ``(N, 2)`` in W)."""

    robot: np.ndarray
    object: np.ndarray
    goal: tuple[float, float]
    time: float
    plan: np.ndarray | None = None
    trail: np.ndarray | None = None
    guide: np.ndarray | None = None


def episode_shots(robot: np.ndarray, obj: np.ndarray, goal, dt: float,
                  plans: Sequence[np.ndarray | None] = (), guide: np.ndarray | None = None) -> list[Shot]:
    """One :class:`Shot` per recorded state of an episode.

    Args:
        robot, obj: the record's ``(T, 5+)`` robot and ``(T, 6+)`` object states (``x, y, theta`` first).
        goal: the object's goal ``(x, y)``.
        dt: the control period [s].
        plans: the controller's plan at state ``i`` (``(H, 2)`` object positions), for as many states as it
            planned; the rest phase shows none.
        guide: a corridor's guide path ``(N, 2)``, drawn in every frame.
    """
    goal = (float(goal[0]), float(goal[1]))
    return [Shot(robot[i, 0:3], obj[i, 0:3], goal, i * dt, plans[i] if i < len(plans) else None,
                 obj[: i + 1, 0:2], guide) for i in range(len(robot))]


class EpisodeFilm:
    """Renders :class:`Shot` s of a scenario into RGB frames ``(height, width * len(views), 3)`` uint8.

    Args:
        scenario: the world that was pushed in (robot, object, obstacles).
        config: sizes and views.
        center, extent: the top view's centre and visible width [m] (see :func:`framing`).
    """

    def __init__(self, scenario: Scenario, config: VideoConfig | None = None,
                 center: tuple[float, float] = (1.5, 0.0), extent: float = 6.0):
        self.config = config or VideoConfig()
        self._world = World(scenario)
        self._world.reset()
        model = self._world.model
        self._renderer = mujoco.Renderer(model, height=self.config.height, width=self.config.width)
        self._top = mujoco.MjvCamera()
        self._top.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._top_id = model.camera("top").id
        self._top.fixedcamid = self._top_id
        model.cam_pos[self._top_id, 0:2] = center
        model.cam_fovy[self._top_id] = extent * self.config.height / self.config.width
        self._chase = mujoco.MjvCamera()
        self._chase.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._chase.distance = self.config.chase_distance
        self._chase.elevation = self.config.chase_elevation
        self._line = 0.012 * extent / 6.0  # path width in the top view [m]

    def frame(self, shot: Shot) -> np.ndarray:
        """The views of one shot, side by side."""
        self._world.display(shot.robot, shot.object, shot.goal)
        views = []
        for view in self.config.views:
            if view == "top":
                camera = self._top
            else:
                camera = self._chase
                heading = float(shot.robot[2])
                camera.lookat[:] = (shot.robot[0] + 1.2 * math.cos(heading), shot.robot[1] + 1.2 * math.sin(heading),
                                    0.1)
                camera.azimuth = math.degrees(heading)
            self._renderer.update_scene(self._world.data, camera=camera)
            self._draw_overlays(shot)
            views.append(self._renderer.render())
        return _label(np.concatenate(views, axis=1), f"t = {shot.time:4.1f} s")

    def frames(self, shots: Iterable[Shot]) -> Iterator[np.ndarray]:
        for shot in shots:
            yield self.frame(shot)

    def _draw_overlays(self, shot: Shot) -> None:
        scene = self._renderer.scene
        z = 0.01
        gx, gy = shot.goal
        _add_geom(scene, mujoco.mjtGeom.mjGEOM_CYLINDER, np.array([0.1, 0.1, 0.004]), np.array([gx, gy, 0.004]),
                  GOAL_RGBA)
        _add_geom(scene, mujoco.mjtGeom.mjGEOM_CYLINDER, np.array([0.015, 0.015, 0.3]), np.array([gx, gy, 0.3]),
                  GOAL_RGBA)
        _add_geom(scene, mujoco.mjtGeom.mjGEOM_SPHERE, np.array([0.06, 0.06, 0.06]), np.array([gx, gy, 0.62]),
                  GOAL_RGBA)
        for path, rgba, width in ((shot.guide, GUIDE_RGBA, 0.6 * self._line), (shot.trail, TRAIL_RGBA, self._line),
                                  (shot.plan, PLAN_RGBA, self._line)):
            if path is None or len(path) < 2:
                continue
            pts = np.column_stack([np.asarray(path, dtype=float)[:, 0:2], np.full(len(path), z)])
            for a, b in zip(pts[:-1], pts[1:]):
                if np.linalg.norm(b - a) > 1e-6:
                    _add_connector(scene, a, b, width, rgba)

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> EpisodeFilm:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def framing(points: np.ndarray, margin: float = 1.0, min_extent: float = 4.0,
            aspect: float = 4 / 3) -> tuple[tuple[float, float], float]:
    """Centre and visible width [m] of a top view that shows every point ``(N, 2)`` with ``margin`` around it."""
    lo, hi = points.min(axis=0) - margin, points.max(axis=0) + margin
    center = (float(0.5 * (lo[0] + hi[0])), float(0.5 * (lo[1] + hi[1])))
    extent = max(min_extent, float(hi[0] - lo[0]), float(hi[1] - lo[1]) * aspect)
    return center, extent


class VideoWriter:
    """Writes frames into ``path`` (``.mp4``: H.264; ``.gif``: half size, looping); the file appears only when
    :meth:`close` finishes it (written next to it, then renamed), and is discarded when the block fails.

    Use as ``with VideoWriter(path, fps) as video: video.append(frame)``.
    """

    def __init__(self, path: str | Path, fps: float = 10.0):
        import imageio.v2 as imageio

        self.path = Path(path)
        self._gif = self.path.suffix.lower() == ".gif"
        if self.path.suffix.lower() not in VIDEO_SUFFIXES:
            raise InputError(f"video {self.path}: the name must end in {' or '.join(VIDEO_SUFFIXES)}")
        if not self.path.parent.is_dir():
            raise InputError(f"video {self.path}: folder {self.path.parent} does not exist")
        self._tmp = self.path.with_name(f".{self.path.stem}.tmp{self.path.suffix}")
        if self._gif:
            self._writer = imageio.get_writer(self._tmp, mode="I", duration=1000.0 / fps, loop=0)
        else:
            self._writer = imageio.get_writer(self._tmp, fps=fps, codec="libx264", quality=7, macro_block_size=16,
                                              ffmpeg_log_level="error")
        self.frames = 0

    def append(self, frame: np.ndarray) -> None:
        """Add one ``(H, W, 3)`` uint8 frame."""
        self._writer.append_data(frame[::2, ::2] if self._gif else frame)
        self.frames += 1

    def close(self) -> None:
        """Finish the file and move it into place."""
        self._writer.close()
        if self.frames == 0:
            self._tmp.unlink(missing_ok=True)
            raise InputError(f"video {self.path}: no frames to write")
        self._tmp.replace(self.path)

    def discard(self) -> None:
        self._writer.close()
        self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, kind, *exc) -> None:
        if kind is None:
            self.close()
        else:
            self.discard()


def write_video(frames: Iterable[np.ndarray], path: str | Path, fps: float = 10.0) -> int:
    """Encode frames into ``path`` (see :class:`VideoWriter`) and return how many were written."""
    with VideoWriter(path, fps) as video:
        for frame in frames:
            video.append(frame)
    return video.frames


def _add_geom(scene: mujoco.MjvScene, kind, size: np.ndarray, pos: np.ndarray, rgba: np.ndarray) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    mujoco.mjv_initGeom(scene.geoms[scene.ngeom], kind, size, pos, np.eye(3).ravel(), rgba)
    scene.ngeom += 1


def _add_connector(scene: mujoco.MjvScene, a: np.ndarray, b: np.ndarray, width: float, rgba: np.ndarray) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba)
    mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, width, a, b)
    scene.ngeom += 1


def _label(frame: np.ndarray, text: str) -> np.ndarray:
    """The frame with ``text`` in its top-left corner."""
    from PIL import Image, ImageDraw, ImageFont

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    font = ImageFont.load_default(size=18)
    draw.rectangle((6, 6, 118, 32), fill=(255, 255, 255))
    draw.text((12, 9), text, fill=(20, 20, 20), font=font)
    return np.asarray(image)
