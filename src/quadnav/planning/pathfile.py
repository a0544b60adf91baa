"""The ``PATH.json`` document written by ``quadnav plan`` and read by the gait tool.

Schema ``quadnav.path/1``. Stable keys (consumers may rely on them):

``schema``        ``"quadnav.path/1"``
``status``        a :class:`~quadnav.types.PlanStatus` value (``"SUCCESS"``, ``"NO_PATH"``, ...)
``frame``         frame of every coordinate (the map's frame, e.g. ``"body"``)
``waypoints``     ``[[x, y], ...]`` metric centres of the grid path [m], start first
``simplified``    ``[[x, y], ...]`` the RDP-simplified (and refined) polyline [m]
``bezier``        ``[[[x, y], [x, y], [x, y]], ...]`` start, control and end point of each
                  quadratic segment [m]; segment ``s`` ends where ``s+1`` starts; empty when
                  there is no path

Further keys (informative): ``message``, ``mode``, ``start``, ``goal`` (null in exploration),
``explore``, ``goal_cell``, ``cells``, ``length_m`` (grid path), ``curve_length_m``,
``min_clearance_m``, ``terrain_cost_m``, ``cost``, ``cost_terms``, ``expansions``, ``check``
(the footprint check report), ``timings_s``, ``map`` (resolution, origin, shape).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from quadnav.errors import InvalidInput
from quadnav.types import BezierPath, CostMap

__all__ = ["SCHEMA", "path_to_dict", "write_path_json", "read_path_json", "bezier_from_dict"]

SCHEMA = "quadnav.path/1"


def _num(v: float) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def _clean(o: Any) -> Any:
    """Replace non-finite floats by None (strict JSON) recursively."""
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, (float, np.floating)):
        return _num(o)
    return o


def path_to_dict(plan, costmap: CostMap, *, start_xy, goal_xy=None, timings_s: dict[str, float] | None = None
                 ) -> dict[str, Any]:
    """The JSON document of a :class:`~quadnav.planning.planner.PathPlan`."""
    res, simplified, bz, chk = plan
    return {
        "schema": SCHEMA,
        "status": str(res.status),
        "message": res.message,
        "frame": costmap.frame,
        "mode": res.mode,
        "start": [float(v) for v in start_xy],
        "goal": None if goal_xy is None else [float(v) for v in goal_xy],
        "explore": goal_xy is None,
        "goal_cell": None if res.goal_cell is None else [int(v) for v in res.goal_cell],
        "waypoints": np.asarray(res.waypoints, float).tolist(),
        "cells": np.asarray(res.cells, int).tolist(),
        "simplified": np.asarray(simplified, float).tolist(),
        "bezier": [] if bz is None else bz.control_points.tolist(),
        "length_m": _num(res.length_m),
        "curve_length_m": None if bz is None else _num(bz.length_m),
        "min_clearance_m": _num(res.min_clearance_m),
        "terrain_cost_m": _num(res.terrain_cost_m),
        "cost": _num(res.cost),
        "cost_terms": {k: _num(v) for k, v in res.cost_terms.items()},
        "expansions": int(res.expansions),
        "check": None if chk is None else _clean(chk.to_dict()),
        "timings_s": {k: float(v) for k, v in (timings_s or {}).items()},
        "map": {"resolution": costmap.resolution, "origin": list(costmap.origin), "shape": list(costmap.shape)},
    }


def write_path_json(path: str | Path, doc: dict[str, Any]) -> Path:
    """Write a path document (creates parent folders)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_clean(doc), allow_nan=False) + "\n", encoding="utf-8")
    return path


def read_path_json(path: str | Path) -> dict[str, Any]:
    """Read and validate a path document; raises InvalidInput when it is not one."""
    path = Path(path)
    if not path.is_file():
        raise InvalidInput(f"{path}: no such path file")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InvalidInput(f"{path}: not JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        raise InvalidInput(f"{path}: not a {SCHEMA} document")
    for key in ("status", "frame", "waypoints", "simplified", "bezier"):
        if key not in doc:
            raise InvalidInput(f"{path}: missing key {key!r}")
    return doc


def bezier_from_dict(doc: dict[str, Any]) -> BezierPath | None:
    """The :class:`~quadnav.types.BezierPath` of a path document (None when it has no curve)."""
    if not doc.get("bezier"):
        return None
    return BezierPath(np.asarray(doc["bezier"], dtype=np.float64), doc.get("frame", "body"))
