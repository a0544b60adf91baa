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


def _images():
    from skimage import data

    rng = np.random.default_rng(3)
    yield data.astronaut()[::3, ::3]  # 171 x 171
    yield data.coffee()[::4, ::4]
    yield rng.integers(0, 256, (60, 90, 3), dtype=np.uint8)
    smooth = np.zeros((80, 120, 3), np.uint8)  # a narrow colour range (rescaled to [0, 1] by slic)
    smooth[..., 0] = np.linspace(90, 110, 120).astype(np.uint8)[None, :]
    smooth[..., 1] = 100 + (np.arange(80) // 20)[:, None]
    smooth[..., 2] = 100
    yield smooth
    yield np.full((20, 30, 3), 128, np.uint8)  # flat: imax == imin


@pytest.mark.parametrize("n_segments,compactness,iters", [(400, 10.0, 5), (50, 1.0, 10), (7, 30.0, 3)])
def test_numba_slic_gives_scikit_image_labels(n_segments, compactness, iters):
    from skimage.segmentation import slic

    from quadnav.perception.superpixels import slic_numba

    for img in _images():
        ref = slic(img, n_segments=n_segments, compactness=compactness, start_label=0, channel_axis=-1,
                   max_num_iter=iters, enforce_connectivity=True)
        np.testing.assert_array_equal(slic_numba(img, n_segments=n_segments, compactness=compactness,
                                                 max_num_iter=iters), ref)
        ref = slic(img, n_segments=n_segments, compactness=compactness, start_label=0, channel_axis=-1,
                   max_num_iter=iters, enforce_connectivity=False)
        np.testing.assert_array_equal(slic_numba(img, n_segments=n_segments, compactness=compactness,
                                                 max_num_iter=iters, enforce_connectivity=False), ref)


def test_lab_kernel_matches_scikit_image():
    from skimage.color import rgb2lab
    from skimage.util import img_as_float

    from quadnav.perception.superpixels import rgb_to_lab

    for img in _images():
        f = img_as_float(img)  # what slic() does before rgb2lab
        f = f - f.min()
        if f.max() > 0:
            f /= f.max()
        ref = rgb2lab(f[None])[0] * 0.1
        np.testing.assert_array_equal(np.moveaxis(rgb_to_lab(img, 0.1), 0, -1), ref)


@pytest.mark.parametrize("downscale", [1, 2, 3])
def test_slic_labels_both_implementations_and_low_resolution_fill(downscale):
    from skimage import data

    from quadnav.perception.superpixels import superpixel_fill_reference

    color = np.ascontiguousarray(data.astronaut()[:240, :300])
    ref = slic_labels(color, n_segments=60, downscale=downscale, impl="skimage")
    np.testing.assert_array_equal(slic_labels(color, n_segments=60, downscale=downscale), ref)
    rng = np.random.default_rng(1)
    depth = rng.uniform(0.5, 4, ref.shape).astype(np.float32)
    depth[rng.random(depth.shape) < 0.3] = np.nan
    depth[rng.random(depth.shape) < 0.05] = 0.0
    small = slic_labels(color, n_segments=60, downscale=downscale, full_resolution=False)
    for mode in ("fill", "replace"):
        want = superpixel_fill_reference(depth, ref, mode)
        np.testing.assert_array_equal(superpixel_fill(depth, None, labels=ref, mode=mode), want)
        np.testing.assert_array_equal(superpixel_fill(depth, color, n_segments=60, downscale=downscale, mode=mode),
                                      want)
        if small.shape != depth.shape:  # the kernel's integer upsampling is OpenCV's nearest neighbour
            got = np.empty_like(depth)
            from quadnav.perception import _kernels

            n = int(small.max()) + 1
            _kernels.superpixel_fill_kernel(depth, small, downscale, n, mode == "replace", np.empty(n),
                                            np.empty(n, np.int64), got)
            np.testing.assert_array_equal(got, want)
