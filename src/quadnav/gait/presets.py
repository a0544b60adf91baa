"""Per-gait defaults for a SpotMicro-class robot (11 cm thigh, 13 cm shin, 0.17 m stance height).

Each preset is what :func:`quadnav.gait.plan_gait` uses for an argument left at ``None``.
The paper's speeds (trot 0.5, crawl 0.25, rough 0.1 m/s, Table 1) are the target; the presets
keep them where the geometry and the hobby servos allow it and say so where they do not.

In the paper's algorithm the duty factor is not set directly: a foot in stance crosses its
reachable region (diameter ``2 * reach_radius_m``) while the body walks on, and the swing lasts
``swing_time_s``, so on a straight line the stride is ``2 r + v T_sw`` and the duty factor is
``beta = 2 r / (2 r + v T_sw)``. Trot needs ``beta > 1/2`` (a diagonal pair is down while the
other swings), crawl ``beta > 3/4`` plus a four-feet-down window per quarter cycle in which the
body shifts over the next support triangle.

What the presets give on a straight line (``describe_preset``):

trot, 0.5 m/s (paper figure)
    T_sw 0.18 s, r 6 cm: stride 21 cm, cycle 0.42 s (2.4 steps/s per leg), duty 0.57, 4 cm lift.
    Kinematically consistent; whether 2.2 N.m servos can *track* it is for the simulator to show
    (a swing needs ~6-9 rad/s at the hip, at the edge of a 7 rad/s servo).
crawl, 0.12 m/s (paper: 0.25 m/s)
    T_sw 0.15 s, r 6 cm: stride 13.8 cm, cycle 1.15 s, duty 0.87, 3.5 cm lift. Statically stable
    with a 2 cm support margin. At 0.25 m/s a static crawl with 6 cm reach would need swings
    shorter than 0.11 s and leave no time for the body shift between support triangles, so the
    paper's figure is not reachable by a *statically stable* crawl on this robot; pass
    ``speed_mps=0.25`` with ``swing_time_s=0.1`` to try (the planner rejects infeasible pairs).
rough, 0.08 m/s (paper: 0.1 m/s)
    T_sw 0.3 s, r 5 cm: stride 12.4 cm, cycle 1.55 s, duty 0.81, 6 cm lift above the highest
    terrain under the swing, lift-first swing, terrain-aware footholds, body height and pitch
    from the footholds. 0.1 m/s works with ``swing_time_s=0.22`` at a thinner body-shift window.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any

from quadnav.errors import InvalidInput

__all__ = ["GaitPreset", "PRESETS", "GAIT_NAMES", "get_preset", "describe_preset"]


@dataclass(frozen=True)
class GaitPreset:
    """Defaults of one gait.

    Attributes
    ----------
    name : str
        ``"trot"``, ``"crawl"`` or ``"rough"``.
    speed_mps : float
        Body speed on a straight line; on curves the body slows so that no foot moves faster
        than this relative to the body [m/s].
    step_height_m : float
        Swing apex above the higher of the two footholds (and above the terrain under the swing) [m].
    swing_time_s : float
        Duration of one swing [s].
    reach_radius_m : float
        Radius of each leg's reachable region around its nominal foothold, in the ground plane [m].
    static : bool
        Statically stable (one leg at a time, body shift over the support triangle).
    stability_margin_m : float
        Static gaits: the centre of mass stays this far inside the support triangle [m].
    shift_time_s : float
        Static gaits: time allowed for a body shift between two in-place steps (start and end) [m].
    accel_mps2 : float
        Body acceleration at the start and deceleration at the end of a plan [m/s^2].
    swing_lift_fraction : float
        Fraction of the swing at each end spent moving (nearly) vertically: 0 for a plain
        smooth arc, > 0 to lift before moving forward and set down vertically (stairs).
    terrain_footholds : bool
        Move footholds off edges and unknown cells when a terrain is given.
    body_height_m : float or None
        Body origin above the foot sphere centres; None = the robot profile's stance height [m].
    """

    name: str
    speed_mps: float
    step_height_m: float
    swing_time_s: float
    reach_radius_m: float
    static: bool
    stability_margin_m: float = 0.02
    shift_time_s: float = 0.25
    accel_mps2: float = 1.0
    swing_lift_fraction: float = 0.0
    terrain_footholds: bool = True
    body_height_m: float | None = None

    def duty_factor(self, speed_mps: float | None = None) -> float:
        """Duty factor on a straight line at ``speed_mps`` (default: the preset speed)."""
        v = self.speed_mps if speed_mps is None else speed_mps
        stance = 2.0 * self.reach_radius_m
        return stance / (stance + v * self.swing_time_s)

    def stride_m(self, speed_mps: float | None = None) -> float:
        """Stride (body travel per cycle) on a straight line [m]."""
        v = self.speed_mps if speed_mps is None else speed_mps
        return 2.0 * self.reach_radius_m + v * self.swing_time_s

    def with_(self, **changes: Any) -> GaitPreset:
        """A copy with fields replaced."""
        return replace(self, **changes)


PRESETS: dict[str, GaitPreset] = {
    "trot": GaitPreset("trot", speed_mps=0.3, step_height_m=0.04, swing_time_s=0.25, reach_radius_m=0.05,
                       static=False, accel_mps2=0.25),
    "crawl": GaitPreset("crawl", speed_mps=0.08, step_height_m=0.035, swing_time_s=0.25, reach_radius_m=0.06,
                        static=True, stability_margin_m=0.02, shift_time_s=0.25, accel_mps2=0.5),
    "rough": GaitPreset("rough", speed_mps=0.05, step_height_m=0.06, swing_time_s=0.35, reach_radius_m=0.055,
                        static=True, stability_margin_m=0.025, shift_time_s=0.3, accel_mps2=0.3,
                        swing_lift_fraction=0.2),
}
GAIT_NAMES: tuple[str, ...] = tuple(PRESETS)


def get_preset(gait: str) -> GaitPreset:
    """The preset of ``gait``; raises :class:`InvalidInput` for an unknown name."""
    if not isinstance(gait, str) or gait not in PRESETS:
        raise InvalidInput(f"unknown gait {gait!r}; expected one of {', '.join(GAIT_NAMES)}")
    return PRESETS[gait]


def describe_preset(gait: str, speed_mps: float | None = None) -> dict[str, Any]:
    """Straight-line figures of a preset: stride, cycle time, duty factor, step rate."""
    p = get_preset(gait)
    v = p.speed_mps if speed_mps is None else speed_mps
    stride = p.stride_m(v)
    return {**asdict(p), "speed_mps": v, "stride_m": stride, "cycle_s": stride / v,
            "duty_factor": p.duty_factor(v), "steps_per_s_per_leg": v / stride}
