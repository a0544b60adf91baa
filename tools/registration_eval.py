"""How well scan-to-scan registration would correct the leg odometry, measured against the truth.

    .venv/bin/python tools/registration_eval.py [WORLD.toml | random:SEED] [--seed 0]
        [--search-xy 0.15] [--search-yaw 6]

Runs the navigator on the simulated robot (its normal defaults, registration off) and keeps,
for every scan, the depth frames, the IMU attitude, the height map's floor height, the robot's
own pose estimate and the true pose (evaluator side only). Then, for each pair of consecutive
scans, it takes the previous scan's obstacle points placed at their *true* pose as reference and
starts :func:`quadnav.localization.register_points` from the previous true pose composed with
the odometry's relative motion, and prints the odometry's error of that motion beside the
registration's (position [cm], heading [deg]), whether the match was applied and why not.

Measured (2026-12-12, S-curve seed 0, IMU heading): between scans the odometry errs 0.4-1.9 cm
(median 0.9 cm) and at most 0.1 deg, the match a median 1.3 cm, up to 10.5 cm and 1.3 deg: the pan
servo's dead band turns each view by up to a degree while the frame carries the commanded angle,
so two scans' obstacle points disagree by centimetres at 2 m. That is why
``navigator.scan_matching`` is off by default.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from quadnav.localization import obstacle_points, register_points, to_frame


def _rel(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pose ``b`` in the frame of pose ``a``."""
    c, s = math.cos(a[2]), math.sin(a[2])
    d = b[:2] - a[:2]
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], (b[2] - a[2] + math.pi) % (2 * math.pi) - math.pi])


def _compose(a: np.ndarray, d: np.ndarray) -> np.ndarray:
    c, s = math.cos(a[2]), math.sin(a[2])
    return np.array([a[0] + c * d[0] - s * d[1], a[1] + s * d[0] + c * d[1], a[2] + d[2]])


def record(world: str, seed: int) -> list[dict]:
    """Run the navigator and keep each scan's frames, attitude, floor and poses (estimate, truth)."""
    from quadnav.runtime import navigator as navmod
    from quadnav.runtime.simrun import run_world
    from quadnav.sim.worlds import load_world, random_world

    scans: list[dict] = []
    original = navmod.Navigator._perceive

    def perceive(self, frames, rec):  # the evaluator's tap: the robot never sees the truth
        hm = original(self, frames, rec)
        p = self.io.clock.true_base_pose()
        imu = self.io.imu.read()
        scans.append({"est": self.pose.copy(), "true": np.array([p[0], p[1], p[5]]), "frames": list(frames),
                      "roll": imu.roll, "pitch": imu.pitch, "floor": hm.meta.get("floor_z_m")})
        return hm

    navmod.Navigator._perceive = perceive
    try:
        w = random_world(int(world.split(":")[1])) if world.startswith("random:") else load_world(world)
        res = run_world(w, seed=seed, video=False, telemetry=False)
    finally:
        navmod.Navigator._perceive = original
    m = res.metrics
    print(f"run: {m['status']}, goal {m['goal_distance_m']:.2f} m, drift {m['odometry_drift_m']:.2f} m, "
          f"{len(scans)} scans")
    return scans


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("world", nargs="?", default="examples/worlds/s_curve.toml")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--search-xy", type=float, default=0.15, help="search half-width [m]")
    ap.add_argument("--search-yaw", type=float, default=6.0, help="search half-width [deg]")
    args = ap.parse_args()
    scans = record(args.world, args.seed)
    pts = [obstacle_points(s["frames"], floor_z_m=s["floor"], roll_rad=s["roll"], pitch_rad=s["pitch"])
           if s["floor"] is not None else np.zeros((0, 2)) for s in scans]
    odo_cm, reg_cm = [], []
    for i in range(1, len(scans)):
        a, b = scans[i - 1], scans[i]
        guess = _compose(a["true"], _rel(a["est"], b["est"]))
        t0 = time.perf_counter()
        m = register_points(pts[i], to_frame(pts[i - 1], a["true"]), guess, search_xy_m=args.search_xy,
                            search_yaw_deg=args.search_yaw)
        ms = (time.perf_counter() - t0) * 1e3
        eo, er = _rel(b["true"], guess), _rel(b["true"], m.pose)
        odo_cm.append(100 * np.hypot(*eo[:2]))
        reg_cm.append(100 * np.hypot(*er[:2]))
        print(f"{i:2d}  odometry {odo_cm[-1]:5.1f} cm {math.degrees(eo[2]):+5.1f} deg | match {reg_cm[-1]:5.1f} cm "
              f"{math.degrees(er[2]):+5.1f} deg  {'applied' if m.applied else 'not used'}  {m.constrained} dirs "
              f"{m.inlier_fraction:4.0%} inliers  {len(pts[i])} points  {ms:.0f} ms  {m.reason}")
    if odo_cm:
        print(f"median position error: odometry {np.median(odo_cm):.1f} cm, match {np.median(reg_cm):.1f} cm")


if __name__ == "__main__":
    main()
