import numpy as np
import pytest

from quadnav.errors import InvalidInput
from quadnav.perception.superpixels import slic_labels, superpixel_fill


def fill_reference(depth, labels, mode):
    out = depth.astype(np.float32).copy()
    for lab in np.unique(labels):
        m = labels == lab
        vals = depth[m]
        vals = vals[np.isfinite(vals) & (vals > 0)]
        mean = vals.astype(np.float64).mean() if vals.size else np.nan
        if mode == "replace":
            out[m] = mean
        else:
            out[m & ~(np.isfinite(depth) & (depth > 0))] = mean
    return out


@pytest.mark.parametrize("mode", ["fill", "replace"])
def test_fill_with_given_labels_matches_reference(mode):
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.5, 4, (30, 40)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.3] = np.nan
    labels = (np.arange(30)[:, None] // 10 * 4 + np.arange(40)[None, :] // 10).astype(np.int32)
    depth[labels == 5] = np.nan  # a superpixel without any valid depth stays invalid
    out = superpixel_fill(depth, None, labels=labels, mode=mode)
    np.testing.assert_allclose(out, fill_reference(depth, labels, mode), rtol=1e-6, equal_nan=True)
    assert np.isnan(out[labels == 5]).all()
    if mode == "fill":
        ok = np.isfinite(depth)
        np.testing.assert_array_equal(out[ok], depth[ok])


def test_slic_follows_colour_edges_and_fills_holes_from_the_right_region():
    H, W = 120, 160
    color = np.zeros((H, W, 3), np.uint8)
    color[:, :80] = (200, 30, 30)
    color[:, 80:] = (30, 30, 200)
    labels = slic_labels(color, n_segments=20, compactness=10.0, downscale=2)
    assert labels.shape == (H, W)
    # no superpixel straddles the colour edge
    for lab in np.unique(labels):
        cols = np.nonzero(labels == lab)[1]
        assert cols.max() < 80 or cols.min() >= 80
    depth = np.where(np.arange(W)[None, :] < 80, 1.0, 3.0).astype(np.float32).repeat(H, 0)
    holes = np.zeros((H, W), bool)
    holes[40:60, 60:100] = True
    depth_h = depth.copy()
    depth_h[holes] = np.nan
    out = superpixel_fill(depth_h, color, n_segments=20)
    np.testing.assert_allclose(out[holes], depth[holes], rtol=1e-6)


def test_bad_input():
    with pytest.raises(InvalidInput, match="uint8"):
        slic_labels(np.zeros((10, 10, 3), np.float32))
    with pytest.raises(InvalidInput, match="color shape"):
        superpixel_fill(np.zeros((10, 10), np.float32), np.zeros((5, 5, 3), np.uint8))
    with pytest.raises(InvalidInput, match="mode"):
        superpixel_fill(np.zeros((10, 10), np.float32), None, labels=np.zeros((10, 10), int), mode="mean")
    with pytest.raises(InvalidInput, match="labels shape"):
        superpixel_fill(np.zeros((10, 10), np.float32), None, labels=np.zeros((3, 3), int))
