import numpy as np
import pytest

from quadnav.errors import InvalidInput
from quadnav.geometry import CameraMount
from quadnav.io import CameraFile, read_camera_file, read_depth, write_camera_file, write_depth_png
from quadnav.types import CameraIntrinsics


def test_depth_png_round_trip(tmp_path):
    d = np.full((4, 5), 1.2345, np.float32)
    d[0, 0] = np.nan
    p = write_depth_png(tmp_path / "d.png", d)
    back = read_depth(p)
    assert np.isnan(back[0, 0])
    np.testing.assert_allclose(back[1:], 1.234, atol=1e-3 + 1e-6)


def test_depth_npy_invalids(tmp_path):
    d = np.array([[0.0, -1.0], [np.inf, 2.0]], np.float32)
    np.save(tmp_path / "d.npy", d)
    back = read_depth(tmp_path / "d.npy")
    assert np.isnan(back[0]).all() and np.isnan(back[1, 0]) and back[1, 1] == 2.0
    with pytest.raises(InvalidInput):
        read_depth(tmp_path / "missing.png")


def test_camera_file_round_trip(tmp_path):
    cam = CameraFile(CameraIntrinsics.oakd_400p(), CameraMount(), ({"pan_deg": -45.0, "depth": "a.png"},))
    p = write_camera_file(tmp_path / "camera.toml", cam)
    back = read_camera_file(p)
    assert back.intrinsics == cam.intrinsics
    assert back.views == cam.views
    np.testing.assert_allclose(back.mount.pitch_rad, cam.mount.pitch_rad)
    p.write_text(p.read_text() + "\nbogus = 1\n")
    with pytest.raises(InvalidInput, match="bogus"):
        read_camera_file(p)
