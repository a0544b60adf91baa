import numpy as np
import pytest
from scenes import FLOOR_Z, robot_frames

from quadnav.cli import main
from quadnav.geometry.transforms import CameraMount
from quadnav.io import CameraFile, write_camera_file, write_depth_png
from quadnav.types import CameraIntrinsics, HeightMap
from quadnav.viz.heightmap_plot import save_heightmap_png


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    d = tmp_path_factory.mktemp("map")
    frames = robot_frames([(1.0, 1.3, -0.2, 0.2, FLOOR_Z, FLOOR_Z + 0.1)], noise=True)
    paths = []
    for f, p in zip(frames, (-45, 0, 45)):
        paths.append(str(write_depth_png(d / f"depth_{p}.png", f.depth)))
    cam = write_camera_file(d / "camera.toml", CameraFile(CameraIntrinsics.oakd_400p(), CameraMount(),
                                                          tuple({"pan_deg": float(p)} for p in (-45, 0, 45))))
    return d, paths, str(cam)


def test_map_command_writes_npz_and_png(scene, capsys):
    d, paths, cam = scene
    out, png = d / "map.npz", d / "map.png"
    cfg = d / "c.toml"
    cfg.write_text("[perception]\nvoxel_size_m = 0.05\nocclusion = \"ray\"\n")
    assert main(["map", *paths, "--camera", cam, "--config", str(cfg), "--tof", "0.2", "--out", str(out),
                 "--png", str(png)]) == 0
    text = capsys.readouterr().out
    for stage in ("disparity", "ground", "voxels", "heightmap", "occlusion", "walls", "total"):
        assert stage in text
    assert "floor found" in text
    hm = HeightMap.load(out)
    assert hm.meta["occlusion"] == "ray" and hm["tof_obstacle"].any()
    i, j = hm.xy_to_cell(np.array([1.15, 0.0]))
    assert hm["elevation"][i, j] == pytest.approx(0.1, abs=0.01)
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"


def test_map_command_errors_are_one_line(scene, capsys):
    d, paths, cam = scene
    assert main(["map", *paths[:2], "--camera", cam, "--out", str(d / "x.npz")]) == 1
    assert "pan angle" in capsys.readouterr().err
    assert main(["map", paths[0], "--camera", cam, "--pan", "95", "--out", str(d / "x.npz")]) == 1
    assert "outside" in capsys.readouterr().err
    assert main(["map", str(d / "missing.png"), "--camera", cam, "--pan", "0", "--out", str(d / "x.npz")]) == 1
    assert "no such depth file" in capsys.readouterr().err


def test_png_of_a_map_without_optional_layers(tmp_path):
    e = np.zeros((20, 30), np.float32)
    e[5:8, 10:12] = 0.2
    e[0] = np.nan
    p = save_heightmap_png(HeightMap({"elevation": e}, 0.1, (-1.0, -1.5)), tmp_path / "m.png", title="t")
    assert p.stat().st_size > 5000
