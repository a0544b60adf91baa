"""Open every device of the real robot at once (the counterpart of the simulator's backend).

:func:`open_hardware` wires the drivers the way the paper's robot is built: one I2C bus
(``/dev/i2c-1``) carrying the PCA9685 servo board, the VL53L0X and the MPU-6050; the OAK-D on
USB; the MG90S pan servo on a PCA9685 channel, carrying the camera and the ToF sensor. It
returns a :class:`HardwareDevices` bundle whose members implement the
:mod:`quadnav.drivers.base` Protocols; the gait/walker and the Navigator are composed on top by
the caller.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from quadnav.drivers.clock import WallClock
from quadnav.drivers.i2c import I2CBus, open_bus
from quadnav.drivers.imu import Mpu6050Imu
from quadnav.drivers.oakd import OakDCamera
from quadnav.drivers.pca9685 import Pca9685, Pca9685PanServo, Pca9685Servos
from quadnav.drivers.servo_calibration import ServoCalibration, load_servo_calibration
from quadnav.drivers.vl53l0x import Vl53l0x
from quadnav.errors import DeviceError, InvalidInput
from quadnav.geometry.transforms import CameraMount

__all__ = ["HardwareDevices", "open_hardware"]


@dataclass
class HardwareDevices:
    """The real robot's devices (see :func:`open_hardware`)."""

    clock: WallClock
    pwm: Pca9685
    legs: Pca9685Servos
    pan: Pca9685PanServo
    tof: Vl53l0x
    imu: Mpu6050Imu
    camera: OakDCamera | None

    def close(self) -> None:
        """Let the servos go limp and release the camera."""
        try:
            self.pwm.all_off()
        except DeviceError:
            pass
        if self.camera is not None:
            self.camera.close()


def open_hardware(*, bus: I2CBus | int | str = 1, servo_calibration: ServoCalibration | str | Path | None = None,
                  mount: CameraMount | None = None, pca9685_address: int = 0x40, vl53l0x_address: int = 0x29,
                  imu_address: int = 0x68, oscillator_hz: float = 25e6, calibrate_imu: bool = True,
                  with_camera: bool = True) -> HardwareDevices:
    """Open the I2C devices and the camera.

    Parameters
    ----------
    bus : I2CBus or int or str
        An smbus2-like bus object, or the bus number/device path to open with smbus2.
    servo_calibration : ServoCalibration or path, optional
        Leg and pan servo calibration (default :meth:`ServoCalibration.default`, which every
        real robot should replace with measured offsets).
    mount : CameraMount, optional
        Camera placement on the pan servo.
    pca9685_address, vl53l0x_address, imu_address : int
        7-bit I2C addresses.
    oscillator_hz : float
        Measured PCA9685 oscillator frequency.
    calibrate_imu : bool
        Measure the gyro bias now (the robot must be still).
    with_camera : bool
        Open the OAK-D (False for servo calibration sessions without the camera).

    Raises
    ------
    DeviceError
        Naming the first device that could not be opened; the ones already open are released.
    """
    if isinstance(servo_calibration, (str, Path)):
        cal = load_servo_calibration(servo_calibration)
    else:
        cal = servo_calibration if servo_calibration is not None else ServoCalibration.default()
    if cal.pan is None:
        raise InvalidInput("the servo calibration has no [pan] servo; the camera pan servo needs one")
    i2c = open_bus(bus) if isinstance(bus, (int, str)) else bus
    clock = WallClock()
    pwm = None
    camera = None
    try:
        pwm = Pca9685(i2c, pca9685_address, oscillator_hz=oscillator_hz)
        legs = Pca9685Servos(pwm, cal)
        pan = Pca9685PanServo(pwm, cal.pan, clock)
        tof = Vl53l0x(i2c, vl53l0x_address, clock=clock)
        imu = Mpu6050Imu(i2c, imu_address, clock=clock)
        if calibrate_imu:
            imu.calibrate()
        if with_camera:
            camera = OakDCamera(pan=pan, mount=mount, clock=clock)
    except BaseException:
        if pwm is not None:
            try:
                pwm.all_off()
            except DeviceError:
                pass
        if camera is not None:
            camera.close()
        raise
    return HardwareDevices(clock=clock, pwm=pwm, legs=legs, pan=pan, tof=tof, imu=imu, camera=camera)
