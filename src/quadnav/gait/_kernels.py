"""Numba kernels for leg kinematics (private; use :mod:`quadnav.gait.kinematics`).

Joint conventions are those of :mod:`quadnav.robots`. Inputs are flat (N, 3) arrays, one row per
leg instance; the wrappers validate, broadcast and allocate.
"""

from __future__ import annotations

import math

import numpy as np

from quadnav._jit import njit, register_warmup

#: Status codes written by :func:`ik_kernel` (per row).
OK, INSIDE_ABD, TOO_FAR, TOO_CLOSE = 0, 1, 2, 3


@njit
def fk_kernel(q, side, hip, l_abd, l1, l2, out):
    """Foot sphere centres (N, 3) in the body frame from joint angles q (N, 3) [rad]."""
    for n in range(q.shape[0]):
        a, h, k = q[n, 0], q[n, 1], q[n, 2]
        # In the abduction-rotated leg frame: sagittal 2-link chain plus the lateral offset.
        xp = -l1 * math.sin(h) - l2 * math.sin(h + k)
        zp = -l1 * math.cos(h) - l2 * math.cos(h + k)
        yp = side[n] * l_abd
        ca, sa = math.cos(a), math.sin(a)
        out[n, 0] = hip[n, 0] + xp
        out[n, 1] = hip[n, 1] + ca * yp - sa * zp
        out[n, 2] = hip[n, 2] + sa * yp + ca * zp


@njit
def ik_kernel(p, side, hip, l_abd, l1, l2, knee_sign, r_min, r_max, clip, q_out, excess_out, code_out):
    """Closed-form leg IK.

    Parameters
    ----------
    p : (N, 3) foot sphere centres in the body frame [m].
    side : (N,) +1 left / -1 right.
    hip : (N, 3) abduction-axis points [m].
    knee_sign : -1 for knees bending backwards (negative knee angles), +1 otherwise.
    r_min, r_max : hip-pitch-to-foot distance band allowed by the knee limits [m].
    clip : project unreachable targets onto the workspace boundary instead of leaving NaN.

    Outputs: q_out (N, 3) [rad]; excess_out (N,) how far outside the reach band [m] (<= 0 inside);
    code_out (N,) OK / INSIDE_ABD / TOO_FAR / TOO_CLOSE.
    """
    for n in range(p.shape[0]):
        px = p[n, 0] - hip[n, 0]
        py = p[n, 1] - hip[n, 1]
        pz = p[n, 2] - hip[n, 2]
        s = side[n]
        code = OK
        # Lateral (y-z) plane: the abduction offset l_abd is perpendicular to the leg plane.
        d2 = py * py + pz * pz
        rad = d2 - l_abd * l_abd
        if rad < 0.0:
            code = INSIDE_ABD
            excess = l_abd - math.sqrt(d2)
            rad = 0.0
        zp = -math.sqrt(rad)
        a = math.atan2(pz, py) - math.atan2(zp, s * l_abd)
        # wrap to [-pi, pi)
        a = (a + math.pi) % (2.0 * math.pi) - math.pi
        # Sagittal plane of the leg: 2-link IK, distance limited by the knee range.
        xp = px
        r = math.sqrt(xp * xp + zp * zp)
        if code == OK:
            if r > r_max:
                code = TOO_FAR
                excess = r - r_max
            elif r < r_min:
                code = TOO_CLOSE
                excess = r_min - r
            else:
                excess = max(r - r_max, r_min - r)
        rc = min(max(r, r_min), r_max)
        if code != OK and not clip:
            q_out[n, 0] = np.nan
            q_out[n, 1] = np.nan
            q_out[n, 2] = np.nan
            excess_out[n] = excess
            code_out[n] = code
            continue
        cos_k = (rc * rc - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
        cos_k = min(1.0, max(-1.0, cos_k))
        k = knee_sign * math.acos(cos_k)
        # u = down, v = backwards: u = l1 cos h + l2 cos(h+k), v = l1 sin h + l2 sin(h+k)
        if r > 1e-12:
            u, v = -zp * rc / r, -xp * rc / r
        else:
            u, v = rc, 0.0
        h = math.atan2(v, u) - math.atan2(l2 * math.sin(k), l1 + l2 * math.cos(k))
        h = (h + math.pi) % (2.0 * math.pi) - math.pi
        q_out[n, 0] = a
        q_out[n, 1] = h
        q_out[n, 2] = k
        excess_out[n] = excess
        code_out[n] = code


@register_warmup
def _warmup() -> None:
    q = np.zeros((4, 3))
    side = np.array([-1.0, 1.0, -1.0, 1.0])
    hip = np.zeros((4, 3))
    out = np.zeros((4, 3))
    fk_kernel(q, side, hip, 0.05, 0.1, 0.1, out)
    ik_kernel(out, side, hip, 0.05, 0.1, 0.1, -1.0, 0.05, 0.2, False, np.zeros((4, 3)), np.zeros(4),
              np.zeros(4, np.int64))
