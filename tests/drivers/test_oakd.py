"""OAK-D driver against a fake ``depthai`` module injected into sys.modules (v2 and v3 APIs)."""

import math
import sys
import types

import numpy as np
import pytest

from quadnav.drivers.base import DepthCamera
from quadnav.drivers.oakd import OakDCamera, depth_mm_to_m
from quadnav.errors import DeviceError, InvalidInput
from quadnav.geometry.transforms import CameraMount

K_RIGHT = [[440.0, 0.0, 321.5], [0.0, 439.0, 198.25], [0.0, 0.0, 1.0]]


class Msg:
    def __init__(self, frame):
        self.frame = frame

    def getFrame(self):  # noqa: N802 - depthai's name
        return self.frame


class Queue:
    def __init__(self, make):
        self.make = make
        self.n = 0
        self.stale = 3  # frames sitting in the queue before capture
        self.dead = False

    def tryGetAll(self):  # noqa: N802
        out = [Msg(self.make(-1)) for _ in range(self.stale)]
        self.stale = 0
        return out

    def tryGet(self):  # noqa: N802
        if self.dead:
            return None
        self.n += 1
        return Msg(self.make(self.n))


def depth_frame(n):
    f = np.full((400, 640), 1000 + max(n, 0), dtype=np.uint16)
    f[:, :10] = 0
    return f


def image_frame(n):
    return np.full((400, 640), 7, dtype=np.uint8)


def make_fake_depthai(version: str, *, fail_device=False):
    dai = types.ModuleType("depthai")
    dai.__version__ = version
    calls = []
    dai.calls = calls
    dai.CameraBoardSocket = types.SimpleNamespace(CAM_A="A", CAM_B="B", CAM_C="C")

    class Output:
        def __init__(self, name):
            self.name = name

        def link(self, target):
            calls.append(("link", self.name, target))

        def createOutputQueue(self, maxSize=8, blocking=True):  # noqa: N802,N803
            calls.append(("queue", self.name, maxSize, blocking))
            return dai.queues[self.name]

    class StereoDepth:
        PresetMode = types.SimpleNamespace(ROBOTICS="robotics", DEFAULT="default")

        def __init__(self):
            self.left, self.right = "stereo.left", "stereo.right"
            self.depth = Output("depth")
            self.rectifiedRight = Output("rectified_right")

        def __getattr__(self, name):
            if name.startswith("set"):
                return lambda *a: calls.append((name, *a))
            raise AttributeError(name)

    class MonoCamera:
        def __init__(self):
            self.out = Output("mono")

        def __getattr__(self, name):
            if name.startswith("set"):
                return lambda *a: calls.append(("mono." + name, *a))
            raise AttributeError(name)

    class Camera:
        def build(self, sock):
            calls.append(("camera.build", sock))
            self.sock = sock
            return self

        def requestOutput(self, size, fps=None):  # noqa: N802
            calls.append(("requestOutput", self.sock, size, fps))
            return Output("cam" + self.sock)

    class XLinkOut:
        def __init__(self):
            self.input = "xlink.input"

        def setStreamName(self, n):  # noqa: N802
            calls.append(("xlink", n))

    nodes = {"StereoDepth": StereoDepth, "Camera": Camera}
    if version.startswith("2"):
        nodes.update(MonoCamera=MonoCamera, XLinkOut=XLinkOut)
    dai.node = types.SimpleNamespace(**nodes)
    dai.MonoCameraProperties = types.SimpleNamespace(SensorResolution=types.SimpleNamespace(THE_400_P="400p"))
    dai.queues = {"depth": Queue(depth_frame), "rectified_right": Queue(image_frame)}

    class Calib:
        def getCameraIntrinsics(self, sock, w, h):  # noqa: N802
            calls.append(("intrinsics", sock, w, h))
            return K_RIGHT

        def getBaselineDistance(self, a, b):  # noqa: N802
            calls.append(("baseline", a, b))
            return -7.5  # cm; sign depends on the camera order

    class Device:
        def __init__(self, *args):
            if fail_device:
                raise RuntimeError("No available devices")
            calls.append(("device", len(args)))

        def readCalibration(self):  # noqa: N802
            return Calib()

        def getOutputQueue(self, name, maxSize, blocking):  # noqa: N803,N802
            calls.append(("queue", name, maxSize, blocking))
            return dai.queues[name]

        def close(self):
            calls.append(("close",))

    class Pipeline:
        def __init__(self, *args):
            pass

        def create(self, cls):
            return cls()

        def start(self):
            calls.append(("start",))

        def stop(self):
            calls.append(("stop",))

    dai.Device, dai.Pipeline = Device, Pipeline
    dai.DeviceInfo = lambda s: s
    return dai


class FixedPan:
    limit_rad = math.radians(80)

    def __init__(self, a):
        self.a = a

    def command(self, a):
        self.a = a

    def angle(self):
        return self.a

    def settled(self):
        return True


@pytest.mark.parametrize("version", ["2.28.0.0", "3.12.0"])
def test_capture_with_fake_depthai(monkeypatch, version, clock):
    dai = make_fake_depthai(version)
    monkeypatch.setitem(sys.modules, "depthai", dai)
    mount = CameraMount()
    clock.t = 3.25
    cam = OakDCamera(pan=FixedPan(math.radians(45)), mount=mount, clock=clock)
    assert isinstance(cam, DepthCamera)
    assert cam.api == int(version[0])
    ii = cam.intrinsics
    assert (ii.fx, ii.fy, ii.cx, ii.cy, ii.width, ii.height) == (440.0, 439.0, 321.5, 198.25, 640, 400)
    assert ii.baseline_m == pytest.approx(0.075)
    assert ("setLeftRightCheck", True) in dai.calls and ("setSubpixel", True) in dai.calls
    assert ("setExtendedDisparity", False) in dai.calls
    assert ("intrinsics", "C", 640, 400) in dai.calls
    if version.startswith("2"):
        assert ("mono.setResolution", "400p") in dai.calls and ("xlink", "depth") in dai.calls
    else:
        assert ("requestOutput", "B", (640, 400), 15.0) in dai.calls and ("start",) in dai.calls
    f = cam.capture()
    # stale frames flushed, one fresh frame discarded, the second one returned (1000 + 2 mm)
    assert f.depth.dtype == np.float32 and f.depth.shape == (400, 640)
    assert np.all(np.isnan(f.depth[:, :10]))
    assert f.depth[0, 10] == pytest.approx(1.002)
    assert f.pan_rad == pytest.approx(math.radians(45))
    assert np.allclose(f.T_body_camera, mount.T_body_camera(math.radians(45)))
    assert f.stamp_s == 3.25
    assert f.color.shape == (400, 640, 3) and f.color[0, 0, 2] == 7
    cam.close()
    assert ("close",) in dai.calls


def test_missing_package(monkeypatch):
    monkeypatch.setitem(sys.modules, "depthai", None)
    with pytest.raises(DeviceError, match=r"pip install 'quadnav\[hardware\]'"):
        OakDCamera()


def test_missing_device(monkeypatch):
    monkeypatch.setitem(sys.modules, "depthai", make_fake_depthai("3.12.0", fail_device=True))
    with pytest.raises(DeviceError, match="No available devices.*USB3"):
        OakDCamera()


def test_frame_timeout_and_unknown_pan(monkeypatch):
    dai = make_fake_depthai("3.12.0")
    monkeypatch.setitem(sys.modules, "depthai", dai)
    cam = OakDCamera(timeout_s=0.05, with_image=False)
    dai.queues["depth"].dead = True
    with pytest.raises(DeviceError, match="no depth frame"):
        cam.capture()
    cam2 = OakDCamera(pan=FixedPan(float("nan")), with_image=False)
    with pytest.raises(DeviceError, match="pan servo angle unknown"):
        cam2.capture()


def test_depth_mm_to_m():
    raw = np.array([[0, 1, 65535], [350, 1000, 0]], dtype=np.uint16)
    d = depth_mm_to_m(raw)
    ref = np.where(raw == 0, np.nan, raw.astype(np.float64) / 1000.0)
    assert d.dtype == np.float32
    np.testing.assert_allclose(d, ref, rtol=1e-6)
    with pytest.raises(InvalidInput):
        depth_mm_to_m(raw.astype(np.float32))
    with pytest.raises(InvalidInput):
        OakDCamera(width=1280, height=800)
