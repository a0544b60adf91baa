"""The wall clock for real hardware (the :class:`~quadnav.drivers.base.Clock` Protocol)."""

from __future__ import annotations

import time

from quadnav.errors import InvalidInput

__all__ = ["WallClock"]


class WallClock:
    """Monotonic wall time: ``now()`` is :func:`time.monotonic` [s], ``sleep(dt)`` really waits.

    The simulator's clock steps physics in ``sleep``; on the robot time simply passes.
    """

    def now(self) -> float:
        """Seconds on the monotonic clock (arbitrary origin, never jumps back)."""
        return time.monotonic()

    def sleep(self, dt: float) -> None:
        """Block for ``dt`` seconds (``dt <= 0`` returns at once)."""
        dt = float(dt)
        if dt != dt:  # NaN
            raise InvalidInput("sleep duration is NaN")
        if dt > 0:
            time.sleep(dt)
