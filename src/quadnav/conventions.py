"""Frames, leg order, array layouts and units, written down once.

Units
    SI everywhere: metres, seconds, radians, kilograms, newton-metres. Degrees appear only at
    the user-facing edge (CLI flags, world and config files), always in names ending ``_deg``.

Frames (ROS REP 103)
    ``world``  fixed, z up; the evaluator's ground truth lives here and nowhere else.
    ``odom``   the robot's own estimate of the world frame (IMU yaw + leg odometry).
    ``body``   robot base: x forward, y left, z up, origin at the geometric body centre.
    ``pan``    the pan-servo frame: body-aligned at pan angle 0, rotated about its z axis.
    ``camera`` optical frame as in OpenCV: x right, y down, z forward (along the view axis).

    The paper writes its depth-to-3D equations (3.0-5.0) with X forward, Y *right*, Z up.
    quadnav converts to REP 103 (Y left) and says so where it matters.

Transforms
    4x4 float64 homogeneous matrices named ``T_<to>_<from>``: ``p_to = T_to_from @ p_from``.

Points
    (N, 3) float32, xyz in the last axis.

Legs
    Order FR, FL, RR, RL (index 0..3); per-leg arrays have shape (4, 3). Joints per leg are
    (hip abduction, hip pitch, knee), so joint arrays are (4, 3) too.

Height maps (grid_map-like)
    Robot-centred square grids of fixed resolution. Row index ``i`` grows with x, column
    index ``j`` grows with y. Cell ``(i, j)`` covers
    ``[origin_x + i*res, origin_x + (i+1)*res) x [origin_y + j*res, origin_y + (j+1)*res)``
    and its centre is at ``origin + (index + 0.5) * res``. NaN marks unknown elevation.

Depth images
    On disk: 16-bit PNG in millimetres (0 = invalid) or ``.npy`` float32 metres (NaN = invalid).
    In memory: float32 metres with NaN for invalid.
"""

from __future__ import annotations

from typing import Final

import numpy as np

LEG_NAMES: Final[tuple[str, str, str, str]] = ("FR", "FL", "RR", "RL")
FR, FL, RR, RL = 0, 1, 2, 3
N_LEGS: Final[int] = 4
JOINT_NAMES: Final[tuple[str, str, str]] = ("abduction", "hip", "knee")

#: +1 for legs on the left side (y > 0 in the body frame), -1 on the right.
LEG_SIDE: Final[np.ndarray] = np.array([-1.0, 1.0, -1.0, 1.0])
#: +1 for front legs, -1 for rear legs.
LEG_END: Final[np.ndarray] = np.array([1.0, 1.0, -1.0, -1.0])
#: Diagonal pairs that move together in a trot: (FR, RL) and (FL, RR).
TROT_PAIRS: Final[tuple[tuple[int, int], tuple[int, int]]] = ((FR, RL), (FL, RR))

FRAMES: Final[tuple[str, ...]] = ("world", "odom", "body", "pan", "camera")

#: Rotation taking camera-optical coordinates (x right, y down, z forward) to a body-aligned
#: frame (x forward, y left, z up) for a camera looking along body +x with no tilt.
R_BODY_OPTICAL: Final[np.ndarray] = np.array(
    [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]], dtype=np.float64
)

DEPTH_PNG_SCALE: Final[float] = 1000.0
"""Millimetres per metre in 16-bit depth PNGs."""


def leg_index(name: str) -> int:
    """Return the index of a leg given its name (``"FR"``, ``"FL"``, ``"RR"`` or ``"RL"``)."""
    try:
        return LEG_NAMES.index(name.upper())
    except ValueError:
        from quadnav.errors import InvalidInput

        raise InvalidInput(f"unknown leg {name!r}; expected one of {', '.join(LEG_NAMES)}") from None
