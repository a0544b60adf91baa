"""2.5D height map from the voxel occupancy grid (paper 4.4.3, third loop).

Each cell holds the highest occupied voxel's max height ``G`` in its column minus the floor
height ``F`` (the mean ``G`` of the occupied floor voxels), so the floor is at 0 and a 10 cm
box reads 0.10. Columns without an occupied voxel are unknown (NaN). Row ``i`` is x, column
``j`` is y (grid_map convention, :mod:`quadnav.conventions`).
"""

from __future__ import annotations

import math

import numpy as np

from quadnav.errors import InvalidInput
from quadnav.types import HeightMap, VoxelGrid

__all__ = ["height_map_from_voxels", "height_map_from_columns", "floor_height"]


def floor_height(f_sum: float, f_n: int, top: np.ndarray, *, floor_z_m: float | None = None) -> tuple[float, str]:
    """The floor z [m] and where it came from: ``"voxels"``, ``"given"`` or ``"lowest"``.

    Priority: floor voxels; else ``floor_z_m``; else the 5th percentile of the column tops (a
    last resort for frames where no floor was detected).
    """
    if f_n > 0:
        return f_sum / f_n, "voxels"
    if floor_z_m is not None:
        return float(floor_z_m), "given"
    finite = top[np.isfinite(top)]
    if finite.size == 0:
        return float("nan"), "none"
    return float(np.percentile(finite, 5.0)), "lowest"


def height_map_from_columns(top: np.ndarray, col_density: np.ndarray, floor_z: float, *, resolution: float,
                            origin_xy: tuple[float, float], sensor_xy: tuple[float, float] = (0.0, 0.0),
                            frame: str = "body", meta: dict | None = None) -> HeightMap:
    """HeightMap (``elevation``, ``observed``, ``unknown``, ``density``) from column tops [m]."""
    observed = np.isfinite(top)
    if math.isfinite(floor_z):
        elev = (top - np.float32(floor_z)).astype(np.float32)
    else:
        elev = np.full(top.shape, np.nan, np.float32)
        observed = np.zeros(top.shape, bool)
    layers = {"elevation": elev, "observed": observed, "unknown": ~observed,
              "density": col_density.astype(np.int32, copy=False)}
    return HeightMap(layers, float(resolution), (float(origin_xy[0]), float(origin_xy[1])), frame,
                     (float(sensor_xy[0]), float(sensor_xy[1])), dict(meta or {}))


def height_map_from_voxels(grid: VoxelGrid, *, floor_z_m: float | None = None,
                           sensor_xy: tuple[float, float] = (0.0, 0.0), frame: str = "body") -> HeightMap:
    """Project a :class:`VoxelGrid` to a 2.5D :class:`HeightMap` relative to the floor.

    Parameters
    ----------
    grid : VoxelGrid
        From :func:`~quadnav.perception.voxels.voxel_grid` (its ``floor_count`` marks floor voxels).
    floor_z_m : float, optional
        Floor z [m] in the grid's frame to use when the grid has no floor voxels.
    sensor_xy : (float, float)
        Sensor (pan axis) position [m], stored in the map for the occlusion sweep.
    frame : str
        Frame name of the map.

    Returns
    -------
    HeightMap
        Layers ``elevation`` (float32 m above the floor, NaN unknown), ``observed`` (bool),
        ``unknown`` (bool), ``density`` (int32 points per column); ``meta`` holds
        ``floor_z_m`` and ``floor_source``.
    """
    if not isinstance(grid, VoxelGrid):
        raise InvalidInput(f"grid must be a VoxelGrid, got {type(grid).__name__}")
    O = grid.occupied
    G = grid.max_height
    top = np.where(O, G, -np.inf).max(axis=2).astype(np.float32)
    top[~O.any(axis=2)] = np.nan
    dens = grid.density.sum(axis=2, dtype=np.int64).astype(np.int32)
    if grid.floor_count is not None:
        fl = O & (2 * grid.floor_count > grid.density)
        f_n = int(fl.sum())
        f_sum = float(G[fl].astype(np.float64).sum())
    else:
        f_n, f_sum = 0, 0.0
    fz, src = floor_height(f_sum, f_n, top, floor_z_m=floor_z_m)
    return height_map_from_columns(top, dens, fz, resolution=grid.voxel_size, origin_xy=tuple(grid.origin[:2]),
                                   sensor_xy=sensor_xy, frame=frame,
                                   meta={"floor_z_m": fz if math.isfinite(fz) else None, "floor_source": src,
                                         "floor_voxels": f_n})
