"""Telemetry and driver-overhead benchmarks.

* ``telemetry.cycle``: quadnav's :class:`~quadnav.runtime.telemetry.Telemetry` writing 500
  cycle records (timings dict, pose, plan status enum, numpy scalars) to a JSON-lines file,
  beside what a user would otherwise write: the stdlib ``logging`` module with a
  ``FileHandler`` and a JSON formatter (same records, numpy converted by the formatter).
* ``drivers.pca9685_command``: one 12-servo command through :class:`Pca9685Servos` (clip,
  pulse, 12-bit quantisation, block writes) on an in-memory bus, i.e. the Python overhead
  per 50 Hz control tick without the I2C transfer time; reported with the number of I2C
  transactions per command against one write per channel.
"""

from __future__ import annotations

import json
import logging
import tempfile
from pathlib import Path

import numpy as np

from quadnav.benchmarking import benchmark, report
from quadnav.drivers.pca9685 import Pca9685, Pca9685Servos
from quadnav.drivers.servo_calibration import ServoCalibration
from quadnav.runtime.telemetry import Telemetry
from quadnav.types import PlanStatus

_TMP = Path(tempfile.mkdtemp(prefix="quadnav-bench-tel-"))


def _figures(i: int) -> dict:
    return {"state": "walking", "plan_status": PlanStatus.SUCCESS,
            "timings_ms": {"vision": np.float64(12.3 + i % 7), "plan": np.float32(2.5), "walk": 812.0},
            "pose": [0.01 * i, 0.002 * i, np.float64(0.001 * i)], "walked_m": 0.4, "goal": [3.0, 1.0]}


@benchmark("telemetry.cycle.quadnav", group="telemetry.cycle", role="ours", repeats=10, quick_repeats=3,
           description="500 cycle records -> JSON lines, flushed per line", params={"records": 500})
def _tel_ours(quick: bool):
    tel = Telemetry(_TMP / "ours")
    figs = [_figures(i) for i in range(500)]

    def run():
        for i, f in enumerate(figs):
            tel.cycle(i, **f)
    return run


class _JsonFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        def conv(o):
            if isinstance(o, np.generic):
                return o.item()
            return str(o)
        return json.dumps({"t_wall": record.created, "type": "cycle", **record.args}, default=conv)


@benchmark("telemetry.cycle.logging_json", group="telemetry.cycle", role="reference", repeats=10,
           quick_repeats=3, description="the same records through logging.FileHandler + JSON formatter",
           params={"records": 500})
def _tel_logging(quick: bool):
    log = logging.getLogger("quadnav.bench.telemetry")
    log.propagate = False
    log.setLevel(logging.INFO)
    for h in list(log.handlers):
        log.removeHandler(h)
        h.close()
    handler = logging.FileHandler(_TMP / "logging.jsonl", mode="w")  # flushes after every record
    handler.setFormatter(_JsonFormatter())
    log.addHandler(handler)
    figs = [{"index": i, **_figures(i)} for i in range(500)]

    def run():
        for f in figs:
            log.info("cycle", f)
    return run


def _servos():
    class NullBus:
        n = 0

        def read_byte_data(self, a, r):
            return 0

        def write_byte_data(self, a, r, v):
            self.n += 1

        def read_i2c_block_data(self, a, r, n):
            return [0] * n

        def write_i2c_block_data(self, a, r, d):
            self.n += 1

    bus = NullBus()
    servos = Pca9685Servos(Pca9685(bus, sleep=lambda s: None), ServoCalibration.default())
    return servos, bus


@benchmark("drivers.pca9685_command", repeats=20, quick_repeats=3,
           description="one 12-servo command (clip, quantise, block writes), in-memory bus")
def _pca(quick: bool):
    servos, _ = _servos()
    angles = np.random.default_rng(0).uniform(-1, 1, (4, 3))
    return lambda: servos.command(angles)


@report("drivers.pca9685_transactions", description="I2C transactions per 12-servo command")
def _pca_report(quick: bool) -> dict:
    servos, bus = _servos()
    bus.n = 0
    servos.command(np.zeros((4, 3)))
    return {"quadnav_block_writes": bus.n, "one_write_per_channel": 12,
            "pwm_data_bytes": 48}
