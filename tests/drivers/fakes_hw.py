"""Fakes for the hardware drivers: an smbus2-like bus that records traffic, and a manual clock."""

from __future__ import annotations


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
