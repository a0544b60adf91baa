import sys
import threading
import time
import types

import pytest
from fakes_hw import FakeBus

from quadnav.drivers.base import Clock
from quadnav.drivers.clock import WallClock
from quadnav.drivers.i2c import I2CBus, I2CDevice, open_bus
from quadnav.errors import DeviceError, InvalidInput


def test_open_bus_without_smbus2(monkeypatch):
    monkeypatch.setitem(sys.modules, "smbus2", None)
    with pytest.raises(DeviceError, match="smbus2"):
        open_bus(1)


def test_open_bus_missing_device(monkeypatch):
    fake = types.ModuleType("smbus2")

    def SMBus(n):  # noqa: N802 - smbus2's name
        raise FileNotFoundError(2, "No such file or directory")

    fake.SMBus = SMBus
    monkeypatch.setitem(sys.modules, "smbus2", fake)
    with pytest.raises(DeviceError, match="/dev/i2c-1.*raspi-config"):
        open_bus(1)


def test_device_reads_writes_and_validation():
    bus = FakeBus()
    assert isinstance(bus, I2CBus)
    dev = I2CDevice(bus, 0x40, "X")
    dev.write_u16_be(0x10, 0xABCD)
    assert dev.read_u8(0x10) == 0xAB and dev.read_u16_be(0x10) == 0xABCD
    assert dev.read_block(0x10, 2) == b"\xab\xcd"
    with pytest.raises(InvalidInput):
        I2CDevice(bus, 0x80, "X")
    with pytest.raises(InvalidInput):
        I2CDevice(object(), 0x40, "X")
    with pytest.raises(InvalidInput):
        dev.write_u8(0x10, 256)
    with pytest.raises(InvalidInput):
        dev.read_block(0x10, 33)
    bus.fail = True
    with pytest.raises(DeviceError, match="X at I2C address 0x40: reading register 0x10"):
        dev.read_u8(0x10)


def test_devices_on_one_bus_share_a_lock():
    bus = FakeBus()
    a, b = I2CDevice(bus, 0x40, "A"), I2CDevice(bus, 0x29, "B")
    assert a.lock is b.lock
    assert I2CDevice(FakeBus(), 0x40, "C").lock is not a.lock
    # a multi-transfer sequence under the lock is not interleaved by another thread
    order = []
    with a.lock:
        t = threading.Thread(target=lambda: (b.write_u8(1, 1), order.append("b")))
        t.start()
        time.sleep(0.05)
        order.append("a")
    t.join(2)
    assert order == ["a", "b"]


def test_wall_clock():
    c = WallClock()
    assert isinstance(c, Clock)
    t0 = c.now()
    c.sleep(0.01)
    c.sleep(-1.0)
    assert 0.009 <= c.now() - t0 < 1.0
    with pytest.raises(InvalidInput):
        c.sleep(float("nan"))
