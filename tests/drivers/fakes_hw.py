"""Fakes for the hardware drivers: an smbus2-like bus that records traffic, and a manual clock."""

from __future__ import annotations

import math

import numpy as np

from quadnav.drivers.imu import GRAVITY

ADDR = 0x29


class FakeBus:
    """Register-file I2C bus. Subclass and override ``on_read``/``on_write`` for device behaviour."""

    def __init__(self) -> None:
        self.regs: dict[tuple[int, int], int] = {}
        self.log: list[tuple] = []
        self.fail = False

    def on_read(self, addr: int, reg: int) -> int:
        return self.regs.get((addr, reg), 0)

    def on_write(self, addr: int, reg: int, value: int) -> None:
        self.regs[(addr, reg)] = value

    def _check(self):
        if self.fail:
            raise OSError(121, "Remote I/O error")

    def read_byte_data(self, addr, reg):
        self._check()
        self.log.append(("r", addr, reg))
        return self.on_read(addr, reg)

    def write_byte_data(self, addr, reg, value):
        self._check()
        self.log.append(("w", addr, reg, value))
        self.on_write(addr, reg, value)

    def read_i2c_block_data(self, addr, reg, length):
        self._check()
        self.log.append(("rb", addr, reg, length))
        return [self.on_read(addr, reg + k) for k in range(length)]

    def write_i2c_block_data(self, addr, reg, data):
        self._check()
        self.log.append(("wb", addr, reg, list(data)))
        for k, v in enumerate(data):
            self.on_write(addr, reg + k, v)

    def writes(self):
        """Byte writes as (reg, value), block writes as (reg, [bytes])."""
        out = []
        for e in self.log:
            if e[0] == "w":
                out.append((e[2], e[3]))
            elif e[0] == "wb":
                out.append((e[2], e[3]))
        return out


class ManualClock:
    def __init__(self, t: float = 0.0) -> None:
        self.t = t

    def now(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += max(0.0, dt)


class FakeVl53(FakeBus):
    """Behavioural VL53L0X: register pages selected by 0xFF, SPAD handshake, single-shot ranging."""

    def __init__(self, *, model=0xEE, range_mm=734, status=11, ready_after=2, never_ready=False):
        super().__init__()
        self.page = 0
        self.model = model
        self.range_mm = range_mm
        self.status = status
        self.ready_after = ready_after
        self.never_ready = never_ready
        self.polls = 0
        self.busy = 0
        self.spad_polls = 0
        self.interrupt = 0
        self.page_regs = {(0, 0xB0 + k): 0xFF for k in range(6)}
        self.page_regs[(1, 0x91)] = 0x3C     # stop variable
        self.page_regs[(7, 0x92)] = 0x80 | 5  # aperture SPADs, 5 of them

    def on_write(self, addr, reg, value):
        assert addr == ADDR
        if reg == 0xFF:
            self.page = value
            return
        self.page_regs[(self.page, reg)] = value
        if self.page == 0 and reg == 0x00 and value & 0x01:
            self.busy = 1
            self.polls = 0
            self.interrupt = 0
        if self.page == 0 and reg == 0x0B:
            self.interrupt = 0
        if self.page == 7 and reg == 0x83 and value == 0:
            self.spad_polls = 0

    def on_read(self, addr, reg):
        if self.page == 0 and reg == 0xC0:
            return self.model
        if self.page == 0 and reg == 0x00:
            if self.busy:
                self.busy = 0
                return 0x01
            return 0x00
        if self.page == 0 and reg == 0x13:
            self.polls += 1
            if not self.never_ready and self.polls > self.ready_after:
                self.interrupt = 0x04
            return self.interrupt
        if self.page == 0 and reg == 0x14:
            return (self.status << 3) | 0x01
        if self.page == 0 and reg == 0x1E:
            return self.range_mm >> 8
        if self.page == 0 and reg == 0x1F:
            return self.range_mm & 0xFF
        if self.page == 7 and reg == 0x83:
            self.spad_polls += 1
            return 0x00 if self.spad_polls < 3 else 0x10
        return self.page_regs.get((self.page, reg), 0)


class FakeMpu(FakeBus):
    def __init__(self, who=0x68):
        super().__init__()
        self.who = who
        self.accel = np.array([0.0, 0.0, GRAVITY])
        self.gyro = np.zeros(3)
        self.noise = 0.0
        self.rng = np.random.default_rng(1)

    def sample(self):
        afs = (self.regs.get((0x68, 0x1C), 0) >> 3) & 3
        fs = (self.regs.get((0x68, 0x1B), 0) >> 3) & 3
        a_lsb = 16384.0 / 2**afs / GRAVITY
        g_lsb = 32768.0 / (250 * 2**fs) * 180 / math.pi
        g = self.gyro + self.noise * self.rng.standard_normal(3)
        vals = np.concatenate([np.round(self.accel * a_lsb), [0.0], np.round(g * g_lsb)])
        return np.clip(vals, -32768, 32767).astype(">i2").tobytes()

    def read_i2c_block_data(self, addr, reg, length):
        assert (addr, reg, length) == (0x68, 0x3B, 14)
        self.log.append(("rb", addr, reg, length))
        return list(self.sample())

    def on_read(self, addr, reg):
        if reg == 0x75:
            return self.who
        return super().on_read(addr, reg)


class MuxBus:
    """One bus with several fake devices, dispatched by address."""

    def __init__(self, devices):
        self.devices = devices

    def _dev(self, addr):
        if addr not in self.devices:
            raise OSError(121, f"no ACK from 0x{addr:02x}")
        return self.devices[addr]

    def read_byte_data(self, a, r):
        return self._dev(a).read_byte_data(a, r)

    def write_byte_data(self, a, r, v):
        self._dev(a).write_byte_data(a, r, v)

    def read_i2c_block_data(self, a, r, n):
        return self._dev(a).read_i2c_block_data(a, r, n)

    def write_i2c_block_data(self, a, r, d):
        self._dev(a).write_i2c_block_data(a, r, d)
