"""Procedural gait generation from a Bezier path (paper 4.6).

The algorithm, as the paper describes it
----------------------------------------
* The body is simulated following the curve at the gait's speed, heading tangent to the curve,
  while every foot in stance keeps its position in the path ("world") frame.
* Each leg has a *reachable region*: a disc of radius ``reach_radius_m`` in the ground plane around
  its nominal foothold, expressed in the **gait frame** (the body's position and heading on the
  curve, without the crawl's body shift), additionally bounded by the leg's IK workspace (the
  radius is reduced until the whole disc is reachable). When a stance foot is projected to leave
  its region, the leg steps.
* A new foothold is chosen by forward-simulating the body along the curve: the foot lands where
  it will pass under its nominal position at mid-stance (halfway between touchdown and the
  predicted next lift-off). The swing is a smooth arc of given lift height and duration with zero
  velocity at lift-off and touchdown.
* **Reference-leg staggering.** When the reference leg steps, the body is forward-simulated until
  the reference leg's *next* step (when its new foothold would leave the region); the distance
  ``D`` the body travels in between is the cycle, and the other legs are told to step after
  1/4, 1/2 and 3/4 of it (crawl, order FR -> RL -> FL -> RR for reference FR, i.e. the classic
  RR-FR-RL-FL wave) or, for the trot, the diagonal partner steps with the reference leg and the
  other pair at 1/2. If a leg would leave its region before its turn, ``D`` is shortened so that
  it does not (this also starts the gait from a standing robot).
* **Reference-leg switching.** The candidates are the front legs (FR, FL). When the candidate that
  is not the reference steps, the body is forward-simulated: the distance to that leg's own next
  step is compared with the distance between the reference leg's next step and the one after;
  the shorter interval (the leg moving fastest, on the outside of the turn) becomes the
  reference. On a left turn the reference is the right front leg and vice versa.

What quadnav adds to make it walk
---------------------------------
* Statically stable gaits (``crawl``, ``rough``) move one leg at a time and shift the body so that
  the centre of mass (``profile.com_xyz``) stays inside the support triangle during every swing
  and its *dynamic* projection, the ZMP, ``stability_margin_m`` inside. The swing start/end
  knots of the shift, linearly interpolated, are the *zero-moment point* to realise: the body's
  path is the linear inverted pendulum's centre of mass for it (``x - (z/g) x'' = zmp``,
  :func:`_lipm_com`), so the body accelerates smoothly and the ZMP keeps ``stability_margin_m``
  inside each support triangle (the knots are set ``ZMP_EXTRA_INSET_M`` further in, which keeps
  the CoM itself about half the margin inside). A piecewise-linear CoM, as first planned, jolted
  the body in the short four-feet windows (ZMP up to 6 cm outside) and tipped the simulated robot
  in about 1 of 6 chained moves.
  The body *path* (``body_pose[:, :2]``) therefore deviates from the curve by the shift;
  trot has no shift and follows the curve exactly.
* Standing starts: the legs first step in place to the staggered footholds of a steady cycle
  (gait initiation), then the body accelerates (``accel_mps2``) and decelerates to a stop at the
  end. On curves the body slows so that no foot moves faster than ``speed_mps`` relative to it.
* ``end_stance=True`` steps every foot back under its hip at the end (and centres the body).
* Terrain (``rough`` gait, or any gait given ``terrain``): feet land on the terrain height,
  footholds are moved off edges and unknown cells (:func:`quadnav.gait.terrain.choose_foothold`;
  a step higher than ``profile.max_step_m`` is still planned but counted in
  ``meta["steps_above_max_step"]``), swings clear stair edges by ``SWING_CLEARANCE_M`` (lifting
  first where needed), the body pitch follows the front-to-rear foot height difference up to
  ``MAX_BODY_PITCH_DEG`` and the body height gives each leg its nominal extension at that pitch
  without stretching any stance leg more than ``MAX_EXTRA_EXTENSION_M`` (stairs). Nominal
  footholds are the vertical projections of the hips (yaw-only gait frame), which puts the feet
  uphill of where a pitched body would put them (the ``h tan(slope)`` shift a slope needs).
* A map of steps (:func:`quadnav.gait.terrain.stepped_terrain`, which the walker uses where a walk
  crosses a step's edge): footholds keep off the map cells a step's edge may lie in (the cell that
  holds a riser reads the tread's height), swings clear the edge ``SWING_EDGE_MARGIN_CELLS`` early,
  and foot targets up to ``TERRAIN_IK_TOLERANCE_M`` outside the legs' workspace are clipped to it.
  With no flat spot in the planning region a foothold is looked for ``FOOTHOLD_WIDE_SEARCH_M`` wide
  (then inside the region at touchdown only) before a foot is put on an uneven spot.
* Where the legs cannot keep up (a step has to wait for another leg's swing long enough for a
  foot to leave its region, e.g. entering a bend), that stretch of the curve is slowed down and
  the plan is made again (``meta["slowdowns"]``).
* Walking backwards (``reverse=True``): the body moves along the curve facing away from it
  (heading = tangent + pi). The planner works in the *motion frame* (the gait frame turned by
  pi, x along the motion): there the robot is the same robot turned by pi, and each leg plays
  the part its diagonal partner plays walking forwards (rotation by pi maps FR <-> RL and
  FL <-> RR; the default profile's stance is symmetric about the body centre, so the roles
  match exactly). So the reference-leg candidates are the legs leading the motion (RL, RR: the
  front legs of the motion), the crawl order is (RL, FR, RR, FL) (the forward RR-FR-RL-FL wave
  in the motion's terms), ties between legs are broken in the same roles, and everything that
  looks ahead (footholds, exit distances, the stagger, the outside-of-the-turn choice, the speed
  limit of the feet on curves, the foothold search's preferred direction) looks along the
  motion. Body pitch and height stay in the body frame (they are computed from the real front
  and rear feet), the crawl's body shift from the real centre of mass.
  ``GaitState.gait_pose`` and ``meta["gait_yaw"]`` hold the *body* heading (tangent + pi), so
  chained plans and the reachable regions read the same in both directions.
* Chaining: :func:`plan_gait_with_state` also returns the :class:`GaitState` at the end (feet,
  body pose, reference leg, each leg's remaining distance to its next scheduled step and the
  current interval). Passing it as ``initial_state`` continues the same cycle on the next path;
  :func:`final_state` recovers it from a plan.

Frames and units: path frame (REP 103, z up; the floor of a flat world at z = 0); feet are foot
*sphere centres* (ground + ``profile.foot_radius_m``), as in :mod:`quadnav.gait.kinematics`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from quadnav.conventions import FL, FR, LEG_NAMES, RL, RR
from quadnav.errors import InvalidInput, Unreachable
from quadnav.gait import _gait_kernels as _K
from quadnav.gait.presets import GAIT_NAMES, STEP_SLACK, GaitPreset, get_preset
from quadnav.gait.terrain import Terrain, as_terrain, choose_foothold
from quadnav.types import BezierPath, GaitPlan, HeightMap

__all__ = [
    "GaitState",
    "PlannedGait",
    "plan_gait",
    "plan_gait_with_state",
    "plan_spot_turn",
    "final_state",
    "support_margin",
    "gait_summary",
    "save_plan",
    "load_plan",
    "CANDIDATE_LEGS",
    "CRAWL_ORDER",
]

#: Legs that may be the reference leg (the front legs of each side, paper figure 31).
CANDIDATE_LEGS: tuple[int, int] = (FR, FL)
#: Crawl stepping order (cyclic): the reference leg, then 1/4, 1/2, 3/4 of the interval later.
CRAWL_ORDER: tuple[int, int, int, int] = (FR, RL, FL, RR)
_DIAGONAL = {FR: RL, RL: FR, FL: RR, RR: FL}
#: Walking backwards, leg ``k`` plays the part of leg ``_DIAGONAL[k]`` walking forwards (the body
#: turned by pi): the candidates and the crawl order in those roles.
_REVERSE_CANDIDATES: tuple[int, int] = (RL, RR)
_REVERSE_CRAWL_ORDER: tuple[int, int, int, int] = (RL, FR, RR, FL)

_DS = 0.002  # arc-length grid of the simulated body [m]
_EXT = 1.0  # straight extension of the track before the start and after the end [m]
_SWITCH_HYSTERESIS = 0.02  # a candidate must be 2 % faster to become the reference leg
_AT_NOMINAL_M = 0.005  # feet closer than this to their target do not step in place
#: Largest body pitch the gait commands on slopes and stairs [deg].
MAX_BODY_PITCH_DEG = 15.0
#: Least height of the swinging foot sphere above the terrain under it (rough terrain) [m].
SWING_CLEARANCE_M = 0.01
#: On a map of steps (:func:`quadnav.gait.terrain.stepped_terrain`), a foot target the legs cannot
#: quite reach (a foot swinging up a stair right in front
#: of the riser, with the body shifted sideways over the support triangle, needs the abduction a few
#: degrees past its limit) is clipped to the workspace when the clipped foot stays this close to it;
#: further out the plan is refused (:class:`Unreachable`) as on flat ground, where nothing is clipped [m].
TERRAIN_IK_TOLERANCE_M = 0.02
#: Terrain footholds: when no flat spot lies within the step's own search radius (the planning
#: region, ``0.9 reach_radius_m``), the search is repeated this far from the desired spot before a
#: foot is put on an uneven spot (a step edge) [m].
FOOTHOLD_WIDE_SEARCH_M = 0.1
#: On a map of steps a swing clears the highest terrain within this many cells of its path (besides
#: the foot's own radius): the map smooths a riser into a ramp about one cell (5 cm) wide, and the
#: true edge can be anywhere on it; clearing only the ramp, a front foot swinging onto the first
#: tread of ``stairs.toml`` met the riser 3 cm below its edge; with 0.8 cells the rear legs' swings
#: up the riser asked the hips 13-20 deg past their limits. (Exact terrain: no margin.)
SWING_EDGE_MARGIN_CELLS = 0.5
#: On uneven footholds no leg is stretched more than this beyond the nominal body height [m].
MAX_EXTRA_EXTENSION_M = 0.02
#: Static gaits: the body-shift knots keep the centre of mass this far inside each support triangle
#: (beyond ``stability_margin_m``); the linear-inverted-pendulum smoothing of the shift then keeps the
#: zero-moment point ``stability_margin_m`` inside and the CoM itself about half of it [m].
ZMP_EXTRA_INSET_M = 0.012


# ---------------------------------------------------------------------------------------------
# State and result types
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class GaitState:
    """Where the robot's gait stands between two plans (all in the path frame).

    Parameters
    ----------
    feet_world : ndarray, shape (4, 3)
        Foot sphere centres [m] (all feet down).
    body_pose : ndarray, shape (6,)
        Body pose (x, y, z [m], roll, pitch, yaw [rad]) including any body shift.
    gait_pose : ndarray, shape (3,)
        (x, y [m], yaw [rad]) of the gait frame: the point of the curve the body follows,
        without the static gaits' body shift, and the body heading there (the curve's tangent,
        + pi after a plan walked backwards). The next path should start here.
    reference_leg : int
        Current reference leg (0..3, FR, FL, RR, RL).
    next_step_m : ndarray, shape (4,)
        Body travel [m] until each leg's scheduled next step (``inf``: none scheduled).
    interval_m : float
        Current reference interval D [m] (NaN when standing).
    standing : bool
        True when the feet are at their nominal footholds with no cycle in progress.
    t_s : float
        Time of the state on the plan's clock [s].
    """

    feet_world: np.ndarray
    body_pose: np.ndarray
    gait_pose: np.ndarray
    reference_leg: int = FR
    next_step_m: np.ndarray = field(default_factory=lambda: np.full(4, np.inf))
    interval_m: float = float("nan")
    standing: bool = True
    t_s: float = 0.0

    def __post_init__(self) -> None:
        f = np.array(self.feet_world, dtype=np.float64)
        bp = np.array(self.body_pose, dtype=np.float64)
        gp = np.array(self.gait_pose, dtype=np.float64)
        ns = np.array(self.next_step_m, dtype=np.float64)
        if f.shape != (4, 3) or not np.all(np.isfinite(f)):
            raise InvalidInput(f"GaitState.feet_world must be finite with shape (4, 3), got {f.shape}")
        if bp.shape != (6,) or not np.all(np.isfinite(bp)):
            raise InvalidInput(f"GaitState.body_pose must be finite with shape (6,), got {bp.shape}")
        if gp.shape != (3,) or not np.all(np.isfinite(gp)):
            raise InvalidInput(f"GaitState.gait_pose must be finite with shape (3,), got {gp.shape}")
        if ns.shape != (4,) or np.any(np.isnan(ns)) or np.any(ns < 0):
            raise InvalidInput("GaitState.next_step_m must be 4 non-negative distances (inf = none)")
        if int(self.reference_leg) not in (0, 1, 2, 3):
            raise InvalidInput(f"GaitState.reference_leg must be 0..3, got {self.reference_leg}")
        for name, a in (("feet_world", f), ("body_pose", bp), ("gait_pose", gp), ("next_step_m", ns)):
            a.flags.writeable = False
            object.__setattr__(self, name, a)
        object.__setattr__(self, "reference_leg", int(self.reference_leg))

    @classmethod
    def standing_at(cls, profile: Any, *, x: float = 0.0, y: float = 0.0, yaw: float = 0.0,
                    ground_z: float = 0.0, body_height_m: float | None = None) -> GaitState:
        """A robot standing on flat ground at ``ground_z`` with its feet at the nominal stance."""
        h = profile.body_height_m if body_height_m is None else float(body_height_m)
        c, s = math.cos(yaw), math.sin(yaw)
        n = np.asarray(profile.stance_feet, dtype=np.float64)
        feet = np.empty((4, 3))
        feet[:, 0] = x + c * n[:, 0] - s * n[:, 1]
        feet[:, 1] = y + s * n[:, 0] + c * n[:, 1]
        feet[:, 2] = ground_z + profile.foot_radius_m
        z = ground_z + profile.foot_radius_m + h
        return cls(feet, np.array([x, y, z, 0.0, 0.0, yaw]), np.array([x, y, yaw]))

    @classmethod
    def measured(cls, profile: Any, q: np.ndarray, roll: float, pitch: float, *,
                 terrain: HeightMap | Any | None = None, ground_z: float = 0.0) -> GaitState:
        """A standing robot as its onboard signals see it, in its own body frame (x = y = yaw = 0).

        The feet are the forward kinematics of the measured joint angles turned by the IMU roll
        and pitch; the body height puts them on the terrain on average (or on flat ground at
        ``ground_z``), and a foot above the terrain (hanging) is put down on it.
        Passing it as ``initial_state`` makes a plan start from the posture the robot really has
        (the executor's ramp-in then barely moves, and feet off their start-up footholds step in
        place) instead of from the nominal stance, which on slopes and stairs differs by
        centimetres and degrees after the previous walk and tipped the robot during the ramp-in.

        Parameters
        ----------
        profile : RobotProfile
        q : ndarray, shape (4, 3)
            Measured joint angles [rad].
        roll, pitch : float
            IMU attitude [rad].
        terrain : HeightMap or callable, optional
            Ground height in the body frame (as given to :func:`plan_gait`).
        ground_z : float
            Flat ground height without a terrain [m].
        """
        from quadnav.gait.kinematics import leg_fk, pose_rotation

        q = np.asarray(q, dtype=np.float64)
        if q.shape != (4, 3) or not np.all(np.isfinite(q)):
            raise InvalidInput(f"measured joint angles must be finite with shape (4, 3), got {q.shape}")
        if not (math.isfinite(roll) and math.isfinite(pitch)):
            raise InvalidInput(f"IMU roll/pitch must be finite, got {roll}, {pitch}")
        R = pose_rotation(np.array([0.0, 0.0, 0.0, float(roll), float(pitch), 0.0]))
        rel = leg_fk(profile, q) @ R.T
        fr = float(profile.foot_radius_m)
        ground = np.full(4, float(ground_z))
        ter = as_terrain(terrain)
        if ter is not None:
            g = np.asarray(ter.height(rel[:, :2]), dtype=np.float64)
            ground = np.where(np.isfinite(g), g, np.nanmean(g) if np.isfinite(g).any() else ground_z)
        # The body height puts the feet on the map on average. A foot measured above the map is
        # hanging (the previous walk lagged its plan): it is put down on the ground; one measured
        # below it shows a map error there, and the measurement wins.
        z = float(np.mean(ground + fr - rel[:, 2]))
        feet = rel + np.array([0.0, 0.0, z])
        feet[:, 2] = np.minimum(feet[:, 2], ground + fr)
        return cls(feet, np.array([0.0, 0.0, z, float(roll), float(pitch), 0.0]), np.zeros(3))


@dataclass(frozen=True)
class PlannedGait(GaitPlan):
    """A :class:`~quadnav.types.GaitPlan` with the planner's final state and diagnostics.

    Parameters
    ----------
    state : GaitState or None
        State at the end of the plan (see :func:`final_state`).
    meta : dict
        Diagnostics: ``steps`` (K, 7) array (t_lift, t_land, leg, s_lift [m], is_reference,
        forced, in_place), ``reach_radius_m`` (radius used after the IK bound), ``forced_steps``,
        ``reference_switches``, ``walked_m``, ``path_length_m``, ``phase_times`` (start of
        walking, end of walking, end [s]), ``gait_xy`` (T, 2) gait-frame positions, ``params``.
    """

    state: GaitState | None = None
    meta: dict[str, Any] = field(default_factory=dict)


# ---------------------------------------------------------------------------------------------
# The simulated body: a track of poses over arc length
# ---------------------------------------------------------------------------------------------


class _Track:
    """Gait-frame poses (x, y, yaw) on a uniform grid of the progress variable ``s`` [m].

    ``s`` is the body's arc length along the curve (or, for a spot turn, the arc walked by the
    feet). The grid extends ``_EXT`` before 0 and after ``length`` (straight continuation), so the
    forward simulation can look past the end.
    """

    def __init__(self, s0: float, xy: np.ndarray, yaw: np.ndarray, length: float, speed_factor: np.ndarray):
        self.s0 = s0
        self.xy = xy
        self.yaw = yaw
        self.c = np.cos(yaw)
        self.sn = np.sin(yaw)
        self.length = float(length)
        self.n = xy.shape[0]
        self.speed_factor = speed_factor  # max foot speed / body speed at each grid point
        self.xy = np.ascontiguousarray(xy)
        self.yaw = np.ascontiguousarray(yaw)
        self._x, self._y, self._yaw = self.xy[:, 0].tolist(), self.xy[:, 1].tolist(), self.yaw.tolist()

    def index(self, s: float) -> float:
        return (s - self.s0) / _DS

    def pose(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Gait-frame xy (M, 2) and yaw (M,) at progress ``s`` (clamped to the grid)."""
        s = np.atleast_1d(np.asarray(s, dtype=np.float64))
        f = np.clip((s - self.s0) / _DS, 0.0, self.n - 1.000001)
        i = np.floor(f).astype(np.int64)
        w = f - i
        xy = self.xy[i] * (1 - w)[:, None] + self.xy[i + 1] * w[:, None]
        yaw = self.yaw[i] * (1 - w) + self.yaw[i + 1] * w
        return xy, yaw

    def pose1(self, s: float) -> tuple[float, float, float]:
        """Scalar :meth:`pose`: (x, y, yaw) at progress ``s``."""
        f = (s - self.s0) / _DS
        f = 0.0 if f < 0.0 else min(f, self.n - 1.000001)
        i = int(f)
        w = f - i
        x, y, yaw = self._x, self._y, self._yaw
        return (x[i] + (x[i + 1] - x[i]) * w, y[i] + (y[i + 1] - y[i]) * w, yaw[i] + (yaw[i + 1] - yaw[i]) * w)

    def to_world(self, s: float, local_xy: np.ndarray) -> np.ndarray:
        """Gait-frame point(s) (..., 2) at progress ``s`` to path-frame xy, shape (M, 2)."""
        x, y, yaw = self.pose1(s)
        c, sn = math.cos(yaw), math.sin(yaw)
        p = np.atleast_2d(np.asarray(local_xy, dtype=np.float64))
        return np.stack([x + c * p[..., 0] - sn * p[..., 1], y + sn * p[..., 0] + c * p[..., 1]], -1)

    def offset(self, s: float, world_xy: np.ndarray, nominal: np.ndarray) -> float:
        """Ground-plane distance [m] of a foot at ``world_xy`` from ``nominal`` in the gait frame at ``s``."""
        x, y, yaw = self.pose1(s)
        c, sn = math.cos(yaw), math.sin(yaw)
        dx, dy = float(world_xy[0]) - x, float(world_xy[1]) - y
        return math.hypot(c * dx + sn * dy - nominal[0], -sn * dx + c * dy - nominal[1])

    def exit_s(self, world_xy: np.ndarray, nominal: np.ndarray, s_from: float, radius: float) -> float:
        """First progress ``s >= s_from`` at which the foot leaves its region (``inf`` if not on the grid)."""
        return float(_K.exit_kernel(self.xy[:, 0], self.xy[:, 1], self.yaw, self.c, self.sn, self.s0, _DS,
                                    float(world_xy[0]), float(world_xy[1]), float(nominal[0]), float(nominal[1]),
                                    float(s_from), float(radius)))


def _path_track(path: BezierPath, foot_xy: np.ndarray) -> _Track:
    """Track of a Bezier path; raises InvalidInput for a zero-length path or a cusp.

    The track's yaw is the tangent (the direction of motion); ``foot_xy`` (4, 2) are the nominal
    feet in that frame (the body frame's turned by pi when walking backwards), which sets the
    feet's speed factor on curves.
    """
    n_per = 256
    u = np.linspace(0.0, path.n_segments, path.n_segments * n_per + 1)
    pts = path.evaluate(u)
    d = np.diff(pts, axis=0)
    seg = np.hypot(d[:, 0], d[:, 1])
    length = float(seg.sum())
    if not length > 1e-3:
        raise InvalidInput(f"the path has zero length ({length * 1000:.2f} mm); nothing to walk")
    keep = seg > 1e-9
    d, seg = d[keep], seg[keep]
    mids_s = np.cumsum(seg) - 0.5 * seg
    heading = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs((np.diff(heading) + np.pi) % (2 * np.pi) - np.pi)
    if turn.size and turn.max() > math.radians(60.0):
        k = int(np.argmax(turn))
        at = pts[1:][keep][k]
        raise InvalidInput(
            f"the path has a cusp (heading reverses by {math.degrees(turn[k]):.0f} deg) at "
            f"({at[0]:.3f}, {at[1]:.3f}) m; the gait cannot reverse its direction along a curve - split the "
            "path (and walk the part that goes back with reverse=True) or plan a spot turn"
        )
    heading = np.unwrap(heading)
    node_s = np.concatenate([[0.0], np.cumsum(seg)])
    node_xy = np.concatenate([pts[:1], pts[1:][keep]])
    s_grid = np.arange(-_EXT, length + _EXT + _DS, _DS)
    xy = np.empty((s_grid.size, 2))
    for k in range(2):
        xy[:, k] = np.interp(s_grid, node_s, node_xy[:, k])
    yaw = np.interp(s_grid, mids_s, heading)
    # Straight continuation beyond both ends along the end tangents.
    before, after = s_grid < 0, s_grid > length
    h0, h1 = heading[0], heading[-1]
    xy[before] = node_xy[0] + s_grid[before, None] * np.array([math.cos(h0), math.sin(h0)])
    xy[after] = node_xy[-1] + (s_grid[after, None] - length) * np.array([math.cos(h1), math.sin(h1)])
    kappa = np.gradient(yaw, _DS)
    # |velocity| of each nominal foot relative to the body per unit body speed: |e_x + kappa z x n|.
    fx, fy = foot_xy[:, 0], foot_xy[:, 1]
    factor = np.sqrt((1.0 - kappa[:, None] * fy[None]) ** 2 + (kappa[:, None] * fx[None]) ** 2).max(axis=1)
    return _Track(float(s_grid[0]), xy, yaw, length, np.maximum(factor, 1.0))


def _turn_track(angle: float, x: float, y: float, yaw0: float, rho: float) -> _Track:
    """Track of a spot turn: fixed position, yaw = yaw0 + sign * s / rho (s = arc of the feet)."""
    length = abs(angle) * rho
    s_grid = np.arange(-_EXT, length + _EXT + _DS, _DS)
    xy = np.tile([x, y], (s_grid.size, 1)).astype(np.float64)
    yaw = yaw0 + math.copysign(1.0, angle) * s_grid / rho
    return _Track(float(s_grid[0]), xy, yaw, length, np.ones(s_grid.size))


def _speed_profile(track: _Track, v_max: float, accel: float,
                   scale: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Body progress grid s (N,) over [0, length] and the time t (N,) at which it is reached.

    ``scale`` (on the track grid) lowers the speed cap locally where the legs could not keep up.
    """
    i0 = int(round(-track.s0 / _DS))
    i1 = int(math.floor((track.length - track.s0) / _DS + 1e-9))
    s = track.s0 + np.arange(i0, i1 + 1) * _DS
    if s[-1] < track.length - 1e-12:
        s = np.append(s, track.length)
    s[0] = 0.0
    gi = np.clip(np.round((s - track.s0) / _DS).astype(int), 0, track.n - 1)
    cap = v_max / track.speed_factor[gi]
    if scale is not None:
        cap = cap * scale[gi]
    ds = np.diff(s)
    v = np.minimum(cap, np.inf)
    v[0] = 0.0
    for i in range(1, v.size):  # forward pass: acceleration limit from rest
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2 * accel * ds[i - 1]))
    v[-1] = 0.0
    for i in range(v.size - 2, -1, -1):  # backward pass: stop at the end
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2 * accel * ds[i]))
    vm = v[:-1] + v[1:]
    dt = np.where(vm > 0, 2 * ds / np.maximum(vm, 1e-12), 0.0)
    if np.any(vm <= 0):  # a one-cell path: v stays 0; move at the accel-limited pace
        dt[vm <= 0] = np.sqrt(2 * ds[vm <= 0] / accel)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    return s, t


# ---------------------------------------------------------------------------------------------
# The planner
# ---------------------------------------------------------------------------------------------


@dataclass
class _Step:
    leg: int
    t_lift: float
    t_land: float
    p0: np.ndarray  # (3,) foot sphere centre at lift-off
    p1: np.ndarray  # (3,) at touchdown
    apex: float  # swing apex z of the sphere centre
    lift: float  # fraction of the swing at each end spent (nearly) vertical
    s_lift: float
    is_ref: bool
    forced: bool
    in_place: bool


def _fractions(gait_static: bool, ref: int, order: tuple[int, ...] = CRAWL_ORDER) -> dict[int, float]:
    """Fraction of the reference interval after which each other leg steps (crawl: in ``order``)."""
    if gait_static:
        k = order.index(ref)
        return {order[(k + j) % 4]: j / 4.0 for j in (1, 2, 3)}
    partner = _DIAGONAL[ref]
    others = [leg for leg in range(4) if leg not in (ref, partner)]
    return {partner: 0.0, others[0]: 0.5, others[1]: 0.5}


class _Planner:
    def __init__(self, track: _Track, profile: Any, p: GaitPreset, *, control_hz: float, terrain: Terrain | None,
                 state: GaitState, end_stance: bool, body_height: float, flat_z: float, spot_turn: bool,
                 speed_scale: np.ndarray | None = None, reverse: bool = False):
        self.track = track
        self.profile = profile
        self.p = p
        self.hz = control_hz
        self.terrain = terrain
        self.state = state
        self.end_stance = end_stance
        self.h = body_height
        self.flat_z = flat_z
        self.spot_turn = spot_turn
        self.fr = float(profile.foot_radius_m)
        self.nominal = np.asarray(profile.stance_feet, dtype=np.float64)[:, :2].copy()
        # Walking backwards the planner works in the motion frame (the body frame turned by pi):
        # nominal feet turned, candidates / crawl order / tie-breaks in the roles of the diagonal legs.
        self.reverse = reverse
        self.candidates = _REVERSE_CANDIDATES if reverse else CANDIDATE_LEGS
        self.order = _REVERSE_CRAWL_ORDER if reverse else CRAWL_ORDER
        self.rank = (3, 2, 1, 0) if reverse else (0, 1, 2, 3)  # the leg's role (forward index)
        if reverse:
            self.nominal = -self.nominal
        self.static = p.static
        self.tsw = p.swing_time_s
        self.s_grid, self.t_grid = _speed_profile(track, p.speed_mps, p.accel_mps2, speed_scale)
        self.r_hard = p.reach_radius_m
        self.overruns: list[tuple[float, float]] = []  # (s_from, s_to) where a foot overstayed its region
        self.t_walk = float(self.t_grid[-1])
        # Legs plan their steps within a slightly smaller disc than the reachable region, so that a
        # step delayed by a swing still in the air (or a change of speed) stays inside the region.
        self.r = p.reach_radius_m * (1.0 - STEP_SLACK)
        self.steps: list[_Step] = []
        self.switches = 0
        self.forced = 0
        self.unsafe = 0  # footholds on terrain where no flat spot was found (nearest known spot used)
        self.high_steps = 0  # footholds higher/lower than the profile's max_step_m above the previous one

    # ---- time maps of the walking phase (t relative to its start) ----
    def s_of_t(self, t: float | np.ndarray) -> np.ndarray | float:
        return np.interp(t, self.t_grid, self.s_grid)

    def t_of_s(self, s: float) -> float:
        return float(np.interp(s, self.s_grid, self.t_grid))

    # ---- footholds ----
    def ground(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        if self.terrain is None:
            return np.full(xy.shape[0], self.flat_z)
        return self.terrain.height(xy)

    def first_min(self, eff: np.ndarray) -> int:
        """The leg with the smallest ``eff`` (ties: the leg first in role order, ``np.argmin`` forward)."""
        if not self.reverse:
            return int(np.argmin(eff))
        return min(range(4), key=lambda leg: (eff[leg], self.rank[leg]))

    def exit(self, leg: int, xy: np.ndarray, s_from: float) -> float:
        return self.track.exit_s(xy, self.nominal[leg], s_from, self.r)

    def _nominal_at(self, leg: int, s_mid: float) -> np.ndarray:
        x, y, yaw = self.track.pose1(s_mid)
        c, sn = math.cos(yaw), math.sin(yaw)
        nx, ny = self.nominal[leg]
        return np.array([x + c * nx - sn * ny, y + sn * nx + c * ny])

    def _inside_at_landing(self, leg: int, s_land: float, s_mid: float, e: float) -> tuple[np.ndarray, float]:
        """Pull the mid-stance point back until the foot is inside its region at touchdown."""
        xy = self._nominal_at(leg, s_mid)
        for _ in range(40):
            if self.track.offset(s_land, xy, self.nominal[leg]) <= 0.99 * self.r:
                break
            s_mid = s_land + 0.9 * (s_mid - s_land)
            xy = self._nominal_at(leg, s_mid)
            e = self.exit(leg, xy, s_mid)
        return xy, e

    def place_exit_rule(self, leg: int, s_land: float) -> tuple[np.ndarray, float]:
        """Foothold passing under the nominal position halfway between touchdown and its own exit.

        Fixed point of ``s_mid = (s_land + exit(s_mid)) / 2`` (a contraction with factor ~1/2),
        where ``exit`` is where a foot put under the nominal position at ``s_mid`` leaves the region.
        """
        s_mid = s_land + self.r
        e = self.exit(leg, self._nominal_at(leg, s_mid), s_mid)
        for _ in range(40):
            if not math.isfinite(e):
                break
            new_mid = 0.5 * (s_land + e)
            if abs(new_mid - s_mid) < 1e-5:
                s_mid = new_mid
                break
            s_mid = new_mid
            e = self.exit(leg, self._nominal_at(leg, s_mid), s_mid)
        e = self.exit(leg, self._nominal_at(leg, s_mid), s_mid)
        return self._inside_at_landing(leg, s_land, s_mid, e)

    def place_mid_rule(self, leg: int, s_land: float, s_next: float) -> tuple[np.ndarray, float]:
        """Foothold passing under the nominal position halfway between touchdown and ``s_next``."""
        s_mid = 0.5 * (s_land + s_next)
        e = self.exit(leg, self._nominal_at(leg, s_mid), s_mid)
        for _ in range(40):  # on curves the foot may leave the region before s_next: re-centre
            if e >= s_next - 1e-6 or not math.isfinite(e):
                break
            new_mid = 0.5 * (s_land + e)
            if abs(new_mid - s_mid) < 1e-5:
                break
            s_mid = new_mid
            e = self.exit(leg, self._nominal_at(leg, s_mid), s_mid)
        return self._inside_at_landing(leg, s_land, s_mid, e)

    def on_terrain(self, leg: int, xy: np.ndarray, prev_z: float, s_land: float, s_next: float) -> np.ndarray:
        """Foothold (3,) sphere centre: terrain height, moved off edges when the gait asks for it."""
        if self.terrain is None:
            return np.array([xy[0], xy[1], self.flat_z + self.fr])
        if self.p.terrain_footholds:
            nom = self.nominal[leg]
            # Inside the region at touchdown and for at least half of the planned stance: a spot
            # further back makes the leg step earlier, but one it would leave at once cannot be
            # fitted into a one-leg-at-a-time schedule.
            s_chk = [s_land]
            if math.isfinite(s_next) and s_next > s_land:
                s_chk.append(s_land + 0.5 * (s_next - s_land))

            def allowed(c: np.ndarray) -> np.ndarray:
                ok = np.ones(len(c), bool)
                for s in s_chk:
                    sxy, syaw = self.track.pose(s)
                    cc, sn = math.cos(syaw[0]), math.sin(syaw[0])
                    dx, dy = c[:, 0] - sxy[0, 0], c[:, 1] - sxy[0, 1]
                    ok &= np.hypot(cc * dx + sn * dy - nom[0], -sn * dx + cc * dy - nom[1]) <= self.r_hard - 1e-3
                return ok

            _, _, yaw = self.track.pose1(s_land)
            kw = dict(previous_z=prev_z - self.fr, foot_radius_m=self.fr, max_step_m=float(self.profile.max_step_m),
                      allowed=allowed, fallback="desired", forward=np.array([math.cos(yaw), math.sin(yaw)]))
            ch = choose_foothold(self.terrain, xy, search_radius_m=self.r, **kw)
            if not ch.flat:
                # No flat spot near the desired one (a foothold planned at the front of its region
                # onto a step edge, with the tread beyond the region): look further before putting
                # the foot on the edge (further back, the stance is shorter, the leg steps sooner).
                wide = choose_foothold(self.terrain, xy, search_radius_m=FOOTHOLD_WIDE_SEARCH_M, **kw)
                if not wide.flat and len(s_chk) > 1:
                    # Still none (the ground round a step's edge no foot may stand on is wider than
                    # the region): a flat spot inside the region at touchdown only; the leg steps
                    # again sooner, and then over the edge.
                    s_chk[:] = s_chk[:1]
                    wide = choose_foothold(self.terrain, xy, search_radius_m=FOOTHOLD_WIDE_SEARCH_M, **kw)
                if wide.flat:
                    ch = wide
            self.unsafe += int(not ch.flat)
            self.high_steps += int(not ch.within_step)
            return np.array([ch.xyz[0], ch.xyz[1], ch.xyz[2] + self.fr])
        z = float(self.ground(xy)[0])
        if not math.isfinite(z):
            raise Unreachable(f"leg {LEG_NAMES[leg]}: terrain height unknown at ({xy[0]:.3f}, {xy[1]:.3f}) m")
        return np.array([xy[0], xy[1], z + self.fr])

    def swing_shape(self, p0: np.ndarray, p1: np.ndarray) -> tuple[float, float]:
        """Apex height and lift fraction of a swing from ``p0`` to ``p1``.

        Flat ground: ``max(z0, z1) + step_height_m``, no vertical-only phase. On terrain the apex
        also clears the highest ground under the swing by ``step_height_m``, and the lift fraction
        is the smallest (up to the gait's ``swing_lift_fraction``) for which the foot sphere keeps
        ``SWING_CLEARANCE_M`` above the terrain all along the swing (a rear leg climbing a stair
        should not first rise straight up behind its hip); if none does, the apex is raised.
        """
        top = max(p0[2], p1[2])
        if self.terrain is None:
            return top + self.p.step_height_m, 0.0
        u = np.linspace(0.0, 1.0, 21)[:, None]
        z = self.ground(p0[:2] + (p1[:2] - p0[:2]) * u)
        z = z[np.isfinite(z)]
        if z.size:
            top = max(top, float(z.max()) + self.fr)
        # Stepping up or down a stair, the leg is already folded (or stretched): lift less above the
        # higher tread (the vertical-first swing clears the edge instead).
        rise = abs(float(p1[2] - p0[2]))
        apex = top + self.p.step_height_m * float(np.clip(1.0 - rise / 0.05, 0.3, 1.0))
        phi = np.linspace(0.0, 1.0, 101)
        d = p1[:2] - p0[:2]
        n = np.linalg.norm(d)
        steps = self.terrain._edge_fn is not None  # a map of steps (terrain.stepped_terrain)
        margin = SWING_EDGE_MARGIN_CELLS * (self.terrain.resolution_m or 0.0) if steps else 0.0
        ahead = d / n * (self.fr + margin) if n > 1e-9 else np.zeros(2)
        a_max = self.p.swing_lift_fraction
        fracs = [0.0] + [a for a in (0.05, 0.1, 0.15, 0.2, 0.25, 0.3) if a <= a_max + 1e-12]
        for _ in range(8):
            for a in fracs:
                path = _swing(p0, p1, apex, phi, a)
                # ground under the sphere's centre, and the highest under its front and back edge
                gs = [self.ground(path[:, :2] + k * ahead) for k in (-1.0, -0.5, 0.0, 0.5, 1.0)]
                g0 = np.where(np.isfinite(gs[2]), gs[2], -np.inf)
                g = np.where(np.isfinite(np.maximum.reduce(gs)), np.maximum.reduce(gs), -np.inf)
                # Clearance over terrain that sticks out above the line between the footholds (a
                # stair edge, a bump); elsewhere (floor, uniform slope) the foot just stays above it.
                frac = (path[:, 0:2] - p0[:2]) @ d / max(n * n, 1e-12)
                rise = (p1[2] - p0[2]) * self.fr / max(n, 1e-12)  # the line across the foot's width
                base = p0[2] + (p1[2] - p0[2]) * frac + abs(rise) - self.fr
                # (not near the footholds: those are on flat spots away from edges by construction)
                obstacle = (g > base + 2e-3) & (phi > 0.15) & (phi < 0.85)
                above = path[:, 2] - self.fr
                if np.all(above >= g0 - 1e-9) and np.all(above[obstacle] >= g[obstacle] + SWING_CLEARANCE_M):
                    return apex, a
            apex += 0.01
        return apex, a_max

    def add_step(self, leg: int, t_lift: float, p0: np.ndarray, p1: np.ndarray, s_lift: float, *,
                 is_ref: bool = False, forced: bool = False, in_place: bool = False) -> _Step:
        apex, lift = self.swing_shape(p0, p1)
        st = _Step(leg, t_lift, t_lift + self.tsw, p0.copy(), p1.copy(), apex, lift, s_lift, is_ref, forced,
                   in_place)
        self.steps.append(st)
        return st

    # ---- phases ----
    def run(self) -> dict[str, Any]:
        st = self.state
        feet = np.array(st.feet_world, dtype=np.float64)
        land_t = np.full(4, -np.inf)
        t = 0.0
        standing = st.standing
        gap = self.p.shift_time_s if self.static else 0.0

        # Reference leg: on a standing start the candidate with the shortest interval (outside of the turn).
        # A continued plan keeps its reference leg. Every plan starts from rest (the paper's robot
        # stops to look), so the cycle is re-derived for the new path's start-up either way.
        d0 = float(self.s_of_t(self.tsw))
        best = None
        for c in self.candidates:
            _, e = self.place_exit_rule(c, d0)
            if best is None or e < best[1] * (1 - _SWITCH_HYSTERESIS):
                best = (c, e)
        # (a plan continuing one that walked the other way re-chooses: its reference is no candidate)
        ref = best[0] if standing or st.reference_leg not in self.candidates else st.reference_leg
        _, e_ref = self.place_exit_rule(ref, d0)
        next_s = np.full(4, np.inf)
        interval = e_ref if math.isfinite(e_ref) else 2 * self.r + d0
        # Standing: feet closer than 5 mm to their start-up footholds stay; continued plans re-stagger
        # only feet more than 1 cm off (usually none or one).
        tol = _AT_NOMINAL_M if standing else 0.01

        # ---- gait initiation: step in place to the staggered footholds of a steady cycle ----
        if self.track.length > 0:
            d0 = float(self.s_of_t(self.tsw))
            fr = _fractions(self.static, ref, self.order)
            order = sorted((f, leg) for leg, f in fr.items() if f > 0)
            groups: list[list[int]] = []
            for f, leg in order:
                if groups and not self.static and fr[groups[-1][0]] == f:
                    groups[-1].append(leg)
                else:
                    groups.append([leg])
            for group in groups:
                moved = False
                t_lift = t + gap
                for leg in group:
                    f = fr[leg]
                    s_mid = f * interval - 0.5 * (interval - d0)
                    xy = self.track.to_world(s_mid, self.nominal[leg])[0]
                    p1 = self.on_terrain(leg, xy, feet[leg, 2], 0.0, f * interval)
                    if np.linalg.norm(p1 - feet[leg]) < tol:
                        continue
                    self.add_step(leg, t_lift, feet[leg], p1, 0.0, in_place=True)
                    feet[leg] = p1
                    land_t[leg] = t_lift + self.tsw
                    moved = True
                if moved:
                    t = t_lift + self.tsw
            for leg, f in fr.items():
                next_s[leg] = f * interval
            next_s[ref] = 0.0
        # Static gaits: time for the body shift before the first swing; trot: a short pause with
        # four feet down after the in-place steps.
        t_walk0 = t + gap if self.static else t + 0.1

        # ---- walking: the paper's event loop in body progress s ----
        exit_s = np.array([self.exit(leg, feet[leg, :2], 0.0) for leg in range(4)])
        fr = _fractions(self.static, ref, self.order)
        S = self.track.length
        s_now = 0.0
        guard = 0
        max_steps = int(40 * (S / max(self.r, 1e-3) + 10))
        while True:
            guard += 1
            if guard > max_steps:
                raise InvalidInput("gait planning did not converge (too many steps); check the path and parameters")
            eff = np.minimum(next_s, exit_s)
            prio = [(eff[leg], 0 if leg == ref else (1 if leg in self.candidates else 2), self.rank[leg], leg)
                    for leg in range(4)]
            s_l, _, _, leg = min(prio)
            if not s_l < S - 1e-9:
                break
            s_l = max(s_l, s_now)
            forced = bool(exit_s[leg] < next_s[leg] - 1e-4)
            t_l = t_walk0 + self.t_of_s(s_l)
            # Never lift a foot that is still in the air, nor (static gaits) while another leg swings;
            # in a trot only the diagonal partner may swing at the same time.
            blockers = [j for j in range(4) if j != leg and (self.static or j != _DIAGONAL[leg])]
            t_free = max([land_t[leg]] + [land_t[j] + (gap * 0.5 if self.static else 0.0) for j in blockers])
            if t_l < t_free:
                t_l = t_free
                s_l = float(self.s_of_t(t_l - t_walk0))
                if not s_l < S - 1e-9:
                    break
            s_now = s_l
            if self.track.offset(s_l, feet[leg, :2], self.nominal[leg]) > self.r_hard - 1e-3:
                # The foot had to stay down past its region (a swing still in the air): the body
                # is too fast here for this gait; the caller slows this stretch and re-plans.
                self.overruns.append((min(exit_s[leg], s_l) - interval, s_l))
            t_land = t_l + self.tsw
            s_land = float(self.s_of_t(t_land - t_walk0))
            is_ref = leg == ref
            if not is_ref and leg in self.candidates:
                # Reference-leg switching: compare this leg's interval with the reference leg's next one.
                # Intervals are compared from touchdown (the stance distance), which makes the choice
                # depend on the curve only, not on the body speeding up or slowing down in between.
                _, e_c = self.place_exit_rule(leg, s_land)
                d_c = e_c - s_land
                s_r1 = max(eff[ref], s_l)
                s_r1_land = float(self.s_of_t(self.t_of_s(s_r1) + self.tsw))
                _, e_r = self.place_exit_rule(ref, s_r1_land)
                d_r = e_r - s_r1_land
                if math.isfinite(d_c) and d_c < d_r * (1 - _SWITCH_HYSTERESIS):
                    ref = leg
                    is_ref = True
                    self.switches += 1
                    fr = _fractions(self.static, ref, self.order)
            if is_ref:
                xy, e = self.place_exit_rule(leg, s_land)
                d_ref = e - s_l
                D = d_ref if math.isfinite(d_ref) else interval
                for j, f in fr.items():
                    if f > 0 and math.isfinite(exit_s[j]):
                        D = min(D, (exit_s[j] - s_l) / f)
                # ... but not below what the swings allow at the current speed (one swing plus a shift
                # window per quarter cycle for static gaits, one swing per half cycle for the trot):
                # a leg that still leaves early then steps at its exit (and the stretch is slowed).
                slot = self.tsw + (0.5 * self.p.shift_time_s if self.static else 0.0)
                d_min = (4.0 if self.static else 2.0) * (float(self.s_of_t(t_l - t_walk0 + slot)) - s_l)
                D = max(D, min(d_min, d_ref if math.isfinite(d_ref) else d_min), 1e-4)
                if D < d_ref - 1e-6:
                    xy, e = self.place_mid_rule(leg, s_land, s_l + D)
                interval = D
                next_s[leg] = s_l + D
                for j, f in fr.items():
                    if f == 0.0 and land_t[j] > t_l:
                        continue  # the trot partner already lifted with (or just before) this step
                    next_s[j] = s_l + f * D
                s_next = s_l + D
            else:
                s_next = s_l + interval
                xy, e = self.place_mid_rule(leg, s_land, s_next)
                next_s[leg] = np.inf
            p1 = self.on_terrain(leg, xy, feet[leg, 2], s_land, s_next)
            self.add_step(leg, t_l, feet[leg], p1, s_l, is_ref=is_ref, forced=forced)
            self.forced += int(forced)
            feet[leg] = p1
            land_t[leg] = t_land
            exit_s[leg] = self.exit(leg, p1[:2], s_land)
            if is_ref and exit_s[leg] > next_s[leg] - 1e-6:
                exit_s[leg] = max(exit_s[leg], next_s[leg])  # on schedule (not a rounding-early exit)
            if not self.static:
                # Trot: a diagonal pair always steps together, whichever of the two triggered it.
                j = _DIAGONAL[leg]
                if land_t[j] <= t_l:
                    next_s[j] = s_l

        t_walk1 = t_walk0 + self.t_walk
        t = max(t_walk1, float(np.max(land_t)) if np.isfinite(land_t).any() else t_walk1)

        # ---- end stance: feet back under the hips at the final pose ----
        final_ref = ref
        if self.end_stance:
            eff = np.minimum(next_s, exit_s)
            if self.static:
                k0 = self.first_min(eff)
                k = self.order.index(k0)
                seq = [[self.order[(k + j) % 4]] for j in range(4)]
            else:
                first = self.first_min(eff)
                seq = [[first, _DIAGONAL[first]], [leg for leg in range(4) if leg not in (first, _DIAGONAL[first])]]
            for group in seq:
                t_lift = t + gap
                moved = False
                for leg in group:
                    xy = self.track.to_world(S, self.nominal[leg])[0]
                    p1 = self.on_terrain(leg, xy, feet[leg, 2], S, math.inf)
                    if np.linalg.norm(p1 - feet[leg]) < _AT_NOMINAL_M:
                        continue
                    self.add_step(leg, t_lift, feet[leg], p1, S, in_place=True)
                    feet[leg] = p1
                    moved = True
                if moved:
                    t = t_lift + self.tsw
            t += gap  # re-centre the body
            next_s[:] = np.inf
            interval = float("nan")
        else:
            next_s = np.maximum(next_s - S, 0.0)
        t_end = max(t, t_walk1)
        return {"t_walk0": t_walk0, "t_walk1": t_walk1, "t_end": t_end, "feet": feet, "ref": final_ref,
                "next_s": next_s, "interval": interval, "standing": bool(self.end_stance)}

    # ---- sampling at the control rate ----
    def gait_pose_at(self, t: np.ndarray, t_walk0: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = np.interp(t - t_walk0, self.t_grid, self.s_grid)  # clamps to [0, S] outside the walk
        xy, yaw = self.track.pose(s)
        return s, xy, yaw


def _smoothstep(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def _swing(p0: np.ndarray, p1: np.ndarray, apex: float, phi: np.ndarray, lift_fraction: float) -> np.ndarray:
    """Swing positions (M, 3) at phases ``phi`` in [0, 1].

    Horizontal: a smoothstep between the footholds, after ``lift_fraction`` of the swing spent
    lifting straight up (and before the same spent setting down). Height: a smoothstep from the
    lift-off to the touchdown height over the whole swing (with no lift fraction the foot follows a
    uniform slope) plus a bump ``16 phi^2 (1 - phi)^2`` reaching ``apex`` at mid-swing. Both have
    zero velocity at lift-off and touchdown.
    """
    a = lift_fraction
    u = (phi - a) / max(1.0 - 2.0 * a, 1e-9)
    h = _smoothstep(u)
    out = np.empty((phi.size, 3))
    out[:, :2] = p0[:2] + (p1[:2] - p0[:2]) * h[:, None]
    z0, z1 = float(p0[2]), float(p1[2])
    ph = np.clip(phi, 0.0, 1.0)
    bump = 16.0 * ph**2 * (1.0 - ph) ** 2
    # the height change is spread over the whole swing (not only its horizontal part)
    out[:, 2] = z0 + (z1 - z0) * _smoothstep(ph) + (apex - 0.5 * (z0 + z1)) * bump
    return out


def _project_into(poly_xy: np.ndarray, point: np.ndarray, inset: float) -> np.ndarray:
    """Closest point to ``point`` inside the convex polygon ``poly_xy`` shrunk by ``inset``."""
    from shapely.geometry import Point, Polygon
    from shapely.ops import nearest_points

    poly = Polygon(poly_xy).convex_hull
    shrunk = poly.buffer(-inset, join_style="mitre")
    if shrunk.is_empty or shrunk.area <= 0:
        c = poly.representative_point() if not poly.is_empty else Point(point)
        return np.array([c.x, c.y])
    pt = Point(point[0], point[1])
    if shrunk.contains(pt):
        return np.asarray(point, dtype=np.float64).copy()
    q = nearest_points(shrunk, pt)[0]
    return np.array([q.x, q.y])


def support_margin(feet_xy: np.ndarray, contacts: np.ndarray, com_xy: np.ndarray) -> np.ndarray:
    """Signed distance of the centre of mass to the support polygon's edge (positive inside) [m].

    Parameters
    ----------
    feet_xy : ndarray, shape (T, 4, 2)
        Foot positions in the ground plane [m].
    contacts : ndarray, shape (T, 4), bool
        Feet in stance.
    com_xy : ndarray, shape (T, 2)
        Ground projection of the centre of mass [m].

    Returns
    -------
    ndarray, shape (T,)
        Margin [m]: for >= 3 feet down the distance inside the convex hull (negative outside),
        for 2 feet minus the distance to the segment, for fewer ``-inf``.
    """
    feet_xy = np.asarray(feet_xy, dtype=np.float64)
    contacts = np.asarray(contacts, dtype=bool)
    com_xy = np.asarray(com_xy, dtype=np.float64)
    T = feet_xy.shape[0]
    out = np.full(T, -np.inf)
    for k in range(T):
        pts = feet_xy[k][contacts[k]]
        c = com_xy[k]
        if len(pts) >= 3:
            # Convex hull in CCW order (<= 4 points: sort by angle around the centroid, drop non-convex).
            cen = pts.mean(axis=0)
            order = np.argsort(np.arctan2(pts[:, 1] - cen[1], pts[:, 0] - cen[0]))
            hull = _hull(pts[order])
            m = np.inf
            inside = True
            for i in range(len(hull)):
                a, b = hull[i], hull[(i + 1) % len(hull)]
                e = b - a
                L = math.hypot(e[0], e[1])
                if L < 1e-12:
                    continue
                cr = (e[0] * (c[1] - a[1]) - e[1] * (c[0] - a[0])) / L
                inside &= cr >= 0
                m = min(m, cr)
            if inside:
                out[k] = m
            else:
                out[k] = -min(_seg_dist(c, hull[i], hull[(i + 1) % len(hull)]) for i in range(len(hull)))
        elif len(pts) == 2:
            out[k] = -_seg_dist(c, pts[0], pts[1])
    return out


def _hull(pts: np.ndarray) -> np.ndarray:
    """Convex hull (CCW) of a few points already sorted by angle (monotone chain for safety)."""
    p = sorted(map(tuple, pts))
    if len(p) <= 2:
        return np.array(p)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for q in p:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], q) <= 0:
            lower.pop()
        lower.append(q)
    upper: list = []
    for q in reversed(p):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], q) <= 0:
            upper.pop()
        upper.append(q)
    return np.array(lower[:-1] + upper[:-1])


def _seg_dist(c: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    e = b - a
    L2 = float(e @ e)
    u = 0.0 if L2 < 1e-18 else float(np.clip((c - a) @ e / L2, 0.0, 1.0))
    return float(np.hypot(*(c - (a + u * e))))


# ---------------------------------------------------------------------------------------------
# Public API
# ---------------------------------------------------------------------------------------------


def _resolve(gait: str, *, speed_mps: float | None, step_height_m: float | None, swing_time_s: float | None,
             reach_radius_m: float | None, stability_margin_m: float | None, accel_mps2: float | None,
             control_hz: float, shift_time_s: float | None = None) -> GaitPreset:
    p = get_preset(gait)
    changes = {k: v for k, v in {"speed_mps": speed_mps, "step_height_m": step_height_m,
                                 "swing_time_s": swing_time_s, "reach_radius_m": reach_radius_m,
                                 "stability_margin_m": stability_margin_m, "accel_mps2": accel_mps2,
                                 "shift_time_s": shift_time_s}.items()
               if v is not None}
    for k, v in changes.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InvalidInput(f"{k} must be a finite number, got {v!r}")
    for k in ("speed_mps", "swing_time_s", "reach_radius_m", "accel_mps2"):
        if k in changes and changes[k] <= 0:
            raise InvalidInput(f"{k} must be positive, got {changes[k]}")
    for k in ("step_height_m", "stability_margin_m", "shift_time_s"):
        if k in changes and changes[k] < 0:
            raise InvalidInput(f"{k} must be >= 0, got {changes[k]}")
    if isinstance(control_hz, bool) or not isinstance(control_hz, (int, float)) or not (control_hz >= 10.0):
        raise InvalidInput(f"control_hz must be >= 10 Hz (the paper's servos take targets at 50 Hz), got {control_hz}")
    if control_hz > 2000:
        raise InvalidInput(f"control_hz {control_hz} is unreasonably high (max 2000 Hz)")
    return p.with_(**changes)


def _reach_radius(profile: Any, r_max: float, body_height: float, margin: float) -> float:
    """Largest radius <= r_max whose whole disc around the nominal feet is IK-reachable."""
    from quadnav.gait.kinematics import reachable

    ang = np.linspace(0.0, 2 * np.pi, 24, endpoint=False)
    base = np.asarray(profile.stance_feet, dtype=np.float64).copy()
    base[:, 2] = -body_height

    def ok(r: float) -> bool:
        pts = np.broadcast_to(base, (ang.size, 4, 3)).copy()
        pts[:, :, 0] += (r + margin) * np.cos(ang)[:, None]
        pts[:, :, 1] += (r + margin) * np.sin(ang)[:, None]
        return bool(np.all(reachable(profile, pts)))

    if not reachable(profile, base[None]).all():
        raise Unreachable(f"the nominal stance at body height {body_height:.3f} m is outside the legs' workspace")
    if ok(r_max):
        return r_max
    lo, hi = 0.0, r_max
    for _ in range(20):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    if lo < 0.01:
        raise Unreachable(f"the legs cannot reach even 1 cm around their nominal footholds at body height "
                          f"{body_height:.3f} m")
    return lo


def _check_feasible(p: GaitPreset, r: float) -> None:
    """Reject speed/swing pairs for which the gait cannot keep its feet down as it must."""
    d_sw = p.speed_mps * p.swing_time_s
    D = 2 * r + d_sw
    if p.static:
        # One quarter cycle must hold a swing plus a four-feet-down window of shift_time_s / 2 for
        # the body shift to the next support triangle: v (T_sw + w) <= (2 r + v T_sw) / 4.
        w = 0.5 * p.shift_time_s
        v_max = r / (2.0 * (0.75 * p.swing_time_s + w))
        if p.speed_mps > v_max * (1 + 1e-9):
            raise InvalidInput(
                f"a statically stable {p.name} at {p.speed_mps} m/s with {p.swing_time_s} s swings, a "
                f"{r * 100:.1f} cm reach and {w:.3f} s body-shift windows cannot keep three feet down with the "
                f"body shifted in time; use speed_mps <= {v_max:.3f}, shorter swings or a shorter shift_time_s"
            )
    elif d_sw >= D / 2:
        v_max = 2 * r / p.swing_time_s
        raise InvalidInput(
            f"a trot at {p.speed_mps} m/s with {p.swing_time_s} s swings and a {r * 100:.1f} cm reach would lift "
            f"both diagonal pairs at once; use speed_mps < {v_max:.3f} or shorter swings"
        )


def _check_state(state: GaitState | None, profile: Any, x: float, y: float, yaw: float, body_height: float,
                 terrain: Terrain | None) -> GaitState:
    if state is None:
        gz = 0.0
        if terrain is not None:
            z = terrain.height(np.array([[x, y]]))[0]
            gz = float(z) if math.isfinite(z) else 0.0
        st = GaitState.standing_at(profile, x=x, y=y, yaw=yaw, ground_z=gz, body_height_m=body_height)
        if terrain is not None:
            f = np.array(st.feet_world)
            z = terrain.height(f[:, :2])
            f[:, 2] = np.where(np.isfinite(z), z, gz) + profile.foot_radius_m
            st = GaitState(f, st.body_pose, st.gait_pose)
        return st
    if not isinstance(state, GaitState):
        raise InvalidInput(f"initial_state must be a GaitState, got {type(state).__name__}")
    dxy = math.hypot(state.gait_pose[0] - x, state.gait_pose[1] - y)
    dyaw = abs((state.gait_pose[2] - yaw + math.pi) % (2 * math.pi) - math.pi)
    if state.standing and dxy <= 0.10 and dyaw <= math.radians(30):
        # A standing robot (e.g. GaitState.measured) facing a little off the path's first tangent:
        # the gait frame starts on the path; the body turns toward it with all feet down (blended
        # over the first shift window) and the feet step in place to the start-up footholds.
        return replace(state, gait_pose=np.array([x, y, yaw]))
    if dxy > 0.10 or dyaw > math.radians(30):
        raise InvalidInput(
            f"the path starts {dxy * 100:.1f} cm and {math.degrees(dyaw):.0f} deg away from the robot's gait pose "
            f"({state.gait_pose[0]:.3f}, {state.gait_pose[1]:.3f}, {math.degrees(state.gait_pose[2]):.0f} deg); "
            "start the path at the robot (and turn on the spot first for a large heading change)"
        )
    return state


def _plan(track: _Track, profile: Any, p: GaitPreset, *, gait: str, control_hz: float, terrain: Terrain | None,
          initial_state: GaitState | None, end_stance: bool, body_height_m: float | None,
          spot_turn: bool, reverse: bool = False) -> PlannedGait:
    """Plan on ``track`` (yaw: the direction of motion); ``reverse``: the body faces away from it."""
    from quadnav.gait.kinematics import feet_world_to_body

    h = profile.body_height_m if body_height_m is None else float(body_height_m)
    if not (math.isfinite(h) and h > 0):
        raise InvalidInput(f"body_height_m must be positive, got {body_height_m}")
    r = _reach_radius(profile, p.reach_radius_m, h, margin=0.01)
    p = p.with_(reach_radius_m=r)
    _check_feasible(p, r * (1.0 - STEP_SLACK))
    xy0, yaw0 = track.pose(0.0)
    # Body heading = track yaw + flip: walking backwards, turned by pi (the start in (-pi, pi]).
    flip = (math.pi if float(yaw0[0]) <= 0.0 else -math.pi) if reverse else 0.0
    state = _check_state(initial_state, profile, float(xy0[0, 0]), float(xy0[0, 1]), float(yaw0[0]) + flip, h,
                         terrain)
    fr = float(profile.foot_radius_m)
    flat_z = float(np.mean(state.feet_world[:, 2]) - fr)
    # Plan; where a leg could not lift in time (the schedule asked for more steps per second than
    # the swings allow, e.g. entering a bend or speeding up), slow the body there and plan again.
    scale = np.ones(track.n)
    slowdowns = 0
    for _attempt in range(6):
        pl = _Planner(track, profile, p, control_hz=control_hz, terrain=terrain, state=state,
                      end_stance=end_stance, body_height=h, flat_z=flat_z, spot_turn=spot_turn, speed_scale=scale,
                      reverse=reverse)
        res = pl.run()
        if not pl.overruns:
            break
        for s_a, s_b in pl.overruns:
            i0 = int(np.clip(math.floor(track.index(s_a)), 0, track.n - 1))
            i1 = int(np.clip(math.ceil(track.index(s_b)), 0, track.n - 1))
            scale[i0:i1 + 1] *= 0.7
        slowdowns += 1
    t_walk0, t_end = res["t_walk0"], res["t_end"]

    n = int(math.ceil(t_end * control_hz - 1e-9)) + 1
    t = np.arange(n) / control_hz
    s, gxy, gyaw = pl.gait_pose_at(t, t_walk0)
    if reverse:
        gyaw = gyaw + flip  # from here on the body's heading on the curve

    # Feet and contacts.
    feet = np.broadcast_to(state.feet_world, (n, 4, 3)).copy()
    contacts = np.ones((n, 4), bool)
    support_z = feet[:, :, 2].copy()  # per-leg height used for body height / pitch
    steps = sorted(pl.steps, key=lambda st: (st.t_lift, st.leg))
    for leg in range(4):
        ls = [st for st in steps if st.leg == leg]
        if not ls:
            continue
        lifts = np.array([st.t_lift for st in ls])
        idx = np.searchsorted(lifts, t, side="right") - 1
        for k, st in enumerate(ls):
            after = idx == k
            swing = after & (t < st.t_land)
            stance = after & ~swing
            feet[stance, leg] = st.p1
            support_z[stance, leg] = st.p1[2]
            if np.any(swing):
                phi = (t[swing] - st.t_lift) / (st.t_land - st.t_lift)
                feet[swing, leg] = _swing(st.p0, st.p1, st.apex, phi, st.lift)
                contacts[swing, leg] = False
                support_z[swing, leg] = st.p0[2] + (st.p1[2] - st.p0[2]) * _smoothstep(phi)

    # Body height and pitch from the feet (terrain), yaw from the curve.
    ground = support_z - fr
    nominal = np.asarray(profile.stance_feet, dtype=np.float64)
    dx = float(nominal[[FR, FL], 0].mean() - nominal[[RR, RL], 0].mean())
    dz = ground[:, [FR, FL]].mean(axis=1) - ground[:, [RR, RL]].mean(axis=1)
    # Pitch follows the slope / stair, limited so that a rear leg swinging up a stair stays within
    # its hip range (with 11/13 cm legs a 10 cm stair at full pitch, ~28 deg, is not reachable).
    max_pitch = math.radians(MAX_BODY_PITCH_DEG)
    pitch = np.clip(-np.arctan2(dz, dx), -max_pitch, max_pitch)
    if terrain is None and np.allclose(ground, ground[0, 0]):
        pitch[:] = 0.0
    # Body height: the body z that gives each leg its nominal vertical extension ``h`` at this pitch
    # (hip z = body z - sin(pitch) * hip_x), averaged over the legs, but never stretching any leg
    # more than MAX_EXTRA_EXTENSION_M beyond it (a stair's lower feet).
    z_leg = support_z + h + np.sin(pitch)[:, None] * np.asarray(profile.hip_xyz, dtype=np.float64)[:, 0]
    z_stance_min = np.where(contacts, z_leg, np.inf).min(axis=1)
    z = np.minimum(z_leg.mean(axis=1), z_stance_min + MAX_EXTRA_EXTENSION_M)
    if not np.allclose(z, z[0]):
        # The stance set changes at every lift-off; smooth over a swing so the body does not jerk.
        from scipy.ndimage import uniform_filter1d

        win = max(1, int(round(p.swing_time_s * control_hz)))
        z = uniform_filter1d(z, size=win, mode="nearest")

    # Body shift (static gaits) / blend of the initial state's offset.
    com_local = np.asarray(getattr(profile, "com_xyz", np.zeros(3)), dtype=np.float64)[:2]
    c, sn = np.cos(gyaw), np.sin(gyaw)
    com_base = gxy + np.stack([c * com_local[0] - sn * com_local[1], sn * com_local[0] + c * com_local[1]], -1)
    # Offset of the robot's actual body from the new track's start (the previous plan's body shift
    # plus any small mismatch between its end and this path's start): blended out below.
    d0 = np.asarray(state.body_pose[:2]) - gxy[0]
    dyaw0 = float((state.body_pose[5] - gyaw[0] + math.pi) % (2 * math.pi) - math.pi)
    knots_t = [0.0]
    knots_d = [d0]
    if p.static:
        inset = p.stability_margin_m + ZMP_EXTRA_INSET_M
        by_leg = [[st for st in steps if st.leg == leg] for leg in range(4)]
        lifts = [np.array([st.t_lift for st in b]) for b in by_leg]
        for st in steps:
            for tk in (st.t_lift, st.t_land):
                k = min(int(round(tk * control_hz)), n - 1)
                # Feet at that instant: the swing leg is excluded; others are in stance (static gait).
                sup = [j for j in range(4) if j != st.leg]
                fxy = _feet_at(by_leg, lifts, state.feet_world, sup, tk)
                cb = _interp_rows(t, com_base, tk)
                knots_t.append(tk)
                knots_d.append(_project_into(fxy, cb, inset) - cb)
        if end_stance:
            knots_t.append(t_end)
            knots_d.append(np.zeros(2))
    else:
        knots_t.append(min(max(p.shift_time_s, 0.2), t_end))
        knots_d.append(np.zeros(2))
    kt = np.array(knots_t)
    kd = np.array(knots_d)
    order = np.argsort(kt, kind="stable")
    kt, kd = kt[order], kd[order]
    shift = np.stack([np.interp(t, kt, kd[:, 0]), np.interp(t, kt, kd[:, 1])], -1)
    if p.static and n > 2:
        # The knots put the centre of mass inside each support triangle, but a piecewise-linear
        # shift accelerates the body in jolts (up to ~3.5 m/s^2 in the short four-feet windows),
        # which moves the zero-moment point up to 6 cm and tipped the robot in MuJoCo. Treat the
        # knot trajectory as the ZMP to realise and solve the linear inverted pendulum for the CoM.
        com_z = h + float(np.asarray(getattr(profile, "com_xyz", np.zeros(3)), dtype=np.float64)[2])
        shift = _lipm_com(com_base + shift, 1.0 / control_hz, math.sqrt(com_z / 9.81)) - com_base
    yaw_off = dyaw0 * np.clip(1.0 - t / max(p.shift_time_s, 0.2), 0.0, 1.0)
    roll = np.zeros(n)
    if initial_state is not None:
        # Blend the previous plan's roll/pitch/z into this one over the first ticks (continuity).
        w = np.clip(1.0 - t / max(p.shift_time_s, 0.2), 0.0, 1.0)
        roll = state.body_pose[3] * w
        pitch = pitch + (float(state.body_pose[4]) - pitch[0]) * w
        z = z + (float(state.body_pose[2]) - z[0]) * w
    body = np.empty((n, 6))
    body[:, :2] = gxy + shift
    body[:, 2] = z
    body[:, 3] = roll
    body[:, 4] = pitch
    body[:, 5] = gyaw + yaw_off

    feet_body = feet_world_to_body(feet, body)
    stepped = terrain is not None and terrain._edge_fn is not None
    q, ik_clipped, ik_clip_max = _joint_targets(profile, feet_body, gait=gait, control_hz=control_hz,
                                                 tolerance_m=TERRAIN_IK_TOLERANCE_M if stepped else 0.0)

    ref0 = _initial_ref(steps, state.reference_leg) if state.standing else state.reference_leg
    ref_t = _reference_timeline(steps, t, ref0)
    footholds = np.array([[st.t_land, st.leg, *st.p1] for st in steps], dtype=np.float64).reshape(-1, 5)
    final = GaitState(
        feet_world=res["feet"], body_pose=body[-1], gait_pose=np.array([gxy[-1, 0], gxy[-1, 1], gyaw[-1]]),
        reference_leg=res["ref"], next_step_m=res["next_s"], interval_m=res["interval"],
        standing=res["standing"], t_s=float(t[-1]))
    meta = {
        "steps": np.array([[st.t_lift, st.t_land, st.leg, st.s_lift, st.is_ref, st.forced, st.in_place]
                           for st in steps], dtype=np.float64).reshape(-1, 7),
        "reach_radius_m": r,
        "forced_steps": pl.forced,
        "reference_switches": pl.switches,
        "unsafe_footholds": pl.unsafe,
        "steps_above_max_step": pl.high_steps,
        "slowdowns": slowdowns,
        "overruns": len(pl.overruns),  # left after the last attempt (feet briefly outside their region)
        "ik_clipped_samples": ik_clipped,  # (sample, leg) targets put at the workspace's edge (terrain)
        "ik_clip_max_m": ik_clip_max,  # largest distance of such a clipped foot from its target [m]
        "min_speed_scale": float(scale.min()),
        "walked_m": float(s[-1]),
        "path_length_m": track.length,
        "phase_times": (t_walk0, res["t_walk1"], t_end),
        "gait_xy": gxy,
        "gait_yaw": gyaw,
        "body_shift": shift,
        "reverse": bool(reverse),
        "params": {k: getattr(p, k) for k in ("speed_mps", "step_height_m", "swing_time_s", "reach_radius_m",
                                               "stability_margin_m", "accel_mps2", "swing_lift_fraction")}
        | {"body_height_m": h, "control_hz": control_hz, "static": p.static, "spot_turn": spot_turn},
    }
    return PlannedGait(t=t, body_pose=body, feet_world=feet, feet_body=feet_body, contacts=contacts,
                       reference_leg=ref_t, joint_targets=q, gait=gait, footholds=footholds, state=final, meta=meta)


def _joint_targets(profile: Any, feet_body: np.ndarray, *, gait: str, control_hz: float,
                   tolerance_m: float) -> tuple[np.ndarray, int, float]:
    """Joint targets (T, 4, 3) of body-frame feet, clipping targets at most ``tolerance_m`` outside reach.

    Parameters
    ----------
    profile : RobotProfile
    feet_body : ndarray, shape (T, 4, 3)
        Foot sphere centres in the body frame [m].
    gait : str
        For the message.
    control_hz : float
        For the message.
    tolerance_m : float
        A target the legs cannot reach is replaced by the nearest one they can (the IK projected
        onto the workspace and the joints clipped to their limits) when the foot of the clipped
        joints (:func:`quadnav.gait.kinematics.leg_fk`) is within this distance of it [m]; 0: none.

    Returns
    -------
    q : ndarray, shape (T, 4, 3)
        Joint angles [rad].
    n_clipped : int
        Number of (sample, leg) targets clipped.
    max_clip_m : float
        Largest distance of a clipped foot from its target [m] (0 if none).

    Raises
    ------
    Unreachable
        A target further than ``tolerance_m`` outside what the leg can reach (or any, with 0).
    """
    from quadnav.gait.kinematics import leg_fk, workspace_check

    chk = workspace_check(profile, feet_body)
    if np.all(chk.ok):
        return chk.q, 0, 0.0
    bad = ~chk.ok
    miss = np.linalg.norm(leg_fk(profile, chk.q) - feet_body, axis=-1)
    if tolerance_m > 0 and np.all(miss[bad] <= tolerance_m):
        return chk.q, int(bad.sum()), float(miss[bad].max())
    far = np.argwhere(bad & (miss > tolerance_m))
    msgs = [f"{chk.describe(tuple(int(i) for i in b))} (foot {miss[tuple(b)] * 1e3:.0f} mm off)" for b in far[:3]]
    more = f" (and {len(far) - 3} more)" if len(far) > 3 else ""
    raise Unreachable(f"{gait} plan needs an unreachable foot target (samples at {control_hz:g} Hz): "
                      + "; ".join(msgs) + more)


def _lipm_com(zmp: np.ndarray, dt: float, tau: float) -> np.ndarray:
    """Centre-of-mass path (T, 2) whose linear-inverted-pendulum ZMP is ``zmp`` (T, 2).

    Solves ``x - tau^2 x'' = zmp`` (``tau = sqrt(z_com / g)``) by central differences with the
    CoM at rest at both ends (``x = zmp`` at the first and last sample, where all feet are down).
    """
    from scipy.linalg import solve_banded

    n = zmp.shape[0]
    a = tau * tau / (dt * dt)
    ab = np.zeros((3, n))
    ab[0, 1:] = -a
    ab[1, :] = 1.0 + 2.0 * a
    ab[2, :-1] = -a
    ab[1, 0] = ab[1, -1] = 1.0
    ab[0, 1] = 0.0
    ab[2, -2] = 0.0
    return solve_banded((1, 1), ab, np.asarray(zmp, dtype=np.float64))


def _interp_rows(t: np.ndarray, a: np.ndarray, tk: float) -> np.ndarray:
    return np.array([np.interp(tk, t, a[:, 0]), np.interp(tk, t, a[:, 1])])


def _feet_at(by_leg: list[list[_Step]], lifts: list[np.ndarray], initial: np.ndarray, legs: list[int],
             tk: float) -> np.ndarray:
    """xy of the feet ``legs`` at time ``tk``: the last touchdown at or before it (lift-off point mid-swing)."""
    out = []
    for leg in legs:
        k = int(np.searchsorted(lifts[leg], tk + 1e-9, side="right")) - 1
        if k < 0:
            out.append(np.asarray(initial[leg, :2], dtype=np.float64))
        else:
            st = by_leg[leg][k]
            out.append(st.p1[:2] if st.t_land <= tk + 1e-9 else st.p0[:2])
    return np.array(out)


def _initial_ref(steps: list[_Step], fallback: int) -> int:
    for st in steps:
        if st.is_ref:
            return st.leg
    return fallback


def _reference_timeline(steps: list[_Step], t: np.ndarray, ref0: int) -> np.ndarray:
    ref = np.full(t.shape, ref0, dtype=np.int64)
    for st in steps:
        if st.is_ref:
            ref[t >= st.t_lift] = st.leg
    return ref


def plan_gait_with_state(path: BezierPath, profile: Any, *, gait: str = "trot", speed_mps: float | None = None,
                         control_hz: float = 50.0, step_height_m: float | None = None,
                         swing_time_s: float | None = None, reach_radius_m: float | None = None,
                         terrain: HeightMap | Any | None = None, initial_state: GaitState | None = None,
                         stop_distance_m: float | None = None, end_stance: bool = True,
                         body_height_m: float | None = None, stability_margin_m: float | None = None,
                         accel_mps2: float | None = None, shift_time_s: float | None = None,
                         reverse: bool = False) -> tuple[PlannedGait, GaitState]:
    """Plan a gait along ``path`` and return it with the state at its end.

    Same parameters as :func:`plan_gait`; returns ``(plan, final_state)``.
    """
    if not isinstance(path, BezierPath):
        raise InvalidInput(f"path must be a BezierPath, got {type(path).__name__}")
    if gait not in GAIT_NAMES:
        get_preset(gait)  # raises with the list of names
    if not isinstance(reverse, bool):
        raise InvalidInput(f"reverse must be True or False, got {reverse!r}")
    p = _resolve(gait, speed_mps=speed_mps, step_height_m=step_height_m, swing_time_s=swing_time_s,
                 reach_radius_m=reach_radius_m, stability_margin_m=stability_margin_m, accel_mps2=accel_mps2,
                 control_hz=control_hz, shift_time_s=shift_time_s)
    ter = as_terrain(terrain, frame=path.frame)
    foot_xy = np.asarray(profile.stance_feet, dtype=np.float64)[:, :2]
    # (walking backwards the track's frame, x along the motion, is the body frame turned by pi)
    track = _path_track(path, -foot_xy if reverse else foot_xy)
    if stop_distance_m is not None:
        if isinstance(stop_distance_m, bool) or not isinstance(stop_distance_m, (int, float)) \
                or not math.isfinite(stop_distance_m) or stop_distance_m <= 0:
            raise InvalidInput(f"stop_distance_m must be a positive number, got {stop_distance_m!r}")
        track.length = min(track.length, float(stop_distance_m))
    plan = _plan(track, profile, p, gait=gait, control_hz=float(control_hz), terrain=ter,
                 initial_state=initial_state, end_stance=bool(end_stance), body_height_m=body_height_m,
                 spot_turn=False, reverse=reverse)
    return plan, plan.state


def plan_gait(path: BezierPath, profile: Any, *, gait: str = "trot", speed_mps: float | None = None,
              control_hz: float = 50.0, step_height_m: float | None = None, swing_time_s: float | None = None,
              reach_radius_m: float | None = None, terrain: HeightMap | Any | None = None,
              initial_state: GaitState | None = None, stop_distance_m: float | None = None,
              end_stance: bool = True, body_height_m: float | None = None,
              stability_margin_m: float | None = None, accel_mps2: float | None = None,
              shift_time_s: float | None = None, reverse: bool = False) -> PlannedGait:
    """Procedural gait along a Bezier path (paper 4.6), sampled at the control rate.

    Parameters
    ----------
    path : BezierPath
        The curve to follow, in the path frame (``path.frame``); the robot starts at its first point.
    profile : RobotProfile
        Robot geometry (``quadnav.robots.load_robot``).
    gait : {"trot", "crawl", "rough"}
        Gait; ``None`` parameters below take this gait's preset (:mod:`quadnav.gait.presets`).
    speed_mps : float, optional
        Body speed on straight stretches (the maximum foot speed relative to the body on curves) [m/s].
    control_hz : float
        Sampling rate of the plan (servo update rate) [Hz].
    step_height_m, swing_time_s, reach_radius_m : float, optional
        Swing lift [m], swing duration [s], radius of the legs' reachable regions [m] (reduced
        automatically to what the IK can reach).
    terrain : HeightMap or callable, optional
        Ground height in the path frame: a height map (``elevation`` layer) or
        ``height(xy (N, 2)) -> (N,)`` [m]. Feet land on it; with the rough gait's preset they are
        moved off edges; body height and pitch follow the feet. Without it the floor is flat at
        the initial feet's height (z = 0 for a standing start).
    initial_state : GaitState, optional
        Where the previous plan ended (chaining); default: standing at the path start.
    stop_distance_m : float, optional
        Walk only this far along the curve [m].
    end_stance : bool
        Bring all feet back to their nominal footholds at the end (otherwise the cycle stays
        open for the next plan).
    body_height_m : float, optional
        Body origin above the foot sphere centres [m] (default: the profile's stance).
    stability_margin_m, accel_mps2, shift_time_s : float, optional
        Static gaits' support margin [m]; start/stop acceleration [m/s^2]; static gaits' time for a
        body shift between in-place steps (half of it is the minimum four-feet-down window while
        walking) [s].
    reverse : bool
        Walk backwards: the body moves along ``path`` facing away from it (heading = tangent + pi;
        so a path behind the robot, e.g. from (0, 0) to (-d, 0) in the body frame, backs it up
        without turning). Footholds, the stagger and the reference leg (the leg leading the
        motion on the outside of the turn) follow the motion (see the module docstring).

    Returns
    -------
    PlannedGait
        A :class:`~quadnav.types.GaitPlan` (times, body poses, feet in the path and body frames,
        contacts, reference leg, joint targets from :func:`quadnav.gait.kinematics.body_ik`, and
        ``footholds`` (F, 5): touchdown time [s], leg, x, y, z [m] of each step, z being the
        foot-sphere centre like ``feet_world``) with ``.state`` (see :func:`final_state`) and ``.meta``.

    Raises
    ------
    InvalidInput
        Unknown gait, a path with a cusp or of zero length, bad numbers, infeasible speed/swing
        combination, an initial state far from the path start.
    Unreachable
        A foot target the legs cannot reach, or no safe foothold on the terrain.
    """
    return plan_gait_with_state(path, profile, gait=gait, speed_mps=speed_mps, control_hz=control_hz,
                                step_height_m=step_height_m, swing_time_s=swing_time_s,
                                reach_radius_m=reach_radius_m, terrain=terrain, initial_state=initial_state,
                                stop_distance_m=stop_distance_m, end_stance=end_stance,
                                body_height_m=body_height_m, stability_margin_m=stability_margin_m,
                                accel_mps2=accel_mps2, shift_time_s=shift_time_s, reverse=reverse)[0]


def plan_spot_turn(angle_rad: float, profile: Any, *, gait: str = "crawl", speed_mps: float | None = None,
                   control_hz: float = 50.0, step_height_m: float | None = None, swing_time_s: float | None = None,
                   reach_radius_m: float | None = None, terrain: HeightMap | Any | None = None,
                   initial_state: GaitState | None = None, end_stance: bool = True,
                   body_height_m: float | None = None, stability_margin_m: float | None = None,
                   accel_mps2: float | None = None, shift_time_s: float | None = None, x: float = 0.0,
                   y: float = 0.0, yaw: float = 0.0, frame: str = "body") -> PlannedGait:
    """Turn on the spot by ``angle_rad`` (positive = counter-clockwise/left) with the same machinery.

    The body stays at its position and only yaws; the progress variable is the arc the nominal
    feet travel, so ``speed_mps`` is the feet's speed relative to the body. The start pose is
    ``initial_state.gait_pose`` if given, else (``x``, ``y``, ``yaw``). Other parameters as in
    :func:`plan_gait`.
    """
    if isinstance(angle_rad, bool) or not isinstance(angle_rad, (int, float)) or not math.isfinite(angle_rad):
        raise InvalidInput(f"angle_rad must be a finite number, got {angle_rad!r}")
    if abs(angle_rad) < math.radians(0.5):
        raise InvalidInput(f"the spot turn angle {math.degrees(angle_rad):.2f} deg is too small to step for")
    get_preset(gait)
    p = _resolve(gait, speed_mps=speed_mps, step_height_m=step_height_m, swing_time_s=swing_time_s,
                 reach_radius_m=reach_radius_m, stability_margin_m=stability_margin_m, accel_mps2=accel_mps2,
                 control_hz=control_hz, shift_time_s=shift_time_s)
    if initial_state is not None:
        if not isinstance(initial_state, GaitState):
            raise InvalidInput(f"initial_state must be a GaitState, got {type(initial_state).__name__}")
        x, y, yaw = (float(v) for v in initial_state.gait_pose)
    rho = float(np.max(np.hypot(*np.asarray(profile.stance_feet, dtype=np.float64)[:, :2].T)))
    track = _turn_track(float(angle_rad), x, y, yaw, rho)
    ter = as_terrain(terrain, frame=frame)
    return _plan(track, profile, p, gait=gait, control_hz=float(control_hz), terrain=ter,
                 initial_state=initial_state, end_stance=bool(end_stance), body_height_m=body_height_m,
                 spot_turn=True)


def final_state(plan: GaitPlan) -> GaitState:
    """The :class:`GaitState` at the end of a plan, to pass as the next plan's ``initial_state``.

    Exact for plans made by this module (:class:`PlannedGait`); for a plain
    :class:`~quadnav.types.GaitPlan` (e.g. loaded from a file without state) it is rebuilt from the
    last sample: feet, body pose, reference leg, no scheduled steps (the next plan re-derives the
    cycle from the feet's reachable regions).
    """
    st = getattr(plan, "state", None)
    if isinstance(st, GaitState):
        return st
    if not isinstance(plan, GaitPlan) or len(plan.t) == 0:
        raise InvalidInput("final_state needs a non-empty GaitPlan")
    if not np.all(plan.contacts[-1]):
        raise InvalidInput("the plan ends with a foot in the air; it cannot be continued")
    bp = np.asarray(plan.body_pose[-1], dtype=np.float64)
    return GaitState(plan.feet_world[-1], bp, np.array([bp[0], bp[1], bp[5]]), int(plan.reference_leg[-1]),
                     standing=False)


def gait_summary(plan: GaitPlan, profile: Any | None = None) -> dict[str, Any]:
    """Figures of a plan: duration, steps per leg, mean speed, min support and ZMP margins, peak joint speed."""
    t = plan.t
    steps = np.zeros(4, int)
    if plan.footholds is not None and len(plan.footholds):
        for leg in range(4):
            steps[leg] = int(np.sum(plan.footholds[:, 1] == leg))
    xy = plan.body_pose[:, :2]
    dist = float(np.sum(np.hypot(*np.diff(xy, axis=0).T))) if len(t) > 1 else 0.0
    meta = getattr(plan, "meta", {}) or {}
    walked = float(meta.get("walked_m", dist))
    dur = plan.duration_s
    com_local = np.zeros(2) if profile is None else np.asarray(profile.com_xyz, dtype=np.float64)[:2]
    c, s = np.cos(plan.body_pose[:, 5]), np.sin(plan.body_pose[:, 5])
    com = xy + np.stack([c * com_local[0] - s * com_local[1], s * com_local[0] + c * com_local[1]], -1)
    margin = support_margin(plan.feet_world[:, :, :2], plan.contacts, com)
    # Zero-moment point of the linear inverted pendulum at the body height (what tips a moving robot).
    h = float(np.mean(plan.body_pose[:, 2] - plan.feet_world[:, :, 2].mean(axis=1))) if len(t) else 0.0
    acc = np.zeros_like(com)
    if len(t) > 2:
        dt = np.diff(t)
        acc[1:-1] = ((com[2:] - com[1:-1]) / dt[1:, None] - (com[1:-1] - com[:-2]) / dt[:-1, None]) \
            / (0.5 * (dt[1:] + dt[:-1]))[:, None]
    zmp_margin = support_margin(plan.feet_world[:, :, :2], plan.contacts, com - max(h, 0.0) / 9.81 * acc)
    qd = np.abs(np.diff(plan.joint_targets, axis=0)) / np.maximum(np.diff(t), 1e-9)[:, None, None] \
        if len(t) > 1 else np.zeros((1, 4, 3))
    walk_t = meta.get("phase_times", (0.0, dur, dur))
    walk_dur = max(walk_t[1] - walk_t[0], 1e-9)
    return {
        "gait": plan.gait,
        "duration_s": dur,
        "samples": int(len(t)),
        "steps_per_leg": {LEG_NAMES[i]: int(steps[i]) for i in range(4)},
        "walked_m": walked,
        "mean_speed_mps": walked / dur if dur > 0 else 0.0,
        "walking_speed_mps": walked / walk_dur,
        "min_support_margin_m": float(np.min(margin)) if len(margin) else float("nan"),
        "min_zmp_margin_m": float(np.min(zmp_margin)) if len(zmp_margin) else float("nan"),
        "min_feet_down": int(plan.contacts.sum(axis=1).min()) if len(t) else 0,
        "peak_joint_speed_rad_s": float(qd.max()) if qd.size else 0.0,
        "reference_switches": int(meta.get("reference_switches", 0)),
        "forced_steps": int(meta.get("forced_steps", 0)),
        "reach_radius_m": float(meta.get("reach_radius_m", float("nan"))),
    }


def save_plan(plan: GaitPlan, path: str | Path) -> Path:
    """Save a plan as ``.npz`` (arrays plus a JSON ``__header__``); :func:`load_plan` reads it back."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {"t": plan.t, "body_pose": plan.body_pose, "feet_world": plan.feet_world, "feet_body": plan.feet_body,
              "contacts": plan.contacts, "reference_leg": plan.reference_leg, "joint_targets": plan.joint_targets,
              "footholds": plan.footholds if plan.footholds is not None else np.zeros((0, 5))}
    header: dict[str, Any] = {"format": "quadnav.gaitplan", "version": 1, "gait": plan.gait,
                              "legs": list(LEG_NAMES), "frame": "path", "units": "m, s, rad"}
    st = getattr(plan, "state", None)
    if isinstance(st, GaitState):
        header["state"] = {"feet_world": st.feet_world.tolist(), "body_pose": st.body_pose.tolist(),
                           "gait_pose": st.gait_pose.tolist(), "reference_leg": st.reference_leg,
                           "next_step_m": [x if math.isfinite(x) else None for x in st.next_step_m.tolist()],
                           "interval_m": st.interval_m if math.isfinite(st.interval_m) else None,
                           "standing": st.standing, "t_s": st.t_s}
    meta = getattr(plan, "meta", None) or {}
    if "steps" in meta:
        arrays["steps"] = meta["steps"]
    header["summary"] = {k: v for k, v in meta.items() if isinstance(v, (int, float, str, bool))}
    with open(path, "wb") as fh:
        np.savez_compressed(fh, __header__=np.array(json.dumps(header)), **arrays)
    return path


def load_plan(path: str | Path) -> PlannedGait:
    """Load a plan written by :func:`save_plan`."""
    path = Path(path)
    if not path.is_file():
        raise InvalidInput(f"{path}: no such gait file")
    try:
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(str(z["__header__"]))
            arrays = {k: z[k] for k in z.files if k != "__header__"}
    except (KeyError, ValueError, OSError) as exc:
        raise InvalidInput(f"{path}: not a quadnav gait file ({exc})") from None
    if header.get("format") != "quadnav.gaitplan":
        raise InvalidInput(f"{path}: not a quadnav gait file")
    state = None
    if "state" in header:
        s = header["state"]
        state = GaitState(np.array(s["feet_world"]), np.array(s["body_pose"]), np.array(s["gait_pose"]),
                          s["reference_leg"], np.array([np.inf if x is None else x for x in s["next_step_m"]]),
                          float("nan") if s["interval_m"] is None else s["interval_m"], s["standing"], s["t_s"])
    meta = dict(header.get("summary", {}))
    if "steps" in arrays:
        meta["steps"] = arrays["steps"]
    return PlannedGait(t=arrays["t"], body_pose=arrays["body_pose"], feet_world=arrays["feet_world"],
                       feet_body=arrays["feet_body"], contacts=arrays["contacts"].astype(bool),
                       reference_leg=arrays["reference_leg"], joint_targets=arrays["joint_targets"],
                       gait=header.get("gait", "trot"), footholds=arrays["footholds"], state=state, meta=meta)
