"""Pure pieces of the Navigator: pose composition and recalling recent scans."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from quadnav.runtime.navigator import _pose_compose, _to_body, recall_scans
from quadnav.types import HeightMap


def _map(walls_at=None, unknown_all=False):
    n = 40
    walls = np.zeros((n, n), bool)
    unknown = np.full((n, n), unknown_all)
    if walls_at is not None:
        walls[walls_at] = True
    elev = np.where(walls, 0.3, 0.0).astype(np.float32)
    return HeightMap({"elevation": elev, "walls": walls, "walkable": ~walls & ~unknown, "unknown": unknown},
                     0.05, (-1.0, -1.0))


@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(-3, 3), st.floats(-2, 2), st.floats(-2, 2), st.floats(-3, 3))
def test_pose_compose_and_to_body_agree(x, y, th, dx, dy, dth):
    p = _pose_compose(np.array([x, y, th]), np.array([dx, dy, dth]))
    np.testing.assert_allclose(_to_body(np.array([x, y, th]), p[:2]), [dx, dy], atol=1e-9)
    assert -math.pi <= p[2] < math.pi


def test_recall_keeps_an_obstacle_the_new_scan_cannot_see():
    # Seen 0.5 m ahead from the origin; after walking 0.3 m forward it is 0.2 m ahead and unseen.
    first = _map(walls_at=(30, 20))  # cell centre x = 0.525, y = 0.025
    xs, ys = first.cell_centers()
    now = _map(unknown_all=True)
    out = recall_scans(now, np.array([0.3, 0.0, 0.0]), [(np.zeros(3), first)])
    i, j = np.argwhere(out["walls"])[0]
    assert abs(xs[i] - 0.225) < 0.051 and abs(ys[j] - 0.025) < 0.051
    assert out["recalled"].sum() > 100 and not out["unknown"][i, j]
    # Cells the new scan saw are never overwritten.
    seen_now = _map()
    assert not recall_scans(seen_now, np.zeros(3), [(np.zeros(3), first)])["walls"].any()


def test_recall_follows_rotation():
    first = _map(walls_at=(30, 20))  # 0.525 m ahead
    now = _map(unknown_all=True)
    # Turned 90 deg left on the spot: the obstacle is now to the right (y < 0).
    out = recall_scans(now, np.array([0.0, 0.0, math.pi / 2]), [(np.zeros(3), first)])
    xs, ys = out.cell_centers()
    i, j = np.argwhere(out["walls"])[0]
    assert abs(xs[i]) < 0.06 and abs(ys[j] + 0.525) < 0.06


class _Clock:
    def __init__(self):
        self.t = 0.0

    def now(self):
        return self.t

    def sleep(self, dt):
        self.t += dt


class _Imu:
    def __init__(self, clock, bias):
        self.clock, self.bias = clock, bias

    def read(self):
        from quadnav.drivers.base import ImuReading

        return ImuReading(0.0, 0.0, self.bias * self.clock.t, self.bias, np.zeros(3), self.clock.t)


class _Walker:
    def __init__(self, clock):
        self.clock = clock

    def stand(self, duration_s):
        self.clock.sleep(duration_s)


def test_gyro_bias_is_calibrated_standing_and_removed_from_headings():
    from quadnav.robots import load_robot
    from quadnav.runtime.navigator import Navigator, RobotIO

    clock = _Clock()
    bias = math.radians(0.12)
    io = RobotIO(camera=None, pan=None, tof=None, imu=_Imu(clock, bias), clock=clock, walker=_Walker(clock))
    nav = Navigator(io, load_robot("spotmicro"), goal_xy=(3.0, 0.0))
    est = nav.calibrate_gyro(3.0)
    assert est == pytest.approx(bias, rel=1e-6)
    t0 = clock.now()
    clock.sleep(10.0)  # a 10 s walk whose IMU heading change is pure bias
    corrected = nav._debias(np.array([0.5, 0.0, bias * 10.0]), t0)
    assert corrected[2] == pytest.approx(0.0, abs=1e-9)
    assert any(e["kind"] == "calibrate" for e in nav.events)
