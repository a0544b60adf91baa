"""Superpixel depth augmentation (paper 4.3.1) with scikit-image SLIC.

When the ground fit is poor (holes, wrong depths on textureless floor), the colour image is
cut into SLIC superpixels and each superpixel's invalid pixels get the mean of its valid
depths (``mode="fill"``, the default), or, as the paper literally says, every pixel of the
superpixel gets that mean (``mode="replace"``). Ground detection then runs again.

SLIC runs on a ``downscale``-times smaller image (the labels are upsampled with nearest
neighbour), which keeps it within ~60 ms per 640x400 view.
"""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np
from skimage.segmentation import slic

from quadnav.errors import InvalidInput
from quadnav.perception.disparity import check_image

__all__ = ["slic_labels", "superpixel_fill"]


def slic_labels(color: np.ndarray, *, n_segments: int = 400, compactness: float = 10.0,
                downscale: int = 2, max_num_iter: int = 5) -> np.ndarray:
    """SLIC superpixel labels of an RGB image, computed at ``1/downscale`` resolution.

    Parameters
    ----------
    color : ndarray, shape (H, W, 3), uint8
        RGB image registered to the depth image.
    n_segments, compactness : int, float
        SLIC parameters (scikit-image).
    downscale : int
        Integer shrink factor for speed (1 = full resolution).
    max_num_iter : int
        SLIC iterations (scikit-image's default is 10; 5 converges well enough here).

    Returns
    -------
    ndarray, shape (H, W), int32
        Labels 0..n-1.
    """
    if not isinstance(color, np.ndarray) or color.ndim != 3 or color.shape[2] != 3 or color.dtype != np.uint8:
        raise InvalidInput(f"color must be a uint8 (H, W, 3) RGB image, got "
                           f"{getattr(color, 'dtype', None)} {getattr(color, 'shape', None)}")
    if int(n_segments) < 1 or not (compactness > 0) or int(downscale) < 1:
        raise InvalidInput("n_segments and downscale must be >= 1 and compactness > 0")
    H, W = color.shape[:2]
    small = color
    if downscale > 1:
        small = cv2.resize(color, (max(1, W // downscale), max(1, H // downscale)), interpolation=cv2.INTER_AREA)
    lab = slic(small, n_segments=int(n_segments), compactness=float(compactness), start_label=0,
               channel_axis=-1, max_num_iter=int(max_num_iter), enforce_connectivity=True)
    lab = lab.astype(np.int32)
    if lab.shape != (H, W):
        lab = cv2.resize(lab, (W, H), interpolation=cv2.INTER_NEAREST)
    return lab


def superpixel_fill(depth: np.ndarray, color: np.ndarray, *, n_segments: int = 400, compactness: float = 10.0,
                    downscale: int = 2, mode: Literal["fill", "replace"] = "fill",
                    labels: np.ndarray | None = None) -> np.ndarray:
    """Depth with each superpixel's invalid pixels set to the mean of its valid depths.

    Parameters
    ----------
    depth : ndarray, shape (H, W), float
        Depth [m], NaN invalid.
    color : ndarray, shape (H, W, 3), uint8
        RGB image registered to ``depth``.
    n_segments, compactness, downscale : see :func:`slic_labels`.
    mode : {"fill", "replace"}
        ``"fill"`` sets only invalid pixels; ``"replace"`` sets every pixel of a superpixel
        to the mean (the paper's wording).
    labels : ndarray, shape (H, W), int, optional
        Precomputed superpixel labels (skips SLIC).

    Returns
    -------
    ndarray, shape (H, W), float32
        Augmented depth; superpixels with no valid depth stay NaN.
    """
    check_image("depth", depth)
    if mode not in ("fill", "replace"):
        raise InvalidInput(f"mode must be 'fill' or 'replace', got {mode!r}")
    if labels is None:
        if color is None or np.asarray(color).shape[:2] != depth.shape:
            raise InvalidInput(f"color shape {getattr(color, 'shape', None)} does not match depth {depth.shape}")
        labels = slic_labels(color, n_segments=n_segments, compactness=compactness, downscale=downscale)
    elif labels.shape != depth.shape:
        raise InvalidInput(f"labels shape {labels.shape} does not match depth {depth.shape}")
    z = depth.astype(np.float32, copy=False)
    valid = np.isfinite(z) & (z > 0)
    lab = labels.ravel()
    n = int(lab.max()) + 1
    sums = np.bincount(lab, weights=np.where(valid, z, 0).ravel(), minlength=n)
    cnt = np.bincount(lab, weights=valid.ravel(), minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = (sums / cnt).astype(np.float32)  # NaN for superpixels without valid depth
    filled = mean[labels]
    if mode == "replace":
        return filled
    out = z.copy()
    out[~valid] = filled[~valid]
    return out
