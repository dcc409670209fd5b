"""Regular plan-view rasters shared by the floor, surface and route-graph steps.

Arrays are indexed ``[iy, ix]`` (row = y, like MuJoCo height fields); cell ``(iy, ix)`` has its
centre at ``origin + (ix + 0.5, iy + 0.5) * cell``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import ndimage


@dataclasses.dataclass(frozen=True)
class Raster:
    """A plan-view grid: ``origin`` (x, y) of the lower-left corner [m], ``cell`` [m],
    ``shape`` (ny, nx)."""

    origin: tuple[float, float]
    cell: float
    shape: tuple[int, int]

    @classmethod
    def covering(cls, lo: np.ndarray, hi: np.ndarray, cell: float, pad: float) -> Raster:
        """A raster over the box ``lo``..``hi`` (x, y) [m] grown by ``pad`` [m], its origin on
        a multiple of ``cell`` so rasters of one cell size align."""
        o = np.floor((np.asarray(lo[:2]) - pad) / cell) * cell
        n = np.ceil((np.asarray(hi[:2]) + pad - o) / cell).astype(int)
        return cls((float(o[0]), float(o[1])), float(cell), (int(n[1]), int(n[0])))

    def index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(iy, ix) of the cells holding the points ``xy`` (N, 2+), clipped to the raster."""
        ix = np.floor((xy[:, 0] - self.origin[0]) / self.cell).astype(np.int64)
        iy = np.floor((xy[:, 1] - self.origin[1]) / self.cell).astype(np.int64)
        return np.clip(iy, 0, self.shape[0] - 1), np.clip(ix, 0, self.shape[1] - 1)

    def inside(self, xy: np.ndarray) -> np.ndarray:
        """Whether each point falls in the raster."""
        ix = np.floor((xy[:, 0] - self.origin[0]) / self.cell)
        iy = np.floor((xy[:, 1] - self.origin[1]) / self.cell)
        return (ix >= 0) & (iy >= 0) & (ix < self.shape[1]) & (iy < self.shape[0])

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """x (nx,) and y (ny,) of the cell centres [m]."""
        x = self.origin[0] + (np.arange(self.shape[1]) + 0.5) * self.cell
        y = self.origin[1] + (np.arange(self.shape[0]) + 0.5) * self.cell
        return x, y

    def xy(self, iy: np.ndarray, ix: np.ndarray) -> np.ndarray:
        """Cell centres (N, 2) [m] of the given cells."""
        return np.column_stack(
            [self.origin[0] + (ix + 0.5) * self.cell, self.origin[1] + (iy + 0.5) * self.cell]
        )

    def sample(self, values: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """Bilinear interpolation of cell-centre ``values`` at ``xy`` (edge values beyond)."""
        fx = (xy[:, 0] - self.origin[0]) / self.cell - 0.5
        fy = (xy[:, 1] - self.origin[1]) / self.cell - 0.5
        return ndimage.map_coordinates(values, [fy, fx], order=1, mode="nearest")

    def count(self, xy: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
        """Points (or summed weights) per cell; points outside are ignored."""
        ok = self.inside(xy)
        iy, ix = self.index(xy[ok])
        w = None if weights is None else weights[ok]
        flat = np.bincount(iy * self.shape[1] + ix, weights=w, minlength=self.size)
        return flat.reshape(self.shape)

    @property
    def size(self) -> int:
        return self.shape[0] * self.shape[1]


def disk(radius_cells: float) -> np.ndarray:
    """A boolean disk structuring element of the given radius in cells."""
    r = max(int(np.ceil(radius_cells)), 0)
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    return xx * xx + yy * yy <= radius_cells * radius_cells + 1e-9


def fill_nearest(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """``values`` with every invalid cell set to its nearest valid cell's value."""
    if valid.all():
        return values.copy()
    _, (iy, ix) = ndimage.distance_transform_edt(~valid, return_indices=True)
    return values[iy, ix]


def remove_small(
    mask: np.ndarray, min_cells: int, structure: np.ndarray | None = None
) -> np.ndarray:
    """``mask`` without its connected components smaller than ``min_cells``."""
    label, n = ndimage.label(mask, structure=structure)
    if n == 0:
        return mask.copy()
    sizes = np.bincount(label.ravel())
    sizes[0] = 0
    return sizes[label] >= min_cells


def fill_small_holes(mask: np.ndarray, max_cells: int) -> np.ndarray:
    """``mask`` with its enclosed holes of at most ``max_cells`` cells filled."""
    holes = ndimage.binary_fill_holes(mask) & ~mask
    small = holes & ~remove_small(holes, max_cells + 1)
    return mask | small
