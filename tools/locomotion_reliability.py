"""Fall rate of the gait in the autonomy loop's pattern: spot turn, then a short curved walk, chained.

    .venv/bin/python tools/locomotion_reliability.py [--trials 4] [--moves 6] [--walk-gait crawl]
        [--turn-gait trot] [--seed 0]

Each trial is a fresh simulated robot on a flat floor doing ``moves`` times: a spot turn by a
random angle in [-1.2, 1.2] rad, then a walk of 0.3-0.8 m along a random gentle curve. It prints
every fall and the totals (falls per move, true metres walked, odometry error per metre).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from quadnav.robots import load_robot
from quadnav.runtime.walker import GaitWalker
from quadnav.sim.robot import SimRobot
from quadnav.types import BezierPath


def random_path(rng: np.random.Generator, length: float) -> BezierPath:
    bend = rng.uniform(-0.6, 0.6)
    a = np.array([0.0, 0.0])
    b = np.array([length / 2, 0.0])
    c = b + length / 2 * np.array([math.cos(bend), math.sin(bend)])
    return BezierPath(np.array([[a, (a + b) / 2, b], [b, b + (c - b) / 2, c]]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=4)
    ap.add_argument("--moves", type=int, default=6)
    ap.add_argument("--walk-gait", default="crawl")
    ap.add_argument("--turn-gait", default="trot")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    prof = load_robot("spotmicro")
    rng = np.random.default_rng(args.seed)
    falls = moves = 0
    walked = odo_err = est_walked = 0.0
    for trial in range(args.trials):
        sim = SimRobot(None, robot=prof, seed=args.seed * 100 + trial)
        w = GaitWalker(sim, prof, gait=args.walk_gait, turn_gait=args.turn_gait)
        for k in range(args.moves):
            moves += 1
            ang = float(rng.uniform(-1.2, 1.2))
            r = w.turn(ang, stop_check=lambda: "")
            if r.stopped:
                falls += 1
                print(f"trial {trial} move {k}: fell turning {ang:+.2f} rad ({r.stopped})")
                break
            p0 = sim.true_base_pose()
            length = float(rng.uniform(0.3, 0.8))
            r = w.walk(random_path(rng, length), distance_m=length, heightmap=None, stop_check=lambda: "")
            p1 = sim.true_base_pose()
            c, s = math.cos(p0[5]), math.sin(p0[5])
            d = p1[:2] - p0[:2]
            true_delta = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
            walked += float(np.hypot(*true_delta))
            est_walked += float(np.hypot(*r.delta_pose[:2]))
            odo_err += float(np.hypot(*(true_delta - r.delta_pose[:2])))
            if r.stopped:
                falls += 1
                print(f"trial {trial} move {k}: fell walking {length:.2f} m ({r.stopped})")
                break
    print(f"{args.walk_gait} walks / {args.turn_gait} turns: {falls} falls in {moves} moves; "
          f"{walked:.2f} m walked; odometry error {odo_err / max(walked, 1e-9) * 100:.0f} % of distance; "
          f"true / estimated distance {walked / max(est_walked, 1e-9):.3f} (the walker's odometry_scale)")


if __name__ == "__main__":
    main()
