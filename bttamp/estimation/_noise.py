"""IMU and filter noise settings, with the VectorNav VN-100 figures as defaults (thesis §4.5.1)."""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

_DEG = math.pi / 180.0
_MG = 9.80665e-3  # m/s^2 per milli-g


@dataclasses.dataclass(frozen=True)
class Vn100:
    """Noise figures of the VectorNav VN-100 (datasheet; bias figures as the thesis quotes them).

    Attributes:
      rate_hz: IMU output rate, Hz (thesis §4.5.1: 800 Hz on Cassie).
      gyro_density: gyro white noise density, rad/s/sqrt(Hz) (0.0035 deg/s/sqrt(Hz)).
      accel_density: accelerometer white noise density, m/s^2/sqrt(Hz) (0.14 mg/sqrt(Hz)).
      gyro_bias: gyro in-run bias stability, rad/s (5 deg/hr, thesis §4.5.1).
      accel_bias: accelerometer in-run bias stability, m/s^2 (0.04 mg, thesis §4.5.1).
      bias_time: s; the Brownian bias model reaches the in-run stability after this long,
        which sets the bias random-walk densities below (the datasheet gives no walk figure).
    """

    rate_hz: float = 800.0
    gyro_density: float = 0.0035 * _DEG
    accel_density: float = 0.14 * _MG
    gyro_bias: float = 5.0 * _DEG / 3600.0
    accel_bias: float = 0.04 * _MG
    bias_time: float = 100.0

    @property
    def gyro_bias_walk(self) -> float:
        """Gyro bias random-walk density, rad/s^2/sqrt(Hz)."""
        return self.gyro_bias / math.sqrt(self.bias_time)

    @property
    def accel_bias_walk(self) -> float:
        """Accelerometer bias random-walk density, m/s^3/sqrt(Hz)."""
        return self.accel_bias / math.sqrt(self.bias_time)


class FilterNoise(NamedTuple):
    """Continuous-time noise densities the filters assume (Cov(w_t) of eq. 4.23), SI units.

    A pytree of floats: it can be closed over or passed through ``jit``/``vmap``.
    """

    gyro: float  # rad/s/sqrt(Hz)             w^omega
    accel: float  # m/s^2/sqrt(Hz)            w^a
    gyro_bias: float  # rad/s^2/sqrt(Hz)      w^{b omega}
    accel_bias: float  # m/s^3/sqrt(Hz)       w^{ba}
    contact: float  # m/s/sqrt(Hz)            w^v, contact-point (foot slip) velocity noise


def filter_noise(
    imu: Vn100 | None = None, contact: float = 0.05, imu_scale: float = 1.0, bias_scale: float = 1.0
) -> FilterNoise:
    """Filter densities from an IMU's figures.

    Args:
      imu: sensor figures; None for the VN-100 defaults.
      contact: contact-point velocity noise, m/s/sqrt(Hz) (Hartley et al. 2019 use 0.01-0.1).
      imu_scale: factor on the gyro/accel white-noise densities (>= 1 to cover unmodelled effects
        such as sample averaging during impacts).
      bias_scale: factor on the bias random-walk densities.

    Raises:
      ValueError: a non-positive density or factor.
    """
    imu = Vn100() if imu is None else imu
    for key, val in (("contact", contact), ("imu_scale", imu_scale), ("bias_scale", bias_scale)):
        if not val > 0:
            raise ValueError(f"filter_noise: {key} must be > 0, got {val}")
    return FilterNoise(
        gyro=imu.gyro_density * imu_scale,
        accel=imu.accel_density * imu_scale,
        gyro_bias=imu.gyro_bias_walk * bias_scale,
        accel_bias=imu.accel_bias_walk * bias_scale,
        contact=contact,
    )
