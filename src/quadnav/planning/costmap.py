"""Cost map from a height map (paper 4.5, first paragraph).

The paper "expands the unwalkable areas by half of the robot's walking width" so that the
planner can treat the robot as a point. quadnav does this with an exact Euclidean distance
transform (:func:`scipy.ndimage.distance_transform_edt`) and keeps the distance itself as the
``clearance`` layer (the paper's per-cell obstacle distance ``D_i``, its Figure 21), plus a
Nav2-style soft penalty for the ``additive`` planner mode.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from quadnav.errors import InvalidInput
from quadnav.types import CostMap, HeightMap

__all__ = ["build_costmap", "lethal_mask", "inflation_penalty"]


def _bool_layer(hm: HeightMap, name: str) -> np.ndarray | None:
    if name not in hm:
        return None
    a = np.asarray(hm[name])
    if a.dtype != bool:
        if not np.issubdtype(a.dtype, np.number):
            raise InvalidInput(f"height map layer {name!r} must be boolean, got dtype {a.dtype}")
        a = np.nan_to_num(a.astype(np.float64), nan=0.0) != 0
    return a


def lethal_mask(heightmap: HeightMap, *, unknown_is_lethal: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Unwalkable cells of a height map, before inflation.

    Lethal = ``walls`` ∪ ``tof_obstacle`` ∪ ¬``walkable`` (when those layers exist) ∪ unknown,
    where unknown = ``unknown`` layer ∪ NaN ``elevation`` ∪ ¬``observed`` (out of view, when an
    ``observed`` layer exists). Without a ``walkable`` layer walkability is derived from the
    other layers only.

    Parameters
    ----------
    heightmap : HeightMap
        Needs at least one of ``elevation``, ``walls``, ``walkable``, ``unknown``.
    unknown_is_lethal : bool
        The paper treats unknown and out-of-view cells as unwalkable (default). With False they
        are planned through (an optimistic explorer); they stay marked in the returned mask.

    Returns
    -------
    lethal : ndarray, shape (nx, ny), bool
    unknown : ndarray, shape (nx, ny), bool
        Cells that are unknown or out of view (kept separate from real obstacles).
    """
    if not isinstance(heightmap, HeightMap):
        raise InvalidInput(f"expected a HeightMap, got {type(heightmap).__name__}")
    known = {"elevation", "walls", "walkable", "unknown"}
    if not known & set(heightmap.layers):
        raise InvalidInput(f"height map needs one of the layers {sorted(known)}; it has {sorted(heightmap.layers)}")
    shape = heightmap.shape
    unknown = np.zeros(shape, bool)
    if "elevation" in heightmap:
        elev = np.asarray(heightmap["elevation"])
        if not np.issubdtype(elev.dtype, np.floating):
            raise InvalidInput(f"elevation layer must be floating point, got {elev.dtype}")
        if np.isinf(elev).any():
            raise InvalidInput("elevation layer contains +-inf; use NaN for unknown cells")
        unknown |= np.isnan(elev)
    for name in ("unknown",):
        layer = _bool_layer(heightmap, name)
        if layer is not None:
            unknown |= layer
    observed = _bool_layer(heightmap, "observed")
    if observed is not None:
        unknown |= ~observed
    obstacle = np.zeros(shape, bool)
    for name in ("walls", "tof_obstacle"):
        layer = _bool_layer(heightmap, name)
        if layer is not None:
            obstacle |= layer
    walkable = _bool_layer(heightmap, "walkable")
    if walkable is not None:
        # A cell perception calls unwalkable but not unknown is an obstacle.
        obstacle |= ~walkable & ~unknown
    lethal = obstacle | unknown if unknown_is_lethal else obstacle
    return lethal, unknown


def inflation_penalty(clearance: np.ndarray, *, robot_half_width_m: float, inflation_radius_m: float,
                      cost_scaling_factor: float) -> np.ndarray:
    """Nav2-style soft penalty in [0, 1] from a clearance layer.

    ``penalty = exp(-cost_scaling_factor * (clearance - robot_half_width_m))`` for
    ``robot_half_width_m < clearance <= inflation_radius_m``, 1 at or inside the inscribed radius,
    0 beyond the inflation radius (Nav2 scales the same curve by 252).

    Parameters
    ----------
    clearance : ndarray, shape (nx, ny)
        Distance to the nearest lethal cell [m].

    Returns
    -------
    ndarray, shape (nx, ny), float32
    """
    cl = np.asarray(clearance, dtype=np.float64)
    pen = np.exp(-cost_scaling_factor * np.maximum(cl - robot_half_width_m, 0.0))
    pen[cl > inflation_radius_m] = 0.0
    return pen.astype(np.float32)


def build_costmap(heightmap: HeightMap, *, robot_half_width_m: float = 0.15, inflation_radius_m: float = 0.55,
                  cost_scaling_factor: float = 3.0, unknown_is_lethal: bool = True,
                  known_free_xy=None, known_free_radius_m: float = 0.0) -> CostMap:
    """Planning cost map from a height map.

    Parameters
    ----------
    heightmap : HeightMap
        Row ``i`` <-> x, column ``j`` <-> y (see :mod:`quadnav.conventions`).
    robot_half_width_m : float
        Half the robot's walking width [m]. Cells whose centre is within this distance of a
        lethal cell's centre are ``inflated`` and never entered by the planner (paper 4.5).
    inflation_radius_m : float
        Extent of the soft ``penalty`` [m] (Nav2's ``inflation_radius``); >= robot_half_width_m.
    cost_scaling_factor : float
        Decay rate of the penalty [1/m] (Nav2's ``cost_scaling_factor``).
    unknown_is_lethal : bool
        See :func:`lethal_mask`.
    known_free_xy : (float, float), optional
        Centre [m] of a disc known to be walkable although unseen: the robot stands there
        (its own cell and the camera's near-field blind zone are never observed).
    known_free_radius_m : float
        Radius of that disc [m]; unknown cells (not walls / ToF obstacles) whose centre lies
        within it are treated as free. 0 (default, the paper's rule) disables it.

    Returns
    -------
    CostMap
        ``lethal``, ``inflated``, ``clearance`` (float32 metres, centre-to-centre distance to the
        nearest lethal cell; lethal cells have 0; a map without any lethal cell gets the map's
        diagonal everywhere so that clearance stays finite), ``penalty``, ``unknown`` and
        ``elevation`` (NaN replaced by 0) on the height map's grid.

    Raises
    ------
    InvalidInput
        Non-positive/ non-finite radii, ``inflation_radius_m < robot_half_width_m``, a map without
        usable layers, or a map in which every cell is lethal (e.g. all-NaN elevation).
    """
    for name, v in (("robot_half_width_m", robot_half_width_m), ("inflation_radius_m", inflation_radius_m),
                    ("cost_scaling_factor", cost_scaling_factor)):
        if not (np.isfinite(v) and v >= 0):
            raise InvalidInput(f"{name} must be finite and >= 0, got {v}")
    if inflation_radius_m < robot_half_width_m:
        raise InvalidInput(f"inflation_radius_m ({inflation_radius_m}) must be >= robot_half_width_m "
                           f"({robot_half_width_m})")
    lethal, unknown = lethal_mask(heightmap, unknown_is_lethal=unknown_is_lethal)
    if not (np.isfinite(known_free_radius_m) and known_free_radius_m >= 0):
        raise InvalidInput(f"known_free_radius_m must be finite and >= 0, got {known_free_radius_m}")
    if known_free_xy is not None and known_free_radius_m > 0:
        c = np.asarray(known_free_xy, dtype=np.float64)
        if c.shape != (2,) or not np.all(np.isfinite(c)):
            raise InvalidInput(f"known_free_xy must be 2 finite numbers, got {known_free_xy!r}")
        xs, ys = heightmap.cell_centers()
        disc = np.hypot(xs[:, None] - c[0], ys[None, :] - c[1]) <= known_free_radius_m
        obstacle, _ = lethal_mask(heightmap, unknown_is_lethal=False)
        clear = disc & unknown & ~obstacle  # real obstacles stay, only "unseen" is cleared
        lethal = lethal & ~clear
        unknown = unknown & ~clear
    if lethal.all():
        raise InvalidInput("every cell of the height map is unwalkable (all unknown / NaN or walls)")
    res = float(heightmap.resolution)
    nx, ny = lethal.shape
    if lethal.any():
        clearance = ndimage.distance_transform_edt(~lethal, sampling=res)
    else:
        clearance = np.full(lethal.shape, res * float(np.hypot(nx, ny)))
    clearance = clearance.astype(np.float32)
    # Compare in float32 like the stored layer, so inflated == (clearance <= r) holds exactly.
    inflated = clearance <= np.float32(robot_half_width_m)
    penalty = inflation_penalty(clearance, robot_half_width_m=robot_half_width_m,
                                inflation_radius_m=inflation_radius_m, cost_scaling_factor=cost_scaling_factor)
    if "elevation" in heightmap:
        elevation = np.nan_to_num(np.asarray(heightmap["elevation"], dtype=np.float32), nan=0.0)
    else:
        elevation = np.zeros(lethal.shape, np.float32)
    return CostMap(lethal=lethal, inflated=inflated, clearance=clearance, elevation=elevation, resolution=res,
                   origin=heightmap.origin, inflation_radius_m=float(inflation_radius_m), frame=heightmap.frame,
                   unknown=unknown, penalty=penalty, robot_half_width_m=float(robot_half_width_m))
