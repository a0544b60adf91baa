"""World files: courses of boxes, stairs and ramps, validated and turned into MuJoCo terrain.

A world file is TOML (see ``examples/worlds/`` and :func:`parse_world` for the schema). Angles
are degrees in the file (keys ``yaw``, ``angle``, the third value of ``robot.start``) and
radians in memory (fields ending ``_rad``). Everything is in the ``world`` frame: x, y on the
floor, z up, the floor at z = 0.

Every stair step, ramp incline and box becomes one oriented box (a :class:`Solid`). The same
list of solids builds the MuJoCo geoms (:func:`world_to_spec`), the analytic terrain height
(:meth:`World.height_at`) and the footprints (:meth:`World.obstacle_polygons`), so the
simulation and the ground truth cannot disagree.

Geom naming (for evaluators and ray casts): the floor is ``floor``; walkable terrain (stair
steps, landings, ramps) is ``terrain_*``; obstacles (boxes) are ``obs_*``. All of them are in
geom group :data:`TERRAIN_GROUP`, so a ray cast selecting only that group never sees the robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import shapely
from shapely.geometry import Polygon

from quadnav._toml import read_toml
from quadnav.errors import InvalidWorld

__all__ = [
    "TERRAIN_GROUP",
    "ROBOT_FOOTPRINT_M",
    "widest_corridor_m",
    "random_course_bounds",
    "Floor",
    "RobotStart",
    "Goal",
    "Box",
    "Stairs",
    "Ramp",
    "Solid",
    "World",
    "load_world",
    "parse_world",
    "world_to_dict",
    "world_to_toml",
    "world_to_spec",
    "random_world",
    "occupancy_grid",
    "feasible_route",
]

#: MuJoCo geom group holding the floor, terrain and obstacles (ray casts select it).
TERRAIN_GROUP: int = 1

#: Footprint (length, width) [m] of the robot used to validate the start pose: a SpotMicro-sized
#: body with its legs (the start may not overlap an obstacle).
ROBOT_FOOTPRINT_M: tuple[float, float] = (0.40, 0.30)

_FLOOR_RGBA = (0.62, 0.60, 0.56, 1.0)
_BOX_RGBA = (0.72, 0.52, 0.30, 1.0)  # cardboard
_STAIRS_RGBA = (0.55, 0.60, 0.68, 1.0)
_RAMP_RGBA = (0.50, 0.64, 0.50, 1.0)


# --------------------------------------------------------------------------------------------
# Dataclasses
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Floor:
    """The floor plane at z = 0.

    Parameters
    ----------
    friction : float
        Sliding friction coefficient (MuJoCo ``friction[0]``), also used for terrain and boxes.
    half_size : tuple of float
        Half extents (x, y) [m] of the floor around the origin; rays beyond it see nothing.
    rgba : tuple of float
        Colour (0-1).
    """

    friction: float = 0.9
    half_size: tuple[float, float] = (25.0, 25.0)
    rgba: tuple[float, float, float, float] = _FLOOR_RGBA


@dataclass(frozen=True)
class RobotStart:
    """Start pose of the robot: position (x, y) [m] on the floor and heading ``yaw_rad``."""

    x: float = 0.0
    y: float = 0.0
    yaw_rad: float = 0.0


@dataclass(frozen=True)
class Goal:
    """Navigation goal: a position with a tolerance, or ``explore`` (walk toward unexplored space).

    Parameters
    ----------
    position : tuple of float or None
        Goal (x, y) [m] in the world frame; None when ``explore``.
    tolerance : float
        Distance [m] within which the goal counts as reached.
    explore : bool
        True for an exploration run without a fixed goal.
    """

    position: tuple[float, float] | None = None
    tolerance: float = 0.3
    explore: bool = False


@dataclass(frozen=True)
class Box:
    """An obstacle: a box standing on the floor (or on ``base_z``).

    Parameters
    ----------
    center : tuple of float
        (x, y) [m] of its centre.
    size : tuple of float
        Full extent (along its own x, along its own y, height) [m].
    yaw_rad : float
        Rotation about z [rad].
    base_z : float
        Height of its bottom face [m].
    rgba : tuple of float
        Colour (0-1).
    """

    center: tuple[float, float]
    size: tuple[float, float, float]
    yaw_rad: float = 0.0
    base_z: float = 0.0
    rgba: tuple[float, float, float, float] = _BOX_RGBA


@dataclass(frozen=True)
class Stairs:
    """A flight of steps going up along ``yaw_rad``, then a flat landing (and optionally down).

    Along the flight axis ``s`` (from ``start``): step ``k`` (0-based) covers
    ``[k*run, (k+1)*run)`` at height ``(k+1)*rise``; the landing follows at the top height for
    ``top_length``. With ``down`` a mirrored flight descends after the landing. Every step is
    a solid block down to the floor.

    Parameters
    ----------
    start : tuple of float
        (x, y) [m] of the foot of the first step, on the flight's centre line.
    yaw_rad : float
        Direction of ascent [rad].
    steps : int
        Number of risers going up.
    rise, run, width, top_length : float
        Step height, step depth, flight width and landing length [m].
    down : bool
        Add a descending flight after the landing.
    rgba : tuple of float
        Colour (0-1).
    """

    start: tuple[float, float]
    yaw_rad: float = 0.0
    steps: int = 3
    rise: float = 0.08
    run: float = 0.25
    width: float = 1.0
    top_length: float = 1.0
    down: bool = False
    rgba: tuple[float, float, float, float] = _STAIRS_RGBA

    @property
    def total_length(self) -> float:
        """Length [m] of the whole flight along its axis."""
        return self.steps * self.run * (2 if self.down else 1) + self.top_length

    @property
    def top_height(self) -> float:
        """Height [m] of the landing."""
        return self.steps * self.rise


@dataclass(frozen=True)
class Ramp:
    """An incline going up along ``yaw_rad`` from the floor, then a flat top.

    Parameters
    ----------
    start : tuple of float
        (x, y) [m] of the foot of the incline, on its centre line.
    yaw_rad : float
        Direction of ascent [rad].
    length : float
        Horizontal length of the incline [m].
    width : float
        Width [m].
    angle_rad : float
        Incline angle [rad].
    top_length : float
        Length [m] of the flat top after the incline (0 for none).
    rgba : tuple of float
        Colour (0-1).
    """

    start: tuple[float, float]
    yaw_rad: float = 0.0
    length: float = 1.0
    width: float = 0.8
    angle_rad: float = math.radians(16.0)
    top_length: float = 0.5
    rgba: tuple[float, float, float, float] = _RAMP_RGBA

    @property
    def top_height(self) -> float:
        """Height [m] of the top of the incline."""
        return self.length * math.tan(self.angle_rad)


@dataclass(frozen=True)
class Solid:
    """One oriented box of the world (a stair step, a ramp slab, an obstacle).

    Its orientation is ``Rz(yaw_rad) @ Ry(pitch_rad)``; ``half_size`` is along its own axes.

    Parameters
    ----------
    name : str
        MuJoCo geom name (``obs_*`` or ``terrain_*``).
    kind : str
        ``"obstacle"`` or ``"terrain"``.
    center : tuple of float
        (x, y, z) [m].
    half_size : tuple of float
        Half extents [m].
    yaw_rad, pitch_rad : float
        Orientation [rad].
    rgba : tuple of float
        Colour (0-1).
    """

    name: str
    kind: str
    center: tuple[float, float, float]
    half_size: tuple[float, float, float]
    yaw_rad: float = 0.0
    pitch_rad: float = 0.0
    rgba: tuple[float, float, float, float] = _BOX_RGBA

    def rotation(self) -> np.ndarray:
        """3x3 rotation of the box axes in the world frame."""
        cy, sy = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        cp, sp = math.cos(self.pitch_rad), math.sin(self.pitch_rad)
        Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
        Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
        return Rz @ Ry

    def top_at(self, xy: np.ndarray) -> np.ndarray:
        """Highest z [m] of the box above each (N, 2) point; -inf where the vertical misses it.

        The box is the intersection of six half-spaces ``n . (p - c) <= h``. On the vertical
        line through (x, y), faces with ``n_z > 0`` bound z from above, faces with
        ``n_z < 0`` from below, vertical faces decide whether the line meets the box at all.
        """
        xy = np.asarray(xy, dtype=np.float64)
        R = self.rotation()
        c = np.asarray(self.center)
        upper = np.full(len(xy), np.inf)
        lower = np.full(len(xy), -np.inf)
        inside = np.ones(len(xy), dtype=bool)
        for k in range(3):
            for sign in (1.0, -1.0):
                n = sign * R[:, k]
                rhs = self.half_size[k] + n @ c - xy @ n[:2]
                if n[2] > 1e-9:
                    upper = np.minimum(upper, rhs / n[2])
                elif n[2] < -1e-9:
                    lower = np.maximum(lower, rhs / n[2])
                else:
                    inside &= rhs >= -1e-12
        hit = inside & (upper >= lower)
        return np.where(hit, upper, -np.inf)

    def footprint(self) -> Polygon:
        """The box's outline projected on the floor (a shapely polygon)."""
        R = self.rotation()
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
        corners = np.asarray(self.center) + (signs * np.asarray(self.half_size)) @ R.T
        return shapely.convex_hull(shapely.MultiPoint(corners[:, :2]))


@dataclass(frozen=True)
class World:
    """A course: floor, robot start, goal and the objects on the floor.

    Parameters
    ----------
    name : str
        Short name of the course.
    floor : Floor
    robot : RobotStart
    goal : Goal
    boxes, stairs, ramps : tuple
        The objects, in file order.
    source : str
        Where the world came from (file path, ``random_world(seed=...)``, ...), for messages.
    description : str
        Free text.
    """

    name: str
    floor: Floor = field(default_factory=Floor)
    robot: RobotStart = field(default_factory=RobotStart)
    goal: Goal = field(default_factory=lambda: Goal(position=(3.0, 0.0)))
    boxes: tuple[Box, ...] = ()
    stairs: tuple[Stairs, ...] = ()
    ramps: tuple[Ramp, ...] = ()
    source: str = "<world>"
    description: str = ""

    def solids(self) -> tuple[Solid, ...]:
        """Every box, stair step and ramp slab of the world as oriented boxes."""
        out: list[Solid] = []
        for i, b in enumerate(self.boxes):
            sx, sy, sz = b.size
            out.append(Solid(f"obs_box{i}", "obstacle", (b.center[0], b.center[1], b.base_z + sz / 2),
                             (sx / 2, sy / 2, sz / 2), b.yaw_rad, 0.0, b.rgba))
        for i, st in enumerate(self.stairs):
            out.extend(_stairs_solids(i, st))
        for i, r in enumerate(self.ramps):
            out.extend(_ramp_solids(i, r))
        return tuple(out)

    def height_at(self, xy: np.ndarray) -> np.ndarray:
        """Analytic height [m] of the highest surface above each point (ground truth).

        Parameters
        ----------
        xy : array_like, shape (N, 2) or (2,)
            Points in the world frame [m].

        Returns
        -------
        ndarray, shape (N,), float64
            0 on the floor, the top of a box, step or ramp where there is one; NaN beyond the
            floor's extent.
        """
        xy = np.asarray(xy, dtype=np.float64)
        single = xy.ndim == 1
        xy = np.atleast_2d(xy)
        if xy.ndim != 2 or xy.shape[1] != 2:
            raise InvalidWorld(f"height_at expects points of shape (N, 2), got {np.shape(xy)}")
        h = np.zeros(len(xy))
        for s in self.solids():
            h = np.maximum(h, s.top_at(xy))
        hx, hy = self.floor.half_size
        h[(np.abs(xy[:, 0]) > hx) | (np.abs(xy[:, 1]) > hy)] = np.nan
        return h[:1] if single else h

    def obstacle_polygons(self) -> list[Polygon]:
        """Footprints of the obstacles (boxes), in file order (shapely polygons, world x, y [m])."""
        return [s.footprint() for s in self.solids() if s.kind == "obstacle"]

    def terrain_polygons(self) -> list[Polygon]:
        """Footprints of each stairs flight then each ramp (incline + top), in file order."""
        out = []
        for st in self.stairs:
            out.append(_strip_polygon(st.start, st.yaw_rad, st.total_length, st.width))
        for r in self.ramps:
            out.append(_strip_polygon(r.start, r.yaw_rad, r.length + r.top_length, r.width))
        return out

    def start_footprint(self) -> Polygon:
        """The robot's footprint at its start pose (:data:`ROBOT_FOOTPRINT_M`)."""
        L, W = ROBOT_FOOTPRINT_M
        c, s = math.cos(self.robot.yaw_rad), math.sin(self.robot.yaw_rad)
        pts = [(self.robot.x + c * dx - s * dy, self.robot.y + s * dx + c * dy)
               for dx, dy in ((-L / 2, -W / 2), (L / 2, -W / 2), (L / 2, W / 2), (-L / 2, W / 2))]
        return Polygon(pts)

    def bounds(self, margin: float = 0.0) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) [m] enclosing start, goal and every object, plus ``margin``."""
        pts = [(self.robot.x, self.robot.y)]
        if self.goal.position is not None:
            pts.append(self.goal.position)
        geoms = [shapely.MultiPoint(pts), *self.obstacle_polygons(), *self.terrain_polygons()]
        xmin, ymin, xmax, ymax = shapely.union_all(geoms).bounds
        return (xmin - margin, ymin - margin, xmax + margin, ymax + margin)


def _strip_polygon(start: tuple[float, float], yaw: float, length: float, width: float) -> Polygon:
    u = np.array([math.cos(yaw), math.sin(yaw)])
    w = np.array([-u[1], u[0]])
    p0 = np.asarray(start, dtype=np.float64)
    pts = [p0 - w * width / 2, p0 + u * length - w * width / 2, p0 + u * length + w * width / 2,
           p0 + w * width / 2]
    return Polygon([tuple(p) for p in pts])


def _stairs_solids(i: int, st: Stairs) -> list[Solid]:
    """Step blocks of a flight: (s0, s1, height) intervals along the axis, then boxes."""
    n, run = st.steps, st.run
    top_end = n * run + st.top_length + (run if st.down else 0.0)  # landing merges its neighbours
    spans = [(k * run, (k + 1) * run, (k + 1) * st.rise) for k in range(n - 1)]
    spans.append(((n - 1) * run, top_end, n * st.rise))
    if st.down:
        for j in range(1, n):
            s0 = top_end + (j - 1) * run
            spans.append((s0, s0 + run, (n - j) * st.rise))
    u = np.array([math.cos(st.yaw_rad), math.sin(st.yaw_rad)])
    out = []
    for k, (s0, s1, h) in enumerate(spans):
        c = np.asarray(st.start) + u * (s0 + s1) / 2
        out.append(Solid(f"terrain_stairs{i}_step{k}", "terrain", (float(c[0]), float(c[1]), h / 2),
                         ((s1 - s0) / 2, st.width / 2, h / 2), st.yaw_rad, 0.0, st.rgba))
    return out


def _ramp_solids(i: int, r: Ramp) -> list[Solid]:
    """A slab tilted by the ramp angle, thick enough that its underside stays below the floor."""
    a, L = r.angle_rad, r.length
    t = max(L * math.sin(a) + 0.01, 0.02)
    s_c = L / 2 + (t / 2) * math.sin(a)
    z_c = (L / 2) * math.tan(a) - (t / 2) * math.cos(a)
    u = np.array([math.cos(r.yaw_rad), math.sin(r.yaw_rad)])
    c = np.asarray(r.start) + u * s_c
    out = [Solid(f"terrain_ramp{i}_incline", "terrain", (float(c[0]), float(c[1]), z_c),
                 (L / (2 * math.cos(a)), r.width / 2, t / 2), r.yaw_rad, -a, r.rgba)]
    if r.top_length > 0:
        h = r.top_height
        c = np.asarray(r.start) + u * (L + r.top_length / 2)
        out.append(Solid(f"terrain_ramp{i}_top", "terrain", (float(c[0]), float(c[1]), h / 2),
                         (r.top_length / 2, r.width / 2, h / 2), r.yaw_rad, 0.0, r.rgba))
    return out


# --------------------------------------------------------------------------------------------
# Parsing and validation
# --------------------------------------------------------------------------------------------


class _Reader:
    """Typed access to one TOML table with messages that name the file and the key."""

    def __init__(self, data: Any, where: str, source: str, known: set[str]):
        self.source = source
        self.where = where
        if not isinstance(data, dict):
            self.fail(f"{where}: expected a table, got {type(data).__name__} {data!r}")
        unknown = sorted(set(data) - known)
        if unknown:
            prefix = f"{where}." if where else ""
            self.fail(f"{prefix}{unknown[0]}: unknown key (known keys: {', '.join(sorted(known))})")
        self.data = data

    def fail(self, msg: str) -> None:
        raise InvalidWorld(f"{self.source}: {msg}")

    def key(self, k: str) -> str:
        return f"{self.where}.{k}" if self.where else k

    def number(self, k: str, default: float | None = None, *, positive: bool = False,
               nonneg: bool = False, required: bool = False) -> float:
        if k not in self.data:
            if required or default is None:
                self.fail(f"{self.key(k)}: missing (required)")
            return float(default)  # type: ignore[arg-type]
        v = self.data[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(f"{self.key(k)}: expected a number, got {type(v).__name__} {v!r}")
        if not math.isfinite(v):
            self.fail(f"{self.key(k)}: expected a finite number, got {v!r}")
        if positive and v <= 0:
            self.fail(f"{self.key(k)}: must be positive, got {v!r}")
        if nonneg and v < 0:
            self.fail(f"{self.key(k)}: must not be negative, got {v!r}")
        return float(v)

    def integer(self, k: str, default: int, *, minimum: int = 0) -> int:
        v = self.data.get(k, default)
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(f"{self.key(k)}: expected an integer, got {type(v).__name__} {v!r}")
        if v < minimum:
            self.fail(f"{self.key(k)}: must be at least {minimum}, got {v!r}")
        return int(v)

    def boolean(self, k: str, default: bool) -> bool:
        v = self.data.get(k, default)
        if not isinstance(v, bool):
            self.fail(f"{self.key(k)}: expected true or false, got {type(v).__name__} {v!r}")
        return v

    def string(self, k: str, default: str) -> str:
        v = self.data.get(k, default)
        if not isinstance(v, str):
            self.fail(f"{self.key(k)}: expected a string, got {type(v).__name__} {v!r}")
        return v

    def vector(self, k: str, n: int | tuple[int, ...], default: tuple[float, ...] | None = None, *,
               positive: bool = False, unit: bool = False) -> tuple[float, ...]:
        if k not in self.data:
            if default is None:
                self.fail(f"{self.key(k)}: missing (required)")
            return tuple(default)  # type: ignore[arg-type]
        v = self.data[k]
        sizes = (n,) if isinstance(n, int) else n
        if not isinstance(v, list) or len(v) not in sizes:
            want = " or ".join(str(s) for s in sizes)
            self.fail(f"{self.key(k)}: expected a list of {want} numbers, got {v!r}")
        for x in v:
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                self.fail(f"{self.key(k)}: expected finite numbers, got {v!r}")
        if positive and any(x <= 0 for x in v):
            self.fail(f"{self.key(k)}: every value must be positive, got {v!r}")
        if unit and any(x < 0 or x > 1 for x in v):
            self.fail(f"{self.key(k)}: colour components must be in [0, 1], got {v!r}")
        return tuple(float(x) for x in v)

    def color(self, default: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        c = self.vector("color", (3, 4), default, unit=True)
        return (c[0], c[1], c[2], c[3] if len(c) == 4 else 1.0)


def _array_of_tables(data: dict[str, Any], key: str, source: str) -> list[Any]:
    v = data.get(key, [])
    if not isinstance(v, list):
        raise InvalidWorld(f"{source}: {key}: expected an array of tables ([[{key}]]), got {type(v).__name__}")
    return v


def parse_world(data: dict[str, Any], *, source: str = "<dict>") -> World:
    """Build and validate a :class:`World` from the contents of a world file.

    Schema (all lengths in metres, angles in degrees; ``color`` is an optional RGB(A) list in
    [0, 1] on floor, boxes, stairs and ramps)::

        name = "s-curve"            # optional (default: the file's stem)
        description = "..."         # optional
        [floor]                     # optional: friction = 0.9, half_size = [25, 25]
        [robot]   start = [x, y, yaw_deg]
        [goal]    position = [x, y]  (or explore = true)   tolerance = 0.3
        [[box]]   center = [x, y]  size = [sx, sy, sz]  yaw = 0  base_z = 0
        [[stairs]] start = [x, y]  yaw  steps  rise  run  width  top_length  down = false
        [[ramp]]  start = [x, y]  yaw  length  width  angle  top_length

    Raises
    ------
    InvalidWorld
        On an unknown key, a missing or wrongly typed value, a non-positive size, a ramp
        steeper than 45 deg, a start pose overlapping a box, stairs or ramp, or a goal inside
        a box. The message starts with ``source`` and names the offending key.
    """
    top = _Reader(data, "", source, {"name", "description", "floor", "robot", "goal", "box", "stairs", "ramp"})
    name = top.string("name", Path(source).stem if source and not source.startswith("<") else "world")
    description = top.string("description", "")

    f = _Reader(data.get("floor", {}), "floor", source, {"friction", "half_size", "color"})
    floor = Floor(friction=f.number("friction", 0.9, positive=True),
                  half_size=f.vector("half_size", 2, (25.0, 25.0), positive=True),  # type: ignore[arg-type]
                  rgba=f.color(_FLOOR_RGBA))

    if "robot" not in data:
        top.fail("robot: missing table [robot] with start = [x, y, yaw_deg]")
    r = _Reader(data["robot"], "robot", source, {"start"})
    sx, sy, syaw = r.vector("start", 3)
    robot = RobotStart(sx, sy, math.radians(syaw))

    if "goal" not in data:
        top.fail("goal: missing table [goal] with position = [x, y] or explore = true")
    g = _Reader(data["goal"], "goal", source, {"position", "tolerance", "explore"})
    explore = g.boolean("explore", False)
    tolerance = g.number("tolerance", 0.3, positive=True)
    if explore and "position" in g.data:
        g.fail("goal: give either position or explore = true, not both")
    if not explore and "position" not in g.data:
        g.fail("goal.position: missing (required unless explore = true)")
    goal = Goal(position=None if explore else g.vector("position", 2), tolerance=tolerance,  # type: ignore[arg-type]
                explore=explore)

    boxes = []
    for i, b in enumerate(_array_of_tables(data, "box", source)):
        rb = _Reader(b, f"box[{i}]", source, {"center", "size", "yaw", "base_z", "color"})
        boxes.append(Box(center=rb.vector("center", 2), size=rb.vector("size", 3, positive=True),  # type: ignore[arg-type]
                         yaw_rad=math.radians(rb.number("yaw", 0.0)), base_z=rb.number("base_z", 0.0, nonneg=True),
                         rgba=rb.color(_BOX_RGBA)))

    stairs = []
    for i, s in enumerate(_array_of_tables(data, "stairs", source)):
        rs = _Reader(s, f"stairs[{i}]", source,
                     {"start", "yaw", "steps", "rise", "run", "width", "top_length", "down", "color"})
        stairs.append(Stairs(start=rs.vector("start", 2), yaw_rad=math.radians(rs.number("yaw", 0.0)),  # type: ignore[arg-type]
                             steps=rs.integer("steps", 3, minimum=1), rise=rs.number("rise", 0.08, positive=True),
                             run=rs.number("run", 0.25, positive=True), width=rs.number("width", 1.0, positive=True),
                             top_length=rs.number("top_length", 1.0, nonneg=True), down=rs.boolean("down", False),
                             rgba=rs.color(_STAIRS_RGBA)))

    ramps = []
    for i, s in enumerate(_array_of_tables(data, "ramp", source)):
        rr = _Reader(s, f"ramp[{i}]", source, {"start", "yaw", "length", "width", "angle", "top_length", "color"})
        angle = rr.number("angle", 16.0, positive=True)
        if angle > 45.0:
            rr.fail(f"ramp[{i}].angle: must be at most 45 deg, got {angle!r}")
        ramps.append(Ramp(start=rr.vector("start", 2), yaw_rad=math.radians(rr.number("yaw", 0.0)),  # type: ignore[arg-type]
                          length=rr.number("length", 1.0, positive=True), width=rr.number("width", 0.8, positive=True),
                          angle_rad=math.radians(angle), top_length=rr.number("top_length", 0.5, nonneg=True),
                          rgba=rr.color(_RAMP_RGBA)))

    world = World(name=name, floor=floor, robot=robot, goal=goal, boxes=tuple(boxes), stairs=tuple(stairs),
                  ramps=tuple(ramps), source=source, description=description)
    _check_layout(world)
    return world


def _check_layout(world: World) -> None:
    """Geometric checks: the start is free and on the floor, the goal is not inside a box."""
    src = world.source
    hx, hy = world.floor.half_size
    foot = world.start_footprint()
    fx0, fy0, fx1, fy1 = foot.bounds
    if fx0 < -hx or fx1 > hx or fy0 < -hy or fy1 > hy:
        raise InvalidWorld(f"{src}: robot.start: the robot's footprint leaves the floor (half size {hx} x {hy} m)")
    for i, poly in enumerate(world.obstacle_polygons()):
        if poly.intersects(foot) and world.boxes[i].base_z < 0.30:
            raise InvalidWorld(f"{src}: robot.start: the robot's {ROBOT_FOOTPRINT_M[0]:.2f} x "
                               f"{ROBOT_FOOTPRINT_M[1]:.2f} m footprint at ({world.robot.x}, {world.robot.y}) "
                               f"overlaps box[{i}]")
    n_st = len(world.stairs)
    for i, poly in enumerate(world.terrain_polygons()):
        if poly.intersects(foot):
            what = f"stairs[{i}]" if i < n_st else f"ramp[{i - n_st}]"
            raise InvalidWorld(f"{src}: robot.start: the robot must start on the floor but its footprint "
                               f"overlaps {what}")
    if world.goal.position is not None:
        gx, gy = world.goal.position
        if abs(gx) > hx or abs(gy) > hy:
            raise InvalidWorld(f"{src}: goal.position: ({gx}, {gy}) is off the floor")
        pt = shapely.Point(gx, gy)
        for i, poly in enumerate(world.obstacle_polygons()):
            if poly.contains(pt):
                raise InvalidWorld(f"{src}: goal.position: ({gx}, {gy}) lies inside box[{i}]")


def load_world(path: str | Path) -> World:
    """Read and validate a TOML world file (see :func:`parse_world`).

    Raises
    ------
    InvalidWorld
        If the file is missing, not TOML, or not a valid world; the message names the file.
    """
    data = read_toml(path, missing="no such world file", error=InvalidWorld)
    return parse_world(data, source=str(path))


def world_to_dict(world: World) -> dict[str, Any]:
    """The world as a world-file dict (degrees); :func:`parse_world` reads it back."""

    def rnd(x: float) -> float:
        return round(float(x), 9)

    out: dict[str, Any] = {"name": world.name}
    if world.description:
        out["description"] = world.description
    out["floor"] = {"friction": world.floor.friction, "half_size": list(world.floor.half_size),
                    "color": list(world.floor.rgba)}
    out["robot"] = {"start": [world.robot.x, world.robot.y, rnd(math.degrees(world.robot.yaw_rad))]}
    if world.goal.explore:
        out["goal"] = {"explore": True, "tolerance": world.goal.tolerance}
    else:
        out["goal"] = {"position": list(world.goal.position), "tolerance": world.goal.tolerance}  # type: ignore[arg-type]
    if world.boxes:
        out["box"] = [{"center": list(b.center), "size": list(b.size), "yaw": rnd(math.degrees(b.yaw_rad)),
                       "base_z": b.base_z, "color": list(b.rgba)} for b in world.boxes]
    if world.stairs:
        out["stairs"] = [{"start": list(s.start), "yaw": rnd(math.degrees(s.yaw_rad)), "steps": s.steps,
                          "rise": s.rise, "run": s.run, "width": s.width, "top_length": s.top_length,
                          "down": s.down, "color": list(s.rgba)} for s in world.stairs]
    if world.ramps:
        out["ramp"] = [{"start": list(r.start), "yaw": rnd(math.degrees(r.yaw_rad)), "length": r.length,
                        "width": r.width, "angle": rnd(math.degrees(r.angle_rad)), "top_length": r.top_length,
                        "color": list(r.rgba)} for r in world.ramps]
    return out


def world_to_toml(world: World) -> str:
    """The world as world-file TOML text."""
    import tomli_w

    return tomli_w.dumps(world_to_dict(world))


# --------------------------------------------------------------------------------------------
# MuJoCo terrain
# --------------------------------------------------------------------------------------------


def _quat_yaw_pitch(yaw: float, pitch: float) -> list[float]:
    """Quaternion (w, x, y, z) of ``Rz(yaw) @ Ry(pitch)``."""
    qz = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    qy = np.array([math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0])
    w1, x1, y1, z1 = qz
    w2, x2, y2, z2 = qy
    return [w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2]


def world_to_spec(world: World) -> mujoco.MjSpec:
    """Build the MuJoCo terrain of a world (no robot, no physics options).

    The floor is a plane named ``floor`` with the world's friction; every box, stair step and
    ramp slab is a box geom (``obs_*`` / ``terrain_*``) with the same friction (contacts
    ``solref = 0.01 1``, ``solimp = 0.9 0.95 0.001``, as FACTS.md). All of them are
    in geom group :data:`TERRAIN_GROUP`. The scene has a directional key light, a soft fill
    light, a gentle headlight and a checkered floor material for the viewer; no skybox.

    Returns
    -------
    mujoco.MjSpec
        Compile it with ``spec.compile()``, or add a robot with
        :func:`quadnav.sim.scene.build_model`.
    """
    spec = mujoco.MjSpec()
    spec.modelname = world.name.replace(" ", "_") or "world"
    spec.visual.headlight.ambient = [0.25, 0.25, 0.25]
    spec.visual.headlight.diffuse = [0.35, 0.35, 0.35]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    fr = world.floor.rgba
    tex = spec.add_texture(name="floor_checker", type=mujoco.mjtTexture.mjTEXTURE_2D,
                           builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, width=256, height=256,
                           rgb1=[fr[0], fr[1], fr[2]], rgb2=[fr[0] * 0.85, fr[1] * 0.85, fr[2] * 0.85])
    mat = spec.add_material(name="floor_mat", rgba=list(fr), texrepeat=[1.0, 1.0], texuniform=True)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    wb = spec.worldbody
    key = wb.add_light(name="sun", type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, pos=[0.0, 0.0, 5.0],
                       dir=[0.35, 0.25, -0.9], diffuse=[0.7, 0.7, 0.7], specular=[0.1, 0.1, 0.1])
    key.castshadow = True
    wb.add_light(name="fill", type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, pos=[0.0, 0.0, 5.0],
                 dir=[-0.4, -0.3, -0.85], diffuse=[0.25, 0.25, 0.25], specular=[0.0, 0.0, 0.0]).castshadow = False
    friction = [world.floor.friction, 0.005, 0.0001]
    # contact softness as FACTS.md's stable settings (and the robot's feet)
    contact = {"friction": friction, "solref": [0.01, 1.0], "solimp": [0.9, 0.95, 0.001, 0.5, 2.0],
               "group": TERRAIN_GROUP}
    hx, hy = world.floor.half_size
    wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[hx, hy, 0.05], rgba=list(fr),
                material="floor_mat", **contact)
    for s in world.solids():
        wb.add_geom(name=s.name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=list(s.center), size=list(s.half_size),
                    quat=_quat_yaw_pitch(s.yaw_rad, s.pitch_rad), rgba=list(s.rgba), **contact)
    return spec


# --------------------------------------------------------------------------------------------
# Feasibility and procedural courses
# --------------------------------------------------------------------------------------------


def occupancy_grid(world: World, *, resolution: float = 0.05, margin: float = 0.5,
                   bounds: tuple[float, float, float, float] | None = None,
                   max_step_m: float = 0.10) -> tuple[np.ndarray, tuple[float, float]]:
    """Rasterise the world's obstacles on a grid (row i <-> x, column j <-> y).

    A cell is occupied when the terrain under its centre rises more than ``max_step_m`` above
    any 4-neighbour (a wall of a box, a tall step) or when it lies inside an obstacle
    footprint. Stairs with steps up to ``max_step_m`` and ramps stay free.

    Returns
    -------
    occupied : ndarray, shape (nx, ny), bool
    origin : tuple of float
        (x, y) [m] of the corner of cell (0, 0).
    """
    xmin, ymin, xmax, ymax = bounds if bounds is not None else world.bounds(margin)
    nx = max(int(math.ceil((xmax - xmin) / resolution)), 1)
    ny = max(int(math.ceil((ymax - ymin) / resolution)), 1)
    xs = xmin + (np.arange(nx) + 0.5) * resolution
    ys = ymin + (np.arange(ny) + 0.5) * resolution
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel()])
    occ = np.zeros(nx * ny, dtype=bool)
    for poly in world.obstacle_polygons():
        occ |= shapely.contains_xy(poly, pts[:, 0], pts[:, 1])
    occ = occ.reshape(nx, ny)
    if world.stairs or world.ramps:
        h = np.nan_to_num(world.height_at(pts), nan=0.0).reshape(nx, ny)
        step = np.zeros_like(h)
        step[1:, :] = np.maximum(step[1:, :], np.abs(h[1:, :] - h[:-1, :]))
        step[:-1, :] = np.maximum(step[:-1, :], np.abs(h[1:, :] - h[:-1, :]))
        step[:, 1:] = np.maximum(step[:, 1:], np.abs(h[:, 1:] - h[:, :-1]))
        step[:, :-1] = np.maximum(step[:, :-1], np.abs(h[:, 1:] - h[:, :-1]))
        occ |= step > max_step_m
    return occ, (float(xmin), float(ymin))


def _route_clearance(world: World, caller: str, *, resolution: float,
                     bounds: tuple[float, float, float, float] | None, max_step_m: float
                     ) -> tuple[np.ndarray, tuple[float, float], tuple[int, int] | None, tuple[int, int] | None]:
    """Clearance [m] of each cell to the nearest obstacle (the grid's edge counts as one), the
    grid's origin, and the start and goal cells (None when off the grid)."""
    from scipy import ndimage

    if world.goal.position is None:
        raise InvalidWorld(f"{world.source}: {caller} needs a goal position (this world explores)")
    occ, origin = occupancy_grid(world, resolution=resolution, bounds=bounds, max_step_m=max_step_m)
    # Pad with an occupied border so the grid edge acts as a wall.
    occ = np.pad(occ, 1, constant_values=True)
    origin = (origin[0] - resolution, origin[1] - resolution)
    clearance = ndimage.distance_transform_edt(~occ) * resolution

    def cell(xy: tuple[float, float]) -> tuple[int, int] | None:
        c = (int((xy[0] - origin[0]) // resolution), int((xy[1] - origin[1]) // resolution))
        return c if 0 <= c[0] < occ.shape[0] and 0 <= c[1] < occ.shape[1] else None

    return clearance, origin, cell((world.robot.x, world.robot.y)), cell(world.goal.position)  # type: ignore[arg-type]


def feasible_route(world: World, *, robot_width_m: float = 0.30, margin_m: float = 0.05,
                   resolution: float = 0.05, bounds: tuple[float, float, float, float] | None = None,
                   max_step_m: float = 0.10) -> tuple[np.ndarray, float] | None:
    """Shortest route for a robot of width ``robot_width_m`` from start to goal, or None.

    Obstacles are inflated by ``robot_width_m / 2 + margin_m`` (scipy's Euclidean distance
    transform) and the route is found with scikit-image's geometric minimum-cost path on the
    free cells (8-connected). Cells outside ``bounds`` count as blocked. Obstacles are
    rasterised at cell centres, so the route's true clearance can be up to one cell less than
    ``robot_width_m / 2 + margin_m``: keep ``margin_m >= resolution`` to guarantee the half width.

    Returns
    -------
    (path, length_m) or None
        ``path`` (K, 2) world x, y [m] of the route's cell centres; its length [m].
    """
    from skimage.graph import MCP_Geometric

    clearance, origin, s, g = _route_clearance(world, "feasible_route", resolution=resolution, bounds=bounds,
                                               max_step_m=max_step_m)
    free = clearance > robot_width_m / 2 + margin_m
    costs = np.where(free, 1.0, np.inf)
    if s is None or g is None or not (free[s] and free[g]):
        return None
    mcp = MCP_Geometric(costs, fully_connected=True)
    cum, _ = mcp.find_costs([s], [g])
    if not np.isfinite(cum[g]):
        return None
    cells = np.asarray(mcp.traceback(g), dtype=np.float64)
    path = np.asarray(origin) + (cells + 0.5) * resolution
    return path, float(cum[g] * resolution)


def widest_corridor_m(world: World, *, resolution: float = 0.025,
                      bounds: tuple[float, float, float, float] | None = None, max_step_m: float = 0.10) -> float:
    """Width [m] of the narrowest gap on the widest route from start to goal (0 if none).

    The bottleneck of the maximin path over the obstacles' clearance (scipy's Euclidean
    distance transform, then the largest clearance at which start and goal stay 8-connected):
    a robot needs ``2 * (half width + safety margin)`` up to this to pass. Obstacles are
    rasterised at cell centres, so the figure is within about one ``resolution`` of the truth.
    """
    from scipy import ndimage

    clearance, _, s, g = _route_clearance(world, "widest_corridor_m", resolution=resolution, bounds=bounds,
                                          max_step_m=max_step_m)
    if s is None or g is None:
        return 0.0
    levels = np.unique(clearance[clearance > 0])
    lo, hi = 0, int(np.searchsorted(levels, min(clearance[s], clearance[g]), side="right"))
    eight = np.ones((3, 3), bool)
    while lo < hi:  # the largest level whose free set still joins start and goal
        mid = (lo + hi) // 2
        lab, _ = ndimage.label(clearance >= levels[mid], structure=eight)
        if lab[s] != 0 and lab[s] == lab[g]:
            lo = mid + 1
        else:
            hi = mid
    return 0.0 if lo == 0 else float(2 * levels[lo - 1])


def random_course_bounds(*, length: float = 5.0, width: float = 3.0) -> tuple[float, float, float, float]:
    """(x_min, y_min, x_max, y_max) [m] of the course :func:`random_world` keeps a route inside."""
    return (-0.6, -width / 2, length + 0.6, width / 2)


def random_world(seed: int, *, n_boxes: int = 8, length: float = 5.0, width: float = 3.0,
                 box_size_range: tuple[float, float] = (0.2, 0.6), box_height_range: tuple[float, float] = (0.15, 0.5),
                 walls: bool = True, n_stairs: int = 0, n_ramps: int = 0, start_clearance_m: float = 0.5,
                 goal_clearance_m: float = 0.4, robot_width_m: float = 0.30, margin_m: float = 0.05,
                 max_step_m: float = 0.10, max_attempts: int = 400) -> World:
    """A cluttered course with a guaranteed feasible route (deterministic per ``seed``).

    The robot starts at the origin facing +x; the goal is at ``(length, 0)``. First
    ``n_stairs`` flights (1-3 steps of 5-8 cm up, a landing and down again) and ``n_ramps``
    ramps (5-15 deg) are placed across the course, then boxes of random size, yaw and position
    are dropped one at a time in ``[start_clearance_m, length]`` x ``[-width/2, width/2]``.
    Every object is kept only if it stays ``start_clearance_m`` from the start and
    ``goal_clearance_m`` from the goal and :func:`feasible_route` still finds a route inside the
    course for a robot ``robot_width_m`` wide (plus ``margin_m`` each side) that climbs steps of
    at most ``max_step_m``. With ``walls`` the course is closed by thin side walls (boxes) at
    ``y = +-width/2``.

    Returns
    -------
    World
        Up to ``n_boxes`` boxes (fewer if ``max_attempts`` placements could not keep a route).
    """
    if min(n_boxes, n_stairs, n_ramps) < 0 or length <= 1.0 or width <= robot_width_m + 2 * margin_m:
        raise InvalidWorld(f"random_world: need n_boxes, n_stairs, n_ramps >= 0, length > 1 m and width > the "
                           f"robot (got n_boxes={n_boxes}, length={length}, width={width})")
    rng = np.random.default_rng(seed)
    source = f"random_world(seed={seed})"
    name = f"random-{seed}"
    goal = Goal(position=(float(length), 0.0), tolerance=0.3)
    fixed: list[Box] = []
    if walls:
        wall_len = length + 2.0
        for side in (-1, 1):
            fixed.append(Box(center=(length / 2, side * (width / 2 + 0.05)), size=(wall_len, 0.1, 0.4),
                             rgba=(0.80, 0.80, 0.78, 1.0)))
    course = random_course_bounds(length=length, width=width)
    start_pt = shapely.Point(0.0, 0.0)
    goal_pt = shapely.Point(*goal.position)  # type: ignore[misc]

    def r4(x: float) -> float:
        return round(float(x), 4)

    def keeps_route(w: World, footprints: list[Polygon]) -> bool:
        for foot in footprints:
            if foot.distance(start_pt) < start_clearance_m + ROBOT_FOOTPRINT_M[0] / 2:
                return False
            if foot.distance(goal_pt) < goal_clearance_m:
                return False
        return feasible_route(w, robot_width_m=robot_width_m, margin_m=margin_m, bounds=course,
                              max_step_m=max_step_m) is not None

    stairs: list[Stairs] = []
    ramps: list[Ramp] = []
    attempts = 0
    while (len(stairs) < n_stairs or len(ramps) < n_ramps) and attempts < max_attempts:
        attempts += 1
        want_stairs = len(stairs) < n_stairs
        x0 = rng.uniform(1.0, max(1.0, length - 2.0))
        y0 = rng.uniform(-max(width / 2 - 0.6, 0.0), max(width / 2 - 0.6, 0.0))
        yaw = rng.uniform(-math.pi / 6, math.pi / 6)
        if want_stairs:
            piece = Stairs(start=(r4(x0), r4(y0)), yaw_rad=float(yaw), steps=int(rng.integers(1, 4)),
                           rise=r4(rng.uniform(0.05, min(0.08, max_step_m))), run=r4(rng.uniform(0.25, 0.35)),
                           width=r4(rng.uniform(0.8, min(1.4, width - 0.2))), top_length=r4(rng.uniform(0.3, 0.8)),
                           down=True)
            trial = World(name=name, goal=goal, boxes=tuple(fixed), stairs=tuple(stairs + [piece]),
                          ramps=tuple(ramps), source=source)
        else:
            piece = Ramp(start=(r4(x0), r4(y0)), yaw_rad=float(yaw), length=r4(rng.uniform(0.6, 1.2)),
                         width=r4(rng.uniform(0.8, min(1.2, width - 0.2))),
                         angle_rad=math.radians(r4(rng.uniform(5.0, 15.0))), top_length=r4(rng.uniform(0.3, 0.6)))
            trial = World(name=name, goal=goal, boxes=tuple(fixed), stairs=tuple(stairs),
                          ramps=tuple(ramps + [piece]), source=source)
        if keeps_route(trial, [trial.terrain_polygons()[-1 if not want_stairs else len(stairs)]]):
            (stairs if want_stairs else ramps).append(piece)  # type: ignore[arg-type]

    boxes: list[Box] = []
    attempts = 0
    while len(boxes) < n_boxes and attempts < max_attempts:
        attempts += 1
        sx, sy = rng.uniform(*box_size_range, size=2)
        sz = rng.uniform(*box_height_range)
        cx = rng.uniform(start_clearance_m, length)
        cy = rng.uniform(-width / 2, width / 2)
        yaw = rng.uniform(-math.pi / 2, math.pi / 2)
        shade = rng.uniform(0.8, 1.1)
        rgba = tuple(min(1.0, c * shade) for c in _BOX_RGBA[:3]) + (1.0,)
        box = Box(center=(r4(cx), r4(cy)), size=(r4(sx), r4(sy), r4(sz)), yaw_rad=float(yaw),
                  rgba=rgba)  # type: ignore[arg-type]
        trial = World(name=name, goal=goal, boxes=tuple(fixed + boxes + [box]), stairs=tuple(stairs),
                      ramps=tuple(ramps), source=source)
        if keeps_route(trial, [trial.obstacle_polygons()[-1]]):
            boxes.append(box)
    world = World(name=name, goal=goal, boxes=tuple(fixed + boxes), stairs=tuple(stairs), ramps=tuple(ramps),
                  source=source, description=f"random course: seed {seed}, {len(boxes)} boxes, {len(stairs)} stairs, "
                                             f"{len(ramps)} ramps, {length} x {width} m")
    _check_layout(world)
    return world
