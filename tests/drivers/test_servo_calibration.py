import math

import numpy as np
import pytest
import tomli_w
from hypothesis import given, settings
from hypothesis import strategies as st

from quadnav.drivers.servo_calibration import ServoCalibration, ServoChannel, load_servo_calibration
from quadnav.errors import InvalidConfig, InvalidInput


def test_pulse_formula_and_inverse():
    c = ServoChannel(channel=0, direction=-1, offset_rad=0.2, center_us=1450, us_per_rad=600)
    assert c.angle_to_us(0.2) == pytest.approx(1450)
    assert c.angle_to_us(0.7) == pytest.approx(1450 - 300)
    assert c.us_to_angle(1150) == pytest.approx(0.7)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(direction=st.sampled_from([1, -1]), offset=st.floats(-0.5, 0.5), scale=st.floats(300, 900),
       a=st.floats(-1.2, 1.2))
def test_roundtrip_inside_limits_and_monotone(direction, offset, scale, a):
    c = ServoChannel(channel=3, direction=direction, offset_rad=offset, us_per_rad=scale,
                     min_rad=-1.3, max_rad=1.3, min_us=400, max_us=2600)
    lo, hi = c.limits()
    a_c = float(np.clip(a, lo, hi))
    assert c.us_to_angle(c.angle_to_us(a)) == pytest.approx(a_c, abs=1e-9)
    assert min(c.min_us, c.max_us) - 1e-6 <= c.angle_to_us(a) <= c.max_us + 1e-6
    d = c.angle_to_us(a_c + 1e-3) - c.angle_to_us(a_c) if a_c + 1e-3 <= hi else 0.0
    assert d * direction >= 0


def test_with_zero_at_us():
    c = ServoChannel(channel=0, direction=-1).with_zero_at_us(1560)
    assert c.angle_to_us(0.0) == pytest.approx(1560)


def test_validation():
    with pytest.raises(InvalidInput):
        ServoChannel(channel=16)
    with pytest.raises(InvalidInput):
        ServoChannel(channel=0, direction=2)
    with pytest.raises(InvalidInput):
        ServoChannel(channel=0, min_rad=1.0, max_rad=0.5)
    joints = tuple(ServoChannel(channel=0) for _ in range(12))
    with pytest.raises(InvalidInput, match="more than one servo"):
        ServoCalibration(joints)


def test_toml_roundtrip(tmp_path):
    cal = ServoCalibration.default()
    d = cal.to_dict()
    d["joints"]["FL"]["knee"]["offset_deg"] = 7.5
    p = tmp_path / "servos.toml"
    p.write_text(tomli_w.dumps({"servo_calibration": d}))
    back = load_servo_calibration(p)
    assert back.joint(1, 2).offset_rad == pytest.approx(math.radians(7.5))
    assert back.joint(0, 0) == cal.joint(0, 0)
    assert back.pan.channel == 12
    lo, hi = back.limits()
    assert lo.shape == (4, 3) and np.all(lo < hi)


def test_toml_errors_name_the_key(tmp_path):
    d = ServoCalibration.default().to_dict()
    d["joints"]["RR"]["hip"]["chanel"] = 3
    with pytest.raises(InvalidConfig, match=r"joints\.RR\.hip\.chanel: unknown key"):
        ServoCalibration.from_dict(d)
    d = ServoCalibration.default().to_dict()
    del d["joints"]["RL"]["knee"]
    with pytest.raises(InvalidConfig, match=r"joints\.RL\.knee: missing"):
        ServoCalibration.from_dict(d)
    d = ServoCalibration.default().to_dict()
    d["joints"]["FR"]["hip"]["channel"] = 0
    with pytest.raises(InvalidConfig, match="more than one servo"):
        ServoCalibration.from_dict(d)
    with pytest.raises(InvalidConfig, match="not found"):
        load_servo_calibration(tmp_path / "nope.toml")
