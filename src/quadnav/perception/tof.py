"""Time-of-flight fusion: the VL53L0X sees what is too close for the stereo camera (paper 4.1).

The OAK-D sees nothing nearer than ~0.35 m; the VL53L0X (5 cm - 1.2 m, ~25 deg cone), turned
by the same pan servo, covers that gap. A valid reading nearer than the camera's minimum range
means something is there: the cells of its beam footprint at that range become obstacles
(layer ``tof_obstacle``, which also makes them walls and unwalkable). Readings beyond the
camera's minimum range add nothing the camera does not already see, and are ignored.
"""

from __future__ import annotations

import math

import numpy as np

from quadnav.drivers.base import RangeReading
from quadnav.errors import InvalidInput
from quadnav.perception.walls import walls_map
from quadnav.types import HeightMap

__all__ = ["tof_footprint", "fuse_tof", "tof_reading_used"]


def tof_footprint(shape: tuple[int, int], resolution: float, origin: tuple[float, float], range_m: float,
                  T_body_tof: np.ndarray, *, fov_deg: float = 25.0, thickness_m: float | None = None) -> np.ndarray:
    """Cells (bool (nx, ny)) where the beam's surface at ``range_m`` lies, projected on the ground.

    The beam is the tof frame's +x axis; its footprint is the arc of cells whose centre bearing
    from the sensor is within ``fov_deg / 2`` of the beam's horizontal direction and whose
    horizontal distance from the sensor lies in ``[r_h - thickness, r_h + thickness]``, where
    ``r_h`` is the horizontal range of the hit at the cone's axis, and ``thickness`` defaults
    to half a cell: a band one cell deep (the sensor measures the range to 1-3 cm; nearer
    cells of the cone are free, farther ones hidden behind the surface). At least one cell is
    always marked.
    """
    T = np.asarray(T_body_tof, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InvalidInput(f"T_body_tof must be a finite 4x4 transform, got shape {T.shape}")
    p0 = T[:3, 3]
    axis = T[:3, 0]
    horiz = math.hypot(axis[0], axis[1])
    if horiz < 1e-6:
        raise InvalidInput("the ToF beam points straight up or down; it has no horizontal footprint")
    r_h = range_m * horiz
    yaw = math.atan2(axis[1], axis[0])
    nx, ny = shape
    xs = origin[0] + (np.arange(nx) + 0.5) * resolution - p0[0]
    ys = origin[1] + (np.arange(ny) + 0.5) * resolution - p0[1]
    dx, dy = xs[:, None], ys[None, :]
    dist = np.hypot(dx, dy)
    bearing = np.arctan2(dy, dx) - yaw
    bearing = (bearing + np.pi) % (2 * np.pi) - np.pi
    half = math.radians(fov_deg) / 2.0
    # A band two cells deep drew a phantom wall beside an oblique one and closed the narrow gap
    # the robot stood in (random-343).
    th = resolution / 2 if thickness_m is None else float(thickness_m)
    foot = (np.abs(bearing) <= half) & (np.abs(dist - r_h) <= th)
    if not foot.any():  # a narrow cone at short range may miss every centre: take the nearest cell
        hit = p0[:2] + r_h * np.array([math.cos(yaw), math.sin(yaw)])
        ij = np.floor((hit - np.asarray(origin)) / resolution).astype(int)
        if 0 <= ij[0] < nx and 0 <= ij[1] < ny:
            foot[ij[0], ij[1]] = True
    return foot


def tof_reading_used(reading: RangeReading, *, min_camera_range_m: float = 0.35, min_range_m: float = 0.05) -> bool:
    """Whether :func:`fuse_tof` marks anything for this reading: a valid range nearer than the camera sees."""
    return bool(reading.status == "ok" and math.isfinite(reading.range_m)
                and min_range_m <= reading.range_m < min_camera_range_m)


def fuse_tof(hm: HeightMap, reading: RangeReading, *, T_body_tof: np.ndarray, fov_deg: float = 25.0,
             min_camera_range_m: float = 0.35, min_range_m: float = 0.05, max_step_m: float = 0.06) -> HeightMap:
    """Mark the ToF beam's footprint as obstacle when the reading is nearer than the camera can see.

    Parameters
    ----------
    hm : HeightMap
        With ``elevation`` (and optionally ``unknown``, ``tof_obstacle``) layers, in the body frame.
    reading : RangeReading
        The VL53L0X reading; anything but ``status == "ok"`` changes nothing.
    T_body_tof : ndarray, shape (4, 4)
        Pose of the sensor in the map's frame; the beam is its +x axis.
    fov_deg : float
        Full cone angle [deg] (VL53L0X ~25 deg).
    min_camera_range_m : float
        Readings at or beyond this are left to the camera.
    min_range_m : float
        The sensor's own minimum range (nearer readings are noise).
    max_step_m : float
        For recomputing ``walls`` / ``walkable`` with the new obstacles.

    Returns
    -------
    HeightMap
        With ``tof_obstacle`` set (OR-ed with any earlier one) and ``walls`` / ``walkable`` /
        ``unknown`` recomputed; ``meta["tof"]`` records what was done.
    """
    if not isinstance(reading, RangeReading):
        raise InvalidInput(f"reading must be a RangeReading, got {type(reading).__name__}")
    prev = hm["tof_obstacle"] if "tof_obstacle" in hm else np.zeros(hm.shape, bool)
    used = tof_reading_used(reading, min_camera_range_m=min_camera_range_m, min_range_m=min_range_m)
    tof = prev.copy()
    if used:
        tof |= tof_footprint(hm.shape, hm.resolution, hm.origin, float(reading.range_m), T_body_tof, fov_deg=fov_deg)
    unknown = hm["unknown"] if "unknown" in hm else None
    if unknown is not None:
        unknown = unknown & ~tof  # the ToF saw it: it is an obstacle, not unknown
    layers = walls_map(hm["elevation"], max_step_m=max_step_m, unknown=unknown, extra_obstacles=tof)
    if unknown is not None:
        layers["unknown"] = unknown
        layers["walkable"] = ~layers["walls"] & ~unknown
    out = hm.with_layers(tof_obstacle=tof, **layers)
    out.meta.setdefault("tof", []).append({"range_m": float(reading.range_m), "status": reading.status,
                                           "used": bool(used)})
    return out
