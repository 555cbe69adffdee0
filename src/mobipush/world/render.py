"""Top-down pictures of a world with MuJoCo's offscreen renderer (set ``MUJOCO_GL=egl`` headless)."""

from __future__ import annotations

import mujoco
import numpy as np

from mobipush.world.world import World


class TopDownRenderer:
    """Renders a world from an orthographic camera above it.

    Args:
        world: the world to draw.
        width, height: image size [px].
        extent: visible width of the floor [m].
    """

    def __init__(self, world: World, width: int = 640, height: int = 480, extent: float = 8.0):
        self._world = world
        self._renderer = mujoco.Renderer(world.model, height=height, width=width)
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = world.model.camera("top").id
        self._cam_id = world.model.camera("top").id
        world.model.cam_fovy[self._cam_id] = extent * height / width

    def render(self, center: tuple[float, float] | None = None) -> np.ndarray:
        """An ``(height, width, 3)`` uint8 image centred on ``center`` (default: midway object-goal)."""
        model = self._world.model
        if center is None:
            state = self._world.state
            center = tuple(0.5 * (state.object[0:2] + state.goal))
        model.cam_pos[self._cam_id, 0:2] = center
        mujoco.mj_camlight(model, self._world.data)  # the camera's world pose follows the moved model camera
        self._renderer.update_scene(self._world.data, camera=self._camera)
        return self._renderer.render().copy()

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> TopDownRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
