"""Self-levelling from the IMU: a PI loop on body roll and pitch.

The gait plans a body attitude (level on flat ground, pitched on slopes and stairs). Servo
compliance, uneven footholds and slopes make the real attitude differ; the loop adds a roll and
pitch offset to the commanded body pose (applied through :func:`quadnav.gait.kinematics.body_ik`)
until the IMU attitude matches the plan. Anti-windup: the integrator stops growing while the
output is at its limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from quadnav.errors import InvalidInput

__all__ = ["Leveler"]


@dataclass
class Leveler:
    """PI self-levelling controller (stateful; one per walk).

    Parameters
    ----------
    kp : float
        Proportional gain [rad of offset per rad of error].
    ki : float
        Integral gain [1/s].

    The defaults make a slow integral loop (time constant 2 s): it removes static attitude
    errors (slopes, uneven footholds, servo sag) and leaves the rocking of a dynamic gait alone;
    in simulation, faster gains (kp 0.3, ki 3) fought the trot's natural roll through the servo
    latency and made it fall.
    limit_rad : float
        Largest roll/pitch offset the loop may command [rad].
    """

    kp: float = 0.0
    ki: float = 0.5
    limit_rad: float = math.radians(12.0)
    _integral: np.ndarray = field(default_factory=lambda: np.zeros(2), repr=False)
    offset: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "limit_rad"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise InvalidInput(f"Leveler.{name} must be >= 0, got {v}")

    def reset(self) -> None:
        self._integral[:] = 0.0
        self.offset[:] = 0.0

    def update(self, measured_rp: np.ndarray, desired_rp: np.ndarray, dt: float) -> np.ndarray:
        """One control tick: return the (roll, pitch) offset [rad] to add to the commanded body pose.

        Parameters
        ----------
        measured_rp : ndarray, shape (2,)
            IMU roll and pitch [rad].
        desired_rp : ndarray, shape (2,)
            Planned body roll and pitch [rad].
        dt : float
            Time since the last update [s].
        """
        m, d = np.asarray(measured_rp, float), np.asarray(desired_rp, float)
        if m.shape != (2,) or d.shape != (2,) or not (np.all(np.isfinite(m)) and np.all(np.isfinite(d))) \
                or not dt > 0:
            raise InvalidInput("Leveler.update needs finite (2,) attitudes and dt > 0")
        err = d - m
        trial = self._integral + self.ki * err * dt
        out = self.kp * err + trial
        # anti-windup: only integrate where the output is not saturated in the same direction
        free = np.abs(out) < self.limit_rad
        self._integral = np.where(free, trial, self._integral)
        self.offset = np.clip(self.kp * err + self._integral, -self.limit_rad, self.limit_rad)
        return self.offset.copy()
