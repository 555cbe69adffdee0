"""A 2D grid over the world frame W: cells of ``resolution`` metres, row = y, column = x.

Cell ``(row, col)`` covers ``[x0 + col r, x0 + (col + 1) r) x [y0 + row r, y0 + (row + 1) r)``, with
``(x0, y0) = origin`` the lower-left corner of cell ``(0, 0)``, as in a ROS ``nav_msgs/OccupancyGrid`` whose
origin has no rotation (its data is row-major from that corner, x fastest).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mobipush.errors import InputError


@dataclass(frozen=True)
class GridSpec:
    """Where a grid lies in W.

    Args:
        origin: ``(x0, y0)`` [m], the lower-left corner of cell ``(0, 0)``.
        resolution: cell size [m].
        shape: ``(rows, cols)``: cells along y and along x.
    """

    origin: tuple[float, float]
    resolution: float
    shape: tuple[int, int]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise InputError(f"grid resolution={self.resolution} must be positive")
        if not (len(self.shape) == 2 and all(isinstance(n, int | np.integer) and n >= 1 for n in self.shape)):
            raise InputError(f"grid shape={self.shape} must be two positive integers")
        if not all(math.isfinite(v) for v in self.origin):
            raise InputError(f"grid origin={self.origin} must be finite")

    @classmethod
    def covering(cls, x_range: tuple[float, float], y_range: tuple[float, float], resolution: float = 0.05) -> GridSpec:
        """The grid whose cells cover ``[x_min, x_max] x [y_min, y_max]``."""
        (x0, x1), (y0, y1) = x_range, y_range
        if not (x1 > x0 and y1 > y0):
            raise InputError(f"grid extent x {x_range}, y {y_range} is empty")
        cols = int(math.ceil((x1 - x0) / resolution - 1e-9))
        rows = int(math.ceil((y1 - y0) / resolution - 1e-9))
        return cls((float(x0), float(y0)), float(resolution), (rows, cols))

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` [m], for ``imshow(..., extent=...)``."""
        r, (rows, cols) = self.resolution, self.shape
        return (self.origin[0], self.origin[0] + cols * r, self.origin[1], self.origin[1] + rows * r)

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell centres ``x (rows, cols)``, ``y (rows, cols)`` in W [m]."""
        r, (rows, cols) = self.resolution, self.shape
        xs = self.origin[0] + (np.arange(cols) + 0.5) * r
        ys = self.origin[1] + (np.arange(rows) + 0.5) * r
        return np.meshgrid(xs, ys)

    def to_cell(self, xy) -> np.ndarray:
        """Integer ``(row, col)`` ``(..., 2)`` of the cells holding points ``xy (..., 2)`` (may lie outside)."""
        xy = np.asarray(xy, dtype=float)
        col = np.floor((xy[..., 0] - self.origin[0]) / self.resolution)
        row = np.floor((xy[..., 1] - self.origin[1]) / self.resolution)
        return np.stack([row, col], axis=-1).astype(int)

    def to_world(self, cells) -> np.ndarray:
        """Centres ``(..., 2)`` [m] of cells ``(row, col) (..., 2)``."""
        cells = np.asarray(cells, dtype=float)
        x = self.origin[0] + (cells[..., 1] + 0.5) * self.resolution
        y = self.origin[1] + (cells[..., 0] + 0.5) * self.resolution
        return np.stack([x, y], axis=-1)

    def contains(self, cells) -> np.ndarray:
        """Whether cells ``(..., 2)`` lie on the grid."""
        cells = np.asarray(cells)
        rows, cols = self.shape
        return (cells[..., 0] >= 0) & (cells[..., 0] < rows) & (cells[..., 1] >= 0) & (cells[..., 1] < cols)
