"""Depth <-> disparity and the v-disparity image (paper 4.3, eqs. 1.0 and 2.0)."""

from __future__ import annotations

import math

import numpy as np

from quadnav.errors import InvalidInput
from quadnav.perception import _kernels

__all__ = ["depth_to_disparity", "disparity_to_depth", "v_disparity", "n_disparity_bins", "check_image"]


def check_image(name: str, a: np.ndarray, *, allow_int: bool = False) -> np.ndarray:
    """Validate a 2-D float image (float32/float64; integer only if ``allow_int``)."""
    if not isinstance(a, np.ndarray):
        raise InvalidInput(f"{name} must be a numpy array, got {type(a).__name__}")
    if a.ndim != 2 or 0 in a.shape:
        raise InvalidInput(f"{name} must be a non-empty 2-D image, got shape {a.shape}")
    if not (np.issubdtype(a.dtype, np.floating) or (allow_int and np.issubdtype(a.dtype, np.integer))):
        raise InvalidInput(f"{name} must be a float image (float32 metres / pixels), got dtype {a.dtype}")
    return a


def _positive(name: str, v: float) -> float:
    v = float(v)
    if not (math.isfinite(v) and v > 0):
        raise InvalidInput(f"{name} must be a positive finite number, got {v}")
    return v


def depth_to_disparity(depth: np.ndarray, *, fx: float, baseline_m: float, min_depth_m: float = 0.35,
                       max_depth_m: float = 40.0) -> np.ndarray:
    """Disparity ``d = fx * B / Z`` of a depth image (paper eq. 1.0).

    Parameters
    ----------
    depth : ndarray, shape (H, W), float
        Depth along the optical axis [m]; NaN, 0, inf or negative mean invalid.
    fx : float
        Horizontal focal length [px].
    baseline_m : float
        Stereo baseline B [m].
    min_depth_m, max_depth_m : float
        Valid depth range [m]; depths outside it are invalid (the OAK-D sees nothing nearer
        than ~0.35 m at 400P).

    Returns
    -------
    ndarray, shape (H, W), float32
        Disparity [px]; NaN where the depth is invalid (never inf).
    """
    check_image("depth", depth)
    fx = _positive("fx", fx)
    baseline_m = _positive("baseline_m", baseline_m)
    min_depth_m = _positive("min_depth_m", min_depth_m)
    if not (max_depth_m > min_depth_m):
        raise InvalidInput(f"max_depth_m ({max_depth_m}) must exceed min_depth_m ({min_depth_m})")
    z = depth.astype(np.float32, copy=False)
    valid = (z >= min_depth_m) & (z <= max_depth_m)  # False for NaN
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.float32(fx * baseline_m) / z
    d[~valid] = np.nan
    return d


def disparity_to_depth(disparity: np.ndarray, *, fx: float, baseline_m: float,
                       min_disparity_px: float = 0.0) -> np.ndarray:
    """Depth ``Z = fx * B / d`` of a disparity image; the inverse of :func:`depth_to_disparity`.

    Parameters
    ----------
    disparity : ndarray, shape (H, W), float
        Disparity [px]; NaN, inf or ``<= min_disparity_px`` mean invalid.
    fx, baseline_m : float
        Focal length [px] and baseline [m].
    min_disparity_px : float
        Disparities at or below this are invalid (0 would be infinitely far).

    Returns
    -------
    ndarray, shape (H, W), float32
        Depth [m]; NaN where invalid.
    """
    check_image("disparity", disparity)
    fx = _positive("fx", fx)
    baseline_m = _positive("baseline_m", baseline_m)
    d = disparity.astype(np.float32, copy=False)
    valid = np.isfinite(d) & (d > min_disparity_px)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.float32(fx * baseline_m) / d
    z[~valid] = np.nan
    return z


def n_disparity_bins(max_disparity_px: float, step_px: float) -> int:
    """Number of v-disparity columns for disparities 0..``max_disparity_px`` in ``step_px`` steps."""
    return int(math.floor(max_disparity_px / step_px + 0.5)) + 1


def v_disparity(disparity: np.ndarray, *, step_px: float = 0.25, max_disparity_px: float | None = None) -> np.ndarray:
    """The v-disparity image (paper eq. 2.0): per image row, a histogram of its disparities.

    ``out[v, k]`` counts the pixels of row ``v`` whose disparity rounds to ``k * step_px``.
    A subpixel ``step_px`` (the OAK-D reports 1/8 px with 3 fractional bits) keeps the ground
    line sharp at long range where disparities are small.

    Parameters
    ----------
    disparity : ndarray, shape (H, W), float
        Disparity [px]; NaN and non-positive values are ignored.
    step_px : float
        Bin width [px].
    max_disparity_px : float, optional
        Largest disparity binned (larger ones are dropped); default the image's maximum.

    Returns
    -------
    ndarray, shape (H, n_bins), int32
        Counts; ``n_bins = round(max_disparity_px / step_px) + 1``.
    """
    check_image("disparity", disparity)
    step_px = _positive("step_px", step_px)
    d = np.ascontiguousarray(disparity, dtype=np.float32)
    if max_disparity_px is None:
        finite = d[np.isfinite(d)]
        max_disparity_px = float(finite.max()) if finite.size else step_px
    max_disparity_px = _positive("max_disparity_px", max_disparity_px)
    n_bins = n_disparity_bins(max_disparity_px, step_px)
    if n_bins > 1_000_000:
        raise InvalidInput(f"v-disparity would have {n_bins} columns; raise step_px or lower max_disparity_px")
    out = np.zeros((d.shape[0], n_bins), np.int32)
    _kernels.vdisparity_kernel(d, step_px, n_bins, out)
    return out
