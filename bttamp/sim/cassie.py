"""Cassie in MJX: a pure-JAX, brax-compatible environment.

=========================  ==========================================================
action (10,)               motor torques, N m, motor order of ``cassie_constants.MOTORS``
                           (joint torque = gear * action; MuJoCo clamps to ctrlrange)
obs (38,)                  noisy IMU quaternion (4), gyro (3), accelerometer (3),
                           14 encoder positions, 14 encoder velocities
``pipeline_state``         :class:`CassieSim`: MJX data, time, gait bookkeeping, health
=========================  ==========================================================

It follows brax's ``Env``/``State`` so brax wrappers (vmap, episodes, auto-reset, domain
randomisation through ``env.sys``) and ``brax.training`` run on it unchanged. Pushes are a
wrapper (:mod:`bttamp.sim.push`), never a flag here.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
from brax.envs.base import Env, State
from flax import struct
from mujoco import mjx

from bttamp.sim import cassie_constants as names
from bttamp.sim.cassie_measure import (
    CassieIndex,
    angular_momentum_about,
    com_state,
    contact_forces,
    foot_poses,
)
from bttamp.sim.cassie_model import CassieModelConfig, build_model

__all__ = [
    "CassieEnv",
    "CassieEnvConfig",
    "CassieSim",
    "GaitState",
    "Health",
    "Measurements",
    "SensorNoise",
    "advance_gait",
    "pelvis_yaw",
]


@dataclasses.dataclass(frozen=True)
class SensorNoise:
    """Sensor noise, added in code (MuJoCo's ``noise`` attribute is metadata only).

    Defaults are zero; ``bttamp.estimation`` configs set VN-100-like values.
    """

    gyro_std: float = 0.0  # rad/s, white noise per sample
    accel_std: float = 0.0  # m/s^2
    gyro_bias_std: float = 0.0  # rad/s, constant bias drawn at reset
    accel_bias_std: float = 0.0  # m/s^2
    encoder_std: float = 0.0  # rad
    encoder_vel_std: float = 0.0  # rad/s


@dataclasses.dataclass(frozen=True)
class CassieEnvConfig:
    """Environment settings (physics edits live in ``model``)."""

    model: CassieModelConfig = CassieModelConfig()
    control_dt: float = 0.0005  # s; the thesis controllers run at 2 kHz
    step_duration: float = 0.4  # s, nominal step time for the gait phase
    contact_force: float = 30.0  # N, normal force that counts as contact
    spring_contact: float = 0.01  # rad, shin+heel spring deflection that counts as contact
    min_step_time: float = 0.1  # s, a touch-down earlier than this does not switch stance
    min_pelvis_height: float = 0.55  # m, below it the robot has fallen
    max_tilt: float = 0.7  # rad, pelvis tilt from vertical beyond which it has fallen
    joint_limit_tolerance: float = 0.05  # rad past a joint range that flags a violation
    init_qpos_noise: float = 0.0  # rad, uniform noise on the home pose joints
    noise: SensorNoise = SensorNoise()

    def __post_init__(self):
        ratio = self.control_dt / self.model.timestep
        if ratio < 1 or abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(
                f"CassieEnvConfig.control_dt={self.control_dt} must be a positive integer "
                f"multiple of model.timestep={self.model.timestep}"
            )


@struct.dataclass
class GaitState:
    stance: jax.Array  # () int32, 0 left foot, 1 right foot
    phase: jax.Array  # () float32 in [0, 1), time in step / step_duration
    step_count: jax.Array  # () int32, touch-downs since reset
    step_start: jax.Array  # () float32, s, time of the last stance switch
    contact: jax.Array  # (2,) bool, from contact force
    spring_contact: jax.Array  # (2,) bool, from spring deflection as on hardware
    apex: jax.Array  # () bool, the CoM passed over the stance foot this control step
    rel_x: jax.Array  # () float32, m, CoM minus stance foot along the heading


@struct.dataclass
class Health:
    fallen: jax.Array  # () bool, pelvis too low or tilted
    nan: jax.Array  # () bool, state became non-finite (then frozen)
    joint_limit: jax.Array  # () bool, a joint went past its range
    frozen: jax.Array  # () bool, no longer stepped


@struct.dataclass
class CassieSim:
    data: mjx.Data
    time: jax.Array  # () float32, s
    gait: GaitState
    health: Health
    gyro_bias: jax.Array  # (3,) rad/s
    accel_bias: jax.Array  # (3,) m/s^2
    rng: jax.Array  # PRNG key for sensor noise


def advance_gait(
    gait: GaitState,
    contact: jax.Array,
    spring_contact: jax.Array,
    time: jax.Array,
    rel_x,
    config: CassieEnvConfig,
) -> GaitState:
    """One bookkeeping update from this step's contacts.

    The stance switches to the swing foot when it touches down (contact begins) at least
    ``min_step_time`` after the last switch; the phase is time since the switch over
    ``step_duration``; apex is the CoM crossing over the stance foot (``rel_x`` from - to +).

    Args:
      rel_x: ``stance -> CoM minus that foot along the heading``, m.
    """
    swing = 1 - gait.stance
    touchdown = (
        contact[swing] & ~gait.contact[swing] & (time - gait.step_start >= config.min_step_time)
    )
    stance = jnp.where(touchdown, swing, gait.stance).astype(jnp.int32)
    step_start = jnp.where(touchdown, time, gait.step_start)
    x = rel_x(stance)
    phase = jnp.clip((time - step_start) / config.step_duration, 0.0, 1.0 - 1e-6)
    return GaitState(
        stance=stance,
        phase=phase.astype(jnp.float32),
        step_count=gait.step_count + touchdown.astype(jnp.int32),
        step_start=step_start,
        contact=contact,
        spring_contact=spring_contact,
        apex=~touchdown & (gait.rel_x < 0) & (x >= 0),
        rel_x=x,
    )


def pelvis_yaw(quat: jax.Array) -> jax.Array:
    """Heading (yaw) of a (w, x, y, z) quaternion, rad."""
    w, x, y, z = quat
    return jnp.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _finite(data: mjx.Data) -> jax.Array:
    return jnp.all(jnp.isfinite(data.qpos)) & jnp.all(jnp.isfinite(data.qvel))


# mjx.Data fields that carry state from one physics step to the next.
_STATE = ("qpos", "qvel", "act", "qacc_warmstart", "time", "mocap_pos", "mocap_quat", "history")


class CassieEnv(Env):
    """Menagerie Cassie with MJX physics; see the module docstring for the interface."""

    def __init__(self, config: CassieEnvConfig | None = None):
        config = CassieEnvConfig() if config is None else config
        self.config = config
        self.mj_model = build_model(config.model)
        self.sys = mjx.put_model(self.mj_model)
        self.index = CassieIndex.build(self.mj_model)
        self.substeps = int(round(config.control_dt / config.model.timestep))
        home = mujoco.MjData(self.mj_model)
        mujoco.mj_resetDataKeyframe(self.mj_model, home, self.mj_model.key(names.HOME_KEY).id)
        mujoco.mj_forward(self.mj_model, home)
        self._home = home

    @property
    def observation_size(self) -> int:
        return 10 + 2 * len(names.ENCODER_JOINTS)

    @property
    def action_size(self) -> int:
        return self.mj_model.nu

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def dt(self) -> float:
        return self.config.control_dt

    def reset(self, rng: jax.Array) -> State:
        """Home keyframe (both feet on the ground), optional joint noise, sensor biases."""
        k_q, k_gb, k_ab, k_sim = jax.random.split(rng, 4)
        data = mjx.put_data(self.mj_model, self._home)
        noise = self.config.init_qpos_noise * jax.random.uniform(
            k_q, (self.mj_model.nq - 7,), minval=-1.0, maxval=1.0
        )
        data = data.replace(qpos=data.qpos.at[7:].add(noise))
        data = mjx.forward(self.sys, data)
        cfg = self.config.noise
        sim = CassieSim(
            data=data,
            time=jnp.zeros((), jnp.float32),
            gait=self._initial_gait(data),
            health=Health(*(jnp.zeros((), bool) for _ in range(4))),
            gyro_bias=cfg.gyro_bias_std * jax.random.normal(k_gb, (3,)),
            accel_bias=cfg.accel_bias_std * jax.random.normal(k_ab, (3,)),
            rng=k_sim,
        )
        sim = sim.replace(health=self._health(sim, _finite(data)))
        obs, sim = self._observe(sim)
        zero = jnp.zeros(())
        return State(sim, obs, zero, zero, metrics={}, info={})

    def step(self, state: State, action: jax.Array) -> State:
        """Holds ``action`` for ``substeps`` physics steps; a diverged env is frozen."""
        sim: CassieSim = state.pipeline_state
        data = sim.data.replace(ctrl=action)

        def physics(d, _):
            return mjx.step(self.sys, d), None

        data, _ = jax.lax.scan(physics, data, None, length=self.substeps)
        finite = _finite(data)
        frozen = sim.health.frozen | ~finite
        # Freeze the integration state only: derived fields are recomputed from it next step.
        keep = lambda new, old: jnp.where(frozen, old, new)
        data = data.replace(**{f: keep(getattr(data, f), getattr(sim.data, f)) for f in _STATE})
        time = jnp.where(frozen, sim.time, sim.time + self.config.control_dt)
        stepped = sim.replace(data=data, time=time)
        stepped = stepped.replace(gait=self._update_gait(stepped, sim.gait))
        stepped = stepped.replace(health=self._health(stepped, finite))
        obs, stepped = self._observe(stepped)
        done = (stepped.health.fallen | stepped.health.frozen).astype(jnp.float32)
        return state.replace(pipeline_state=stepped, obs=obs, done=done)

    # ----- bookkeeping -----

    def _contacts(self, data: mjx.Data) -> tuple[jax.Array, jax.Array]:
        force = contact_forces(self.sys, data, self.index)
        deflection = jnp.abs(data.qpos[self.index.shin_qpos]) + jnp.abs(
            data.qpos[self.index.heel_qpos]
        )
        return force > self.config.contact_force, deflection > self.config.spring_contact

    def _rel_x(self, data: mjx.Data, stance: jax.Array) -> jax.Array:
        com = data.subtree_com[self.index.pelvis]
        feet, _ = foot_poses(data, self.index)
        yaw = pelvis_yaw(data.qpos[3:7])
        delta = com[:2] - feet[stance, :2]
        return jnp.cos(yaw) * delta[0] + jnp.sin(yaw) * delta[1]

    def _initial_gait(self, data: mjx.Data) -> GaitState:
        contact, spring = self._contacts(data)
        stance = jnp.zeros((), jnp.int32)
        return GaitState(
            stance=stance,
            phase=jnp.zeros((), jnp.float32),
            step_count=jnp.zeros((), jnp.int32),
            step_start=jnp.zeros((), jnp.float32),
            contact=contact,
            spring_contact=spring,
            apex=jnp.zeros((), bool),
            rel_x=self._rel_x(data, stance),
        )

    def _update_gait(self, sim: CassieSim, gait: GaitState) -> GaitState:
        contact, spring = self._contacts(sim.data)
        rel_x = lambda stance: self._rel_x(sim.data, stance)
        return advance_gait(gait, contact, spring, sim.time, rel_x, self.config)

    def _health(self, sim: CassieSim, finite: jax.Array) -> Health:
        """Sticky flags; ``finite`` is whether the step just taken stayed finite."""
        cfg, data = self.config, sim.data
        up = data.xmat[self.index.pelvis].reshape(3, 3)[2, 2]
        fallen = (data.qpos[2] < cfg.min_pelvis_height) | (up < jnp.cos(cfg.max_tilt))
        q = data.qpos[self.index.limited_qpos]
        lo, hi = self.index.limited_range[:, 0], self.index.limited_range[:, 1]
        tol = cfg.joint_limit_tolerance
        violation = jnp.any((q < lo - tol) | (q > hi + tol))
        nan = ~finite
        return Health(
            fallen=sim.health.fallen | fallen,
            nan=sim.health.nan | nan,
            joint_limit=sim.health.joint_limit | violation,
            frozen=sim.health.frozen | nan,
        )

    def _observe(self, sim: CassieSim) -> tuple[jax.Array, CassieSim]:
        cfg, idx, data = self.config.noise, self.index, sim.data
        rng, k1, k2, k3, k4 = jax.random.split(sim.rng, 5)
        quat = data.sensordata[idx.quat_adr : idx.quat_adr + 4]
        gyro = data.sensordata[idx.gyro_adr : idx.gyro_adr + 3]
        accel = data.sensordata[idx.accel_adr : idx.accel_adr + 3]
        gyro = gyro + sim.gyro_bias + cfg.gyro_std * jax.random.normal(k1, (3,))
        accel = accel + sim.accel_bias + cfg.accel_std * jax.random.normal(k2, (3,))
        n = idx.encoder_qpos.shape[0]
        enc = data.qpos[idx.encoder_qpos] + cfg.encoder_std * jax.random.normal(k3, (n,))
        dof = self.mj_model.jnt_dofadr[[self.mj_model.joint(j).id for j in names.ENCODER_JOINTS]]
        enc_vel = data.qvel[dof] + cfg.encoder_vel_std * jax.random.normal(k4, (n,))
        obs = jnp.concatenate([quat, gyro, accel, enc, enc_vel])
        return obs, sim.replace(rng=rng)

    # ----- convenience for controllers and experiments -----

    def com(self, sim: CassieSim) -> tuple[jax.Array, jax.Array]:
        """Ground-truth CoM position and velocity, world frame."""
        return com_state(self.sys, sim.data, self.index)

    def measurements(self, sim: CassieSim) -> Measurements:
        """Every ground-truth quantity the planners and experiments read."""
        data, idx = sim.data, self.index
        com, vcom = com_state(self.sys, data, idx)
        feet_pos, feet_rot = foot_poses(data, idx)
        stance_foot = feet_pos[sim.gait.stance]
        return Measurements(
            com=com,
            com_vel=vcom,
            com_rel_stance=com - stance_foot,
            angular_momentum=angular_momentum_about(self.sys, data, stance_foot),
            feet_pos=feet_pos,
            feet_rot=feet_rot,
            contact_force=contact_forces(self.sys, data, idx),
            contact=sim.gait.contact,
            spring_contact=sim.gait.spring_contact,
            apex=sim.gait.apex,
            motor_torque=data.ctrl,
            motor_limit=jnp.asarray(idx.ctrl_range[:, 1]),
        )


class Measurements(NamedTuple):
    """Ground truth of one robot (vmap adds a leading batch axis)."""

    com: jax.Array  # (3,) m, world
    com_vel: jax.Array  # (3,) m/s, world
    com_rel_stance: jax.Array  # (3,) m, CoM minus stance foot, world axes
    angular_momentum: jax.Array  # (3,) kg m^2/s about the stance foot (ALIP, eq. 4.1)
    feet_pos: jax.Array  # (2, 3) m
    feet_rot: jax.Array  # (2, 3, 3)
    contact_force: jax.Array  # (2,) N, normal
    contact: jax.Array  # (2,) bool, from force
    spring_contact: jax.Array  # (2,) bool, from spring deflection
    apex: jax.Array  # () bool, keyframe instant this step
    motor_torque: jax.Array  # (10,) N m, commanded (clamped by MuJoCo to the limit)
    motor_limit: jax.Array  # (10,) N m
