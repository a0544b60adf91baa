"""Reading and writing depth images and camera files.

Depth on disk is a 16-bit PNG in millimetres (0 = invalid) or a ``.npy`` of float32 metres
(NaN = invalid); in memory it is always float32 metres with NaN for invalid.

A camera file (``camera.toml``) holds the intrinsics, the baseline, the pan-servo mount and the
pan angle of each view::

    [intrinsics]
    fx = 441.25  fy = 441.25  cx = 319.5  cy = 199.5  width = 640  height = 400
    baseline_m = 0.075
    [mount]
    pan_axis_xyz = [0.12, 0.0, 0.05]     # body frame [m]
    camera_offset_xyz = [0.02, 0.0, 0.03]
    pitch_deg = 20.0
    pan_limit_deg = 80.0
    [[view]]
    pan_deg = -45.0
    depth = "depth_-45.png"
    color = "color_-45.png"
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import tomli_w

from quadnav._toml import read_toml
from quadnav.conventions import DEPTH_PNG_SCALE
from quadnav.errors import InvalidInput
from quadnav.geometry.transforms import CameraMount
from quadnav.types import CameraIntrinsics


def read_depth(path: str | Path) -> np.ndarray:
    """Read a depth image as float32 metres (NaN invalid) from ``.png`` (mm) or ``.npy`` (m)."""
    path = Path(path)
    if not path.is_file():
        raise InvalidInput(f"{path}: no such depth file")
    if path.suffix.lower() == ".npy":
        d = np.load(path, allow_pickle=False)
        if d.ndim != 2:
            raise InvalidInput(f"{path}: depth must be 2-D, got shape {d.shape}")
        if np.issubdtype(d.dtype, np.integer):  # uint16 millimetres stored as .npy
            d = d.astype(np.float32) / DEPTH_PNG_SCALE
            d[d <= 0] = np.nan
        d = d.astype(np.float32)
        d[~np.isfinite(d) | (d <= 0)] = np.nan
        return d
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise InvalidInput(f"{path}: not a readable image")
    if img.ndim != 2 or img.dtype != np.uint16:
        raise InvalidInput(f"{path}: depth PNG must be single-channel 16-bit (mm), got {img.dtype} {img.shape}")
    d = img.astype(np.float32) / DEPTH_PNG_SCALE
    d[img == 0] = np.nan
    return d


def write_depth_png(path: str | Path, depth_m: np.ndarray) -> Path:
    """Write float metres (NaN invalid) as a 16-bit millimetre PNG (0 invalid, clipped at 65.535 m)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    d = np.asarray(depth_m, dtype=np.float64)
    mm = np.where(np.isfinite(d) & (d > 0), np.round(d * DEPTH_PNG_SCALE), 0)
    cv2.imwrite(str(path), np.clip(mm, 0, 65535).astype(np.uint16))
    return path


def read_color(path: str | Path) -> np.ndarray:
    """Read a colour image as RGB uint8 (H, W, 3)."""
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise InvalidInput(f"{path}: not a readable colour image")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def write_color_png(path: str | Path, rgb: np.ndarray) -> Path:
    """Write an RGB uint8 image."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(np.asarray(rgb, np.uint8), cv2.COLOR_RGB2BGR))
    return path


@dataclass(frozen=True)
class CameraFile:
    """Contents of a ``camera.toml``: intrinsics, mount and views (pan angle + file names)."""

    intrinsics: CameraIntrinsics
    mount: CameraMount
    views: tuple[dict[str, Any], ...] = ()


_INTR_KEYS = {"fx", "fy", "cx", "cy", "width", "height", "baseline_m"}
_MOUNT_KEYS = {"pan_axis_xyz", "camera_offset_xyz", "pitch_deg", "pan_limit_deg"}


def read_camera_file(path: str | Path) -> CameraFile:
    """Parse a ``camera.toml`` (see module docstring); unknown keys are rejected."""
    path = Path(path)
    data = read_toml(path, missing="no such camera file", error=InvalidInput)
    unknown = set(data) - {"intrinsics", "mount", "view"}
    if unknown:
        raise InvalidInput(f"{path}: unknown key {sorted(unknown)[0]!r}")
    intr = data.get("intrinsics")
    if not isinstance(intr, dict) or set(intr) != _INTR_KEYS:
        raise InvalidInput(f"{path}: [intrinsics] must have exactly {sorted(_INTR_KEYS)}")
    try:
        k = CameraIntrinsics(**{key: (int(v) if key in ("width", "height") else float(v))
                                for key, v in intr.items()})
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"{path}: bad [intrinsics]: {exc}") from None
    m = data.get("mount", {})
    bad = set(m) - _MOUNT_KEYS
    if bad:
        raise InvalidInput(f"{path}: unknown key mount.{sorted(bad)[0]}")
    defaults = CameraMount()
    mount = CameraMount(
        pan_axis_xyz=tuple(float(v) for v in m.get("pan_axis_xyz", defaults.pan_axis_xyz)),
        camera_offset_xyz=tuple(float(v) for v in m.get("camera_offset_xyz", defaults.camera_offset_xyz)),
        pitch_rad=float(np.deg2rad(m.get("pitch_deg", np.rad2deg(defaults.pitch_rad)))),
        pan_limit_rad=float(np.deg2rad(m.get("pan_limit_deg", np.rad2deg(defaults.pan_limit_rad)))),
    )
    views = tuple(dict(v) for v in data.get("view", []))
    for v in views:
        if "pan_deg" not in v:
            raise InvalidInput(f"{path}: every [[view]] needs pan_deg")
    return CameraFile(k, mount, views)


def write_camera_file(path: str | Path, cam: CameraFile) -> Path:
    """Write a ``camera.toml`` that :func:`read_camera_file` reads back."""
    k, m = cam.intrinsics, cam.mount
    data = {
        "intrinsics": {"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy, "width": int(k.width),
                       "height": int(k.height), "baseline_m": k.baseline_m},
        "mount": {"pan_axis_xyz": list(m.pan_axis_xyz), "camera_offset_xyz": list(m.camera_offset_xyz),
                  "pitch_deg": float(np.rad2deg(m.pitch_rad)),
                  "pan_limit_deg": float(np.rad2deg(m.pan_limit_rad))},
        "view": [dict(v) for v in cam.views],
    }
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(tomli_w.dumps(data))
    return path
