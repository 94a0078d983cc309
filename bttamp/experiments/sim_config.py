"""The config section shared by every Cassie experiment: physics and environment settings."""

from __future__ import annotations

from typing import Literal

import pydantic

from bttamp.config import Section
from bttamp.sim.cassie import CassieEnvConfig, SensorNoise
from bttamp.sim.cassie_model import CassieModelConfig

__all__ = ["CassieSimSection"]


class CassieSimSection(Section):
    """MJX Cassie settings (see :class:`bttamp.sim.cassie_model.CassieModelConfig`)."""

    timestep: float = pydantic.Field(0.0005, gt=0)  # s
    iterations: int = pydantic.Field(4, ge=1)  # Newton iterations (1 diverges on Cassie)
    ls_iterations: int = pydantic.Field(8, ge=1)
    collision: Literal["full", "feet", "feet_pelvis"] = "feet_pelvis"
    control_dt: float = pydantic.Field(0.0005, gt=0)  # s
    gyro_std: float = 0.0  # rad/s
    accel_std: float = 0.0  # m/s^2
    encoder_std: float = 0.0  # rad
    init_qpos_noise: float = pydantic.Field(0.0, ge=0)  # rad, uniform on the home joints per seed

    def env_config(self) -> CassieEnvConfig:
        model = CassieModelConfig(
            timestep=self.timestep,
            iterations=self.iterations,
            ls_iterations=self.ls_iterations,
            collision=self.collision,
        )
        noise = SensorNoise(
            gyro_std=self.gyro_std, accel_std=self.accel_std, encoder_std=self.encoder_std
        )
        return CassieEnvConfig(
            model=model, control_dt=self.control_dt, noise=noise,
            init_qpos_noise=self.init_qpos_noise,
        )  # fmt: skip
