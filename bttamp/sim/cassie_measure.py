"""Batched measurements of a simulated Cassie: CoM, momentum, feet, contact, IMU.

All functions are pure JAX over one ``mjx.Data`` (vmap for batches) and close over
static index arrays from :class:`CassieIndex`, built once on the host by name.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx
from mujoco.mjx._src import support as mjx_support

from bttamp.sim import cassie_constants as names
from bttamp.sim.cassie_model import foot_geom_ids

__all__ = ["CassieIndex", "com_state", "angular_momentum_about", "foot_poses", "contact_forces"]


@dataclasses.dataclass(frozen=True)
class CassieIndex:
    """Static ids and addresses, looked up by name (never hard-coded)."""

    pelvis: int
    feet: tuple[int, int]  # body ids (left, right)
    foot_geoms: tuple[tuple[int, ...], tuple[int, ...]]
    shin_qpos: np.ndarray  # (2,) qpos addresses of the shin springs
    heel_qpos: np.ndarray  # (2,) qpos addresses of the heel springs
    encoder_qpos: np.ndarray  # (14,) qpos addresses of the encoder joints
    gyro_adr: int
    accel_adr: int
    quat_adr: int
    limited_qpos: np.ndarray  # (n,) qpos addresses of limited hinge joints
    limited_range: np.ndarray  # (n, 2) their ranges, rad
    total_mass: float
    ctrl_range: np.ndarray  # (nu, 2) motor torque limits, N m
    gear: np.ndarray  # (nu,)

    @classmethod
    def build(cls, model: mujoco.MjModel) -> CassieIndex:
        left, right = foot_geom_ids(model)

        def qadr(joint):
            return model.jnt_qposadr[model.joint(joint).id]

        def sadr(sensor):
            return model.sensor_adr[model.sensor(sensor).id]

        hinge_limited = np.flatnonzero(
            (model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE) & (model.jnt_limited > 0)
        )
        return cls(
            pelvis=model.body(names.PELVIS_BODY).id,
            feet=tuple(model.body(b).id for b in names.FOOT_BODIES),
            foot_geoms=(tuple(left), tuple(right)),
            shin_qpos=np.array([qadr(j) for j in names.SHIN_SPRINGS]),
            heel_qpos=np.array([qadr(j) for j in names.HEEL_SPRINGS]),
            encoder_qpos=np.array([qadr(j) for j in names.ENCODER_JOINTS]),
            gyro_adr=sadr(names.GYRO_SENSOR),
            accel_adr=sadr(names.ACCEL_SENSOR),
            quat_adr=sadr(names.ORIENTATION_SENSOR),
            limited_qpos=model.jnt_qposadr[hinge_limited],
            limited_range=model.jnt_range[hinge_limited],
            total_mass=float(model.body_subtreemass[model.body(names.PELVIS_BODY).id]),
            ctrl_range=model.actuator_ctrlrange.copy(),
            gear=model.actuator_gear[:, 0].copy(),
        )


def _body_linvel(data: mjx.Data, model: mjx.Model) -> tuple[jax.Array, jax.Array]:
    """World-frame angular and CoM linear velocity of every body, (nbody, 3) each.

    ``cvel`` is the spatial velocity (angular, linear) at the subtree CoM of each body's root.
    """
    ang, lin = data.cvel[:, :3], data.cvel[:, 3:]
    offset = data.xipos - data.subtree_com[model.body_rootid]
    return ang, lin + jnp.cross(ang, offset)


def com_state(model: mjx.Model, data: mjx.Data, idx: CassieIndex) -> tuple[jax.Array, jax.Array]:
    """Whole-robot CoM position and velocity in the world frame, (3,) each, m and m/s."""
    mass = model.body_mass
    _, vel = _body_linvel(data, model)
    com = data.subtree_com[idx.pelvis]
    vcom = jnp.sum(mass[:, None] * vel, axis=0) / idx.total_mass
    return com, vcom


def angular_momentum_about(model: mjx.Model, data: mjx.Data, point: jax.Array) -> jax.Array:
    """Total angular momentum about a world point (e.g. the stance contact), (3,), kg m^2/s.

    L_p = sum_i R_i I_i R_i^T w_i + m_i (c_i - p) x v_i: the quantity ALIP propagates (eq. 4.1).
    """
    ang, vel = _body_linvel(data, model)
    rot = data.ximat.reshape(-1, 3, 3)
    inertia_world = jnp.einsum("bij,bj,bkj->bik", rot, model.body_inertia, rot)
    spin = jnp.einsum("bij,bj->bi", inertia_world, ang)
    orbital = model.body_mass[:, None] * jnp.cross(data.xipos - point, vel)
    return jnp.sum(spin + orbital, axis=0)


def foot_poses(data: mjx.Data, idx: CassieIndex) -> tuple[jax.Array, jax.Array]:
    """Foot body positions (2, 3), m, and rotation matrices (2, 3, 3), world frame."""
    feet = jnp.array(idx.feet)
    return data.xpos[feet], data.xmat[feet].reshape(2, 3, 3)


def contact_forces(model: mjx.Model, data: mjx.Data, idx: CassieIndex) -> jax.Array:
    """Normal contact force on each foot, (2,), N (sum over that foot's contacts)."""
    geom = data._impl.contact.geom  # (ncon, 2), fixed by MJX's collision groups
    normals = jnp.stack(
        [mjx_support.contact_force(model, data, i)[0] for i in range(geom.shape[0])]
    )
    on_foot = [jnp.isin(geom, jnp.array(ids)).any(-1) for ids in idx.foot_geoms]
    return jnp.stack([jnp.sum(jnp.where(mask, normals, 0.0)) for mask in on_foot])
