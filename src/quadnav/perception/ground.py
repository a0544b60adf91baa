"""Ground plane by v-disparity (paper 4.3.1): Hough line, robust refinement, height and pitch.

Geometry. A camera at height ``h`` above a plane, its optical axis pitched down by ``theta``
and no roll, sees the plane point of image row ``v`` at depth ``Z`` with
``Y cos(theta) + Z sin(theta) = h`` (optical frame, y down), ``Y = (v - cy) Z / fy``. With
``d = fx B / Z`` this is the straight v-disparity line::

    d(v) = (B / h) * ((v - cy) * cos(theta) + fy * sin(theta)) * fx / fy
         = slope * v + intercept

so ``slope = K cos(theta)``, ``intercept + slope * cy = K fy sin(theta)`` with
``K = B fx / (h fy)``, which gives ``theta = atan2(intercept + slope * cy, slope * fy)`` and
``h = B fx / (fy K)``. The height of any pixel's point above the plane is
``h * (1 - d_f(v) / d)``, which :func:`floor_mask` thresholds.

Roll. v-disparity assumes the floor is level across each image row. A known camera roll
(about the optical axis, e.g. from the IMU via :func:`camera_roll_from_attitude`) is removed
first by rotating the disparity image about the principal point; the line then lives in the
de-rolled row coordinate ``v' = cy + fy * (sin(roll) * xn + cos(roll) * yn)`` with the
normalised coordinates ``xn = (u - cx) / fx``, ``yn = (v - cy) / fy``.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from quadnav.errors import InvalidInput
from quadnav.perception import _kernels
from quadnav.perception.disparity import check_image, v_disparity
from quadnav.types import CameraIntrinsics, GroundPlane

__all__ = [
    "detect_ground",
    "ground_from_vdisparity",
    "ground_from_line",
    "line_from_ground",
    "derotate_disparity",
    "derolled_rows",
    "camera_roll_from_attitude",
    "floor_mask",
    "floor_mask_from_depth",
    "floorless_depth",
    "height_above_ground",
    "normalized_coords",
]


def ground_from_line(slope: float, intercept: float, intrinsics: CameraIntrinsics) -> tuple[float, float]:
    """Camera height [m] and downward pitch [rad] of the v-disparity line ``d = slope*v + intercept``.

    Returns (NaN, NaN) when the line is not a floor seen from above (``K <= 0``).
    """
    k = intrinsics
    kc = slope  # K cos(theta)
    ks = (intercept + slope * k.cy) / k.fy  # K sin(theta)
    K = math.hypot(kc, ks)
    if not (K > 0) or kc < -1e-12:
        return float("nan"), float("nan")
    theta = math.atan2(ks, kc)
    h = k.baseline_m * k.fx / (k.fy * K)
    return h, theta


def line_from_ground(camera_height_m: float, pitch_rad: float, intrinsics: CameraIntrinsics) -> tuple[float, float]:
    """(slope, intercept) of the v-disparity floor line for a camera at that height and pitch."""
    k = intrinsics
    K = k.baseline_m * k.fx / (k.fy * camera_height_m)
    slope = K * math.cos(pitch_rad)
    intercept = K * k.fy * math.sin(pitch_rad) - slope * k.cy
    return slope, intercept


def camera_roll_from_attitude(T_body_camera: np.ndarray, body_roll_rad: float, body_pitch_rad: float) -> float:
    """Roll of the camera about its optical axis [rad] given the body's attitude (IMU).

    The roll is the angle that, applied as ``Rz(roll)`` to optical coordinates, makes gravity
    lie in the optical y-z plane (pointing to +y, "down" in the image).
    """
    from quadnav.geometry.transforms import rpy_to_matrix

    R_world_body = rpy_to_matrix(body_roll_rad, body_pitch_rad, 0.0)
    g_body = R_world_body.T @ np.array([0.0, 0.0, -1.0])
    g_cam = np.asarray(T_body_camera, float)[:3, :3].T @ g_body
    return float(math.atan2(g_cam[0], g_cam[1]))


def derotation_matrix(intrinsics: CameraIntrinsics, roll_rad: float) -> np.ndarray:
    """The 2x3 affine map from a de-rolled (level) pixel to the source pixel (see :func:`derotate_disparity`)."""
    k = intrinsics
    c, s = math.cos(roll_rad), math.sin(roll_rad)
    return np.array([
        [c, s * k.fx / k.fy, k.cx - c * k.cx - s * k.fx / k.fy * k.cy],
        [-s * k.fy / k.fx, c, k.cy + s * k.fy / k.fx * k.cx - c * k.cy],
    ])


def derotate_disparity(disparity: np.ndarray, intrinsics: CameraIntrinsics, roll_rad: float) -> np.ndarray:
    """Rotate a disparity image about the principal point so that a camera roll is removed.

    Disparity is unchanged by a rotation about the optical axis, so values are resampled
    (nearest neighbour, NaN outside) but not rescaled. Output pixel ``(u', v')`` of the level
    camera takes the input pixel whose normalised coordinates are ``Rz(-roll)`` of its own.
    """
    M = derotation_matrix(intrinsics, roll_rad)
    src = np.ascontiguousarray(disparity, dtype=np.float32)
    return cv2.warpAffine(src, M, (src.shape[1], src.shape[0]), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=float("nan"))


def derolled_rows(intrinsics: CameraIntrinsics, roll_rad: float, shape: tuple[int, int] | None = None) -> np.ndarray:
    """The de-rolled row coordinate ``v'`` of every pixel, shape (H, W) float64."""
    k = intrinsics
    H, W = shape if shape is not None else k.shape
    xn, yn = normalized_coords(k, (H, W))
    return k.cy + k.fy * (math.sin(roll_rad) * xn[None, :] + math.cos(roll_rad) * yn[:, None])


def normalized_coords(intrinsics: CameraIntrinsics,
                      shape: tuple[int, int] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``xn[u] = (u - cx) / fx`` (W,) and ``yn[v] = (v - cy) / fy`` (H,), float64."""
    k = intrinsics
    H, W = shape if shape is not None else k.shape
    return (np.arange(W) - k.cx) / k.fx, (np.arange(H) - k.cy) / k.fy


def _check_intrinsics(intrinsics: CameraIntrinsics, shape: tuple[int, int], what: str) -> None:
    if not isinstance(intrinsics, CameraIntrinsics):
        raise InvalidInput(f"intrinsics must be a CameraIntrinsics, got {type(intrinsics).__name__}")
    if tuple(shape) != intrinsics.shape:
        raise InvalidInput(f"{what} shape {tuple(shape)} does not match the intrinsics {intrinsics.shape}")


def _band_fit(hist: np.ndarray, step: float, slope: float, icpt: float, band_px: float,
              v_min: int) -> tuple[float, float, int]:
    """Weighted least squares of d = a v + b on histogram cells within ``band_px`` of a line.

    Returns the new (slope, intercept) and the number of pixels in the band. Centred sums keep
    the normal equations well conditioned.
    """
    sw, swv, swd, swvv, swvd = _kernels.band_wls_kernel(hist, step, slope, icpt, band_px, v_min)
    if sw < 3:
        return slope, icpt, 0
    mv, md = swv / sw, swd / sw
    svv = swvv - sw * mv * mv
    if svv <= 1e-9 * max(swvv, 1.0):
        return slope, icpt, int(sw)
    a = (swvd - sw * mv * md) / svv
    return float(a), float(md - a * mv), int(sw)


def detect_ground(disparity: np.ndarray, intrinsics: CameraIntrinsics, *, roll_rad: float | None = None,
                  step_px: float = 0.25, max_disparity_px: float | None = None,
                  hough_min_count: int | None = None, hough_row_fraction: float = 0.2, hough_threshold: int = 30,
                  hough_theta_deg: float = 1.0, band_px: float = 0.75, refine_iterations: int = 3,
                  min_height_m: float = 0.03, max_height_m: float = 3.0,
                  min_pitch_deg: float = -30.0, max_pitch_deg: float = 50.0,
                  min_quality: float = 0.15, min_inliers: int = 300,
                  method: str = "hough") -> GroundPlane:
    """Find the floor in a disparity image by v-disparity (paper 4.3.1).

    1. Optional roll removal (:func:`derotate_disparity`).
    2. V-disparity histogram (:func:`~quadnav.perception.disparity.v_disparity`).
    3. Standard Hough transform (``cv2.HoughLines``) on the binarised histogram; the strongest
       line whose implied camera height and pitch are plausible is the ground candidate
       (vertical lines are obstacles, lines implying a camera below the floor are rejected).
    4. Robust refinement: iterated weighted least squares on the histogram cells within
       ``band_px`` of the current line (weights = pixel counts), which discards obstacles.
    5. Quality = inlier pixels / valid pixels in rows below the horizon.

    Parameters
    ----------
    disparity : ndarray, shape (H, W), float
        Disparity [px], NaN invalid.
    intrinsics : CameraIntrinsics
        Must match the image shape; ``baseline_m`` scales the recovered height.
    roll_rad : float, optional
        Camera roll about its optical axis [rad] (see :func:`camera_roll_from_attitude`).
    step_px, max_disparity_px : float
        V-disparity quantisation (see :func:`~quadnav.perception.disparity.v_disparity`; by
        default up to the image's largest disparity).
    hough_min_count : int, optional
        Histogram cells with at least this many pixels vote in the Hough transform
        (default 2 % of the image width).
    hough_row_fraction : float
        ... and at least this fraction of their row's largest count.
    hough_threshold : int
        Minimum Hough accumulator votes.
    hough_theta_deg : float
        Angular resolution of the Hough transform [deg].
    band_px : float
        Half-width of the refinement band [px of disparity].
    refine_iterations : int
        Weighted least-squares iterations.
    min_height_m, max_height_m, min_pitch_deg, max_pitch_deg : float
        Plausible camera poses; lines implying others are not the floor. A vertical v-disparity
        line (a fronto-parallel plane) means a 90 deg pitch, so ``max_pitch_deg`` below 90 is
        what tells a wall in front of the camera from a floor seen straight down.
    min_quality, min_inliers : float, int
        Below these the result has ``found=False``.
    method : str
        Recorded in the result (``"hough"``; the pipeline passes ``"hough+slic"``).

    Returns
    -------
    GroundPlane
        ``found=False`` (not an exception) when no plausible floor line exists.
    """
    check_image("disparity", disparity)
    _check_intrinsics(intrinsics, disparity.shape, "disparity")
    d = np.ascontiguousarray(disparity, dtype=np.float32)
    if roll_rad is not None:
        if not math.isfinite(roll_rad):
            raise InvalidInput(f"roll_rad must be finite, got {roll_rad}")
        if abs(roll_rad) > 1e-9:
            d = derotate_disparity(d, intrinsics, roll_rad)
    hist = v_disparity(d, step_px=step_px, max_disparity_px=max_disparity_px)
    return ground_from_vdisparity(hist, intrinsics, step_px=step_px, hough_min_count=hough_min_count,
                                  hough_row_fraction=hough_row_fraction,
                                  hough_threshold=hough_threshold, hough_theta_deg=hough_theta_deg,
                                  band_px=band_px, refine_iterations=refine_iterations,
                                  min_height_m=min_height_m, max_height_m=max_height_m,
                                  min_pitch_deg=min_pitch_deg, max_pitch_deg=max_pitch_deg,
                                  min_quality=min_quality, min_inliers=min_inliers, method=method)


def ground_from_vdisparity(hist: np.ndarray, intrinsics: CameraIntrinsics, *, step_px: float = 0.25,
                           hough_min_count: int | None = None, hough_row_fraction: float = 0.2,
                           hough_threshold: int = 30,
                           hough_theta_deg: float = 1.0, band_px: float = 0.75, refine_iterations: int = 3,
                           min_height_m: float = 0.03, max_height_m: float = 3.0,
                           min_pitch_deg: float = -30.0, max_pitch_deg: float = 50.0,
                           min_quality: float = 0.15, min_inliers: int = 300,
                           method: str = "hough") -> GroundPlane:
    """Steps 3-5 of :func:`detect_ground` on a ready v-disparity image (H, n_bins) int."""
    if not isinstance(hist, np.ndarray) or hist.ndim != 2 or hist.shape[0] != intrinsics.height:
        raise InvalidInput(f"v-disparity must be (H={intrinsics.height}, n_bins), got "
                           f"{getattr(hist, 'shape', type(hist).__name__)}")
    H, n_bins = hist.shape
    none = GroundPlane(found=False, method="none")
    if hough_min_count is None:
        hough_min_count = max(3, int(0.02 * intrinsics.width))
    # a cell votes if it holds enough pixels, absolutely and relative to its row's peak: a floor
    # row's peak is strong, and the bins its noise spreads into would only slow the Hough down
    binary = np.empty(hist.shape, np.uint8)
    if _kernels.hough_votes_kernel(np.ascontiguousarray(hist), int(hough_min_count), float(hough_row_fraction),
                                   binary) == 0:
        return none
    # only lines whose disparity grows downwards (theta in (90, 180) deg) can be a floor below the camera
    lines = cv2.HoughLines(binary, 1, math.radians(hough_theta_deg), int(hough_threshold),
                           min_theta=math.pi / 2, max_theta=math.pi)
    if lines is None:
        return none
    cand = None
    for rho, th in lines[:64, 0]:
        ct, st = math.cos(th), math.sin(th)
        if abs(ct) < 1e-6:
            continue  # horizontal in the histogram: constant row, not a floor
        slope = -st / ct * step_px  # image x = d / step, y = v:  x ct + y st = rho
        icpt = rho / ct * step_px
        h, pitch = ground_from_line(slope, icpt, intrinsics)
        if not (min_height_m <= h <= max_height_m):
            continue
        if not (math.radians(min_pitch_deg) <= pitch <= math.radians(max_pitch_deg)):
            continue
        cand = (slope, icpt)
        break
    if cand is None:
        return none
    slope, icpt = cand
    n_in = 0
    for it in range(max(1, refine_iterations)):
        # first pass wider: a 1-degree Hough line can be a pixel or two off at the image ends
        band = max(2.0, 2.0 * band_px) if it == 0 else band_px
        v_h = _horizon_row(slope, icpt)
        v_min = int(min(max(math.ceil(v_h), 0), H - 1))
        slope, icpt, n_in = _band_fit(hist, step_px, slope, icpt, band, v_min)
    h, pitch = ground_from_line(slope, icpt, intrinsics)
    if not (math.isfinite(h) and min_height_m <= h <= max_height_m):
        return none
    v_min = int(min(max(math.ceil(_horizon_row(slope, icpt)), 0), H - 1))
    valid_below = int(hist[v_min:, 1:].sum())
    quality = n_in / valid_below if valid_below else 0.0
    found = bool(n_in >= min_inliers and quality >= min_quality)
    return GroundPlane(found=found, slope=slope, intercept=icpt, camera_height_m=h, pitch_rad=pitch,
                       quality=float(quality), n_inliers=int(n_in), method=method if found else "none")


def _horizon_row(slope: float, icpt: float) -> float:
    """Row where the floor line reaches zero disparity (clamped to [-1e9, 1e9]; -1e9 for a level floor line)."""
    v = -icpt / slope if slope > 1e-12 else -1e9
    return min(max(v, -1e9), 1e9)


def height_above_ground(disparity: np.ndarray, ground: GroundPlane, intrinsics: CameraIntrinsics, *,
                        roll_rad: float | None = None) -> np.ndarray:
    """Height [m] of every pixel's point above the ground plane, ``h * (1 - d_f(v') / d)``.

    NaN where the disparity is invalid or the row is above the horizon (``d_f <= 0``).
    Returns float32 (H, W).
    """
    check_image("disparity", disparity)
    _check_intrinsics(intrinsics, disparity.shape, "disparity")
    if not ground.found:
        raise InvalidInput("ground plane was not found; no height above it")
    vr = derolled_rows(intrinsics, roll_rad or 0.0, disparity.shape)
    df = ground.slope * vr + ground.intercept
    d = disparity.astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        hgt = ground.camera_height_m * (1.0 - df / d)
    hgt[~(np.isfinite(d) & (d > 0) & (df > 0))] = np.nan
    return hgt.astype(np.float32)


def floor_mask(disparity: np.ndarray, ground: GroundPlane, intrinsics: CameraIntrinsics, *,
               tolerance_m: float = 0.03, tolerance_per_m: float = 0.01, roll_rad: float | None = None) -> np.ndarray:
    """Pixels on the floor: height above the ground plane within ``tolerance_m + tolerance_per_m * Z``.

    The tolerance grows with depth ``Z = fx B / d`` because stereo noise does. When the ground
    was not found the mask is all False.

    Returns
    -------
    ndarray, shape (H, W), bool
    """
    check_image("disparity", disparity)
    _check_intrinsics(intrinsics, disparity.shape, "disparity")
    fb = intrinsics.fx * intrinsics.baseline_m
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.float32(fb) / disparity.astype(np.float32)
    z[~(disparity > 0)] = np.nan
    return floor_mask_from_depth(z, ground, intrinsics, tolerance_m=tolerance_m, tolerance_per_m=tolerance_per_m,
                                 roll_rad=roll_rad)


def floor_mask_from_depth(depth: np.ndarray, ground: GroundPlane, intrinsics: CameraIntrinsics, *,
                          tolerance_m: float = 0.03, tolerance_per_m: float = 0.01,
                          roll_rad: float | None = None) -> np.ndarray:
    """:func:`floor_mask` computed from depth ``Z`` [m] instead of disparity (same test, no round trip)."""
    check_image("depth", depth)
    _check_intrinsics(intrinsics, depth.shape, "depth")
    if not ground.found:
        return np.zeros(depth.shape, bool)
    vr = derolled_rows(intrinsics, roll_rad or 0.0, depth.shape)
    df = ground.slope * vr + ground.intercept
    fb = intrinsics.fx * intrinsics.baseline_m
    z = depth.astype(np.float64)
    h = ground.camera_height_m
    with np.errstate(invalid="ignore"):
        hgt = h - z * (df * (h / fb))  # written as in the fused numba kernel
        return np.isfinite(z) & (z > 0) & (df > 0) & (np.abs(hgt) <= tolerance_m + tolerance_per_m * z)


def floorless_depth(depth: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Copy of ``depth`` with the floor pixels (``mask``) set to NaN (the paper's "floorless depth")."""
    check_image("depth", depth)
    if mask.shape != depth.shape:
        raise InvalidInput(f"floor mask shape {mask.shape} does not match depth {depth.shape}")
    out = depth.astype(np.float32, copy=True)
    out[mask] = np.nan
    return out

