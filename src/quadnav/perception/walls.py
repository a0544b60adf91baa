"""Walls and walkability (paper 4.4.3, end; DESIGN.md section 4).

"If the difference between a cell and a neighbouring cell is greater than a set threshold, the
boundary is considered an obstacle, and unwalkable. Finally, all areas outside of the robot's
view are considered as unwalkable."

A boundary belongs to the *higher* of its two cells: the top edge of a 5 cm step is a wall,
the floor in front of it is not (so the planner can walk up to it). Differences are taken
between 4-neighbours whose elevations are both known. Unknown cells (never seen or shadowed)
are unwalkable but are not walls, so a planner can tell "blocked" from "not seen".
"""

from __future__ import annotations

import math

import numpy as np

from quadnav.errors import InvalidInput

__all__ = ["walls_map"]


def walls_map(elevation: np.ndarray, *, max_step_m: float = 0.06, unknown: np.ndarray | None = None,
              extra_obstacles: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Walls, unknown and walkable layers of a height map.

    Parameters
    ----------
    elevation : ndarray, shape (nx, ny), float
        Height above the floor [m]; NaN unknown.
    max_step_m : float
        The robot's maximum step height [m]; a larger 4-neighbour difference is a wall.
    unknown : ndarray, shape (nx, ny), bool, optional
        Cells not seen (or shadowed); default ``isnan(elevation)``.
    extra_obstacles : ndarray, shape (nx, ny), bool, optional
        Further obstacle cells (e.g. the time-of-flight beam); they count as walls.

    Returns
    -------
    dict
        ``walls`` (bool), ``unknown`` (bool), ``walkable`` (bool: known, not a wall).
    """
    e = np.asarray(elevation)
    if e.ndim != 2 or 0 in e.shape or not np.issubdtype(e.dtype, np.floating):
        raise InvalidInput(f"elevation must be a non-empty 2-D float array, got {e.dtype} {e.shape}")
    if not (math.isfinite(max_step_m) and max_step_m > 0):
        raise InvalidInput(f"max_step_m must be positive, got {max_step_m}")
    if unknown is None:
        unknown = ~np.isfinite(e)
    elif np.asarray(unknown).shape != e.shape:
        raise InvalidInput(f"unknown has shape {np.asarray(unknown).shape}, expected {e.shape}")
    unknown = np.asarray(unknown, bool) | ~np.isfinite(e)
    # A shadowed cell carries its occluder's height but was not seen: a step to it is the edge of
    # a shadow, not a wall (such phantom walls, recalled by later scans, closed real corridors).
    e = np.where(unknown, np.nan, e)
    walls = np.zeros(e.shape, bool)
    with np.errstate(invalid="ignore"):
        for axis in (0, 1):
            a = e[:-1, :] if axis == 0 else e[:, :-1]
            b = e[1:, :] if axis == 0 else e[:, 1:]
            diff = b - a  # NaN where either is unknown -> comparisons False
            up = diff > max_step_m  # b is the higher cell
            down = diff < -max_step_m  # a is the higher cell
            if axis == 0:
                walls[1:, :] |= up
                walls[:-1, :] |= down
            else:
                walls[:, 1:] |= up
                walls[:, :-1] |= down
    if extra_obstacles is not None:
        x = np.asarray(extra_obstacles, bool)
        if x.shape != e.shape:
            raise InvalidInput(f"extra_obstacles has shape {x.shape}, expected {e.shape}")
        walls |= x
    walkable = ~walls & ~unknown
    return {"walls": walls, "unknown": unknown, "walkable": walkable}
