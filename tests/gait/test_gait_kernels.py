"""The gait planner's numba kernel against a plain numpy reference on seeded random tracks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadnav.gait import _gait_kernels as K


def exit_reference(x, y, yaw, s0, ds, fx, fy, nx, ny, s_from, radius):
    """Plain numpy: offsets at every grid point after ``s_from``, first crossing interpolated."""
    n = x.size
    f = min(max((s_from - s0) / ds, 0.0), n - 1.000001)
    i = int(np.floor(f))
    w = f - i
    px, py = np.interp(f, np.arange(n), x), np.interp(f, np.arange(n), y)
    a = yaw[i] * (1 - w) + yaw[i + 1] * w
    e0 = np.hypot(np.cos(a) * (fx - px) + np.sin(a) * (fy - py) - nx,
                  -np.sin(a) * (fx - px) + np.cos(a) * (fy - py) - ny) - radius
    if e0 > 0:
        return s_from
    j = np.arange(i + 1, n)
    dx, dy = fx - x[j], fy - y[j]
    c, s = np.cos(yaw[j]), np.sin(yaw[j])
    e = np.hypot(c * dx + s * dy - nx, -s * dx + c * dy - ny) - radius
    hit = np.flatnonzero(e > 0)
    if not hit.size:
        return math.inf
    k = int(hit[0])
    s_k = s0 + j[k] * ds
    s_p, e_p = (s_from, e0) if k == 0 else (s_k - ds, e[k - 1])
    return s_p + (s_k - s_p) * (-e_p) / max(e[k] - e_p, 1e-12)


def random_track(rng, n=800, ds=0.002):
    yaw = np.cumsum(rng.normal(0.0, 0.02, n)) + rng.uniform(-np.pi, np.pi)
    x = np.cumsum(np.cos(yaw) * ds)
    y = np.cumsum(np.sin(yaw) * ds)
    return x, y, yaw


@pytest.mark.parametrize("seed", range(5))
def test_exit_kernel_matches_numpy_reference(seed):
    rng = np.random.default_rng(seed)
    x, y, yaw = random_track(rng)
    c, s = np.cos(yaw), np.sin(yaw)
    s0, ds = -0.3, 0.002
    for _ in range(40):
        s_from = rng.uniform(s0, s0 + 1.5)
        radius = rng.uniform(0.02, 0.08)
        nx, ny = rng.uniform(-0.1, 0.1, 2)
        k = int(np.clip((s_from - s0) / ds, 0, x.size - 1))
        fx, fy = x[k] + rng.normal(0, 0.08), y[k] + rng.normal(0, 0.08)
        ours = K.exit_kernel(x, y, yaw, c, s, s0, ds, fx, fy, nx, ny, s_from, radius)
        ref = exit_reference(x, y, yaw, s0, ds, fx, fy, nx, ny, s_from, radius)
        if math.isinf(ref):
            assert math.isinf(ours)
        else:
            assert ours == pytest.approx(ref, abs=1e-9)


def test_exit_kernel_known_answer_straight_line():
    # body walks along +x; a foot planted at the nominal (0.1, 0) when the body is at x = 0.2
    ds = 0.001
    x = np.arange(0, 2000) * ds
    y = np.zeros_like(x)
    yaw = np.zeros_like(x)
    e = K.exit_kernel(x, y, yaw, np.ones_like(x), y, 0.0, ds, 0.3, 0.0, 0.1, 0.0, 0.2, 0.05)
    assert e == pytest.approx(0.25, abs=1e-9)  # leaves when the body is 5 cm past
    assert K.exit_kernel(x, y, yaw, np.ones_like(x), y, 0.0, ds, 0.3, 0.0, 0.1, 0.0, 0.3, 0.05) == 0.3
