"""Kinematic quantities of Cassie read from ``mjx.Data`` once per control tick.

The controller works from a position-level ``mjx.Data`` (``xpos``, ``xmat``, ``cdof``,
``subtree_com`` filled by ``mjx.kinematics``/``mjx.com_pos``, as every ``mjx.step`` leaves
them). Jacobians use the static ancestor masks of :class:`CassieIndices` (equivalent to
``mjx.jac`` without its per-call tree scan).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from mujoco import mjx

from bttamp.control._indices import CassieIndices


class CassieKinematics(NamedTuple):
    """Per-tick kinematics, world frame, SI units; leg axis 0 = left, 1 = right."""

    foot_pos: jax.Array  # (2, 3) capsule centres, m
    foot_axis: jax.Array  # (2, 3) heel-to-toe unit axes
    foot_jacp: jax.Array  # (2, 3, nv) translational Jacobians of foot_pos
    foot_jacr: jax.Array  # (2, 3, nv) rotational Jacobians of the foot bodies
    hip_pos: jax.Array  # (2, 3) hip points (hip-pitch body origins), m
    hip_jacp: jax.Array  # (2, 3, nv)
    pelvis_rot: jax.Array  # (3, 3) pelvis orientation (columns: body axes in world)
    com: jax.Array  # (3,) centre of mass, m
    com_vel: jax.Array  # (3,) centre-of-mass velocity, m/s
    ang_mom_com: jax.Array  # (3,) centroidal angular momentum, kg m^2/s


def point_jacobian(
    idx: CassieIndices, d: mjx.Data, body: jax.Array, point: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """Translational and rotational Jacobians (3, nv) of a world point fixed to ``body``."""
    mask = jnp.asarray(idx.body_dof_mask)[body].astype(d.cdof.dtype)
    offset = point - d.subtree_com[idx.pelvis_body]
    jacp = d.cdof[:, 3:] + jnp.cross(d.cdof[:, :3], offset)
    return (jacp * mask[:, None]).T, (d.cdof[:, :3] * mask[:, None]).T


def centroidal_momentum(d: mjx.Data) -> tuple[jax.Array, jax.Array]:
    """Linear (3,) and angular (3,) momentum of the robot about its centre of mass.

    MuJoCo's ``cinert`` and ``cvel`` are expressed at the subtree CoM of the root (the
    pelvis, i.e. the robot CoM), so summing ``cinert_i * cvel_i`` gives the centroidal
    momentum [angular; linear] directly (MuJoCo ``mju_mulInertVec``).
    """
    ci, v = d._impl.cinert[1:], d.cvel[1:]  # skip the world body
    w, lin = v[:, :3], v[:, 3:]
    inertia = jnp.stack(
        [
            jnp.stack([ci[:, 0], ci[:, 3], ci[:, 4]], -1),
            jnp.stack([ci[:, 3], ci[:, 1], ci[:, 5]], -1),
            jnp.stack([ci[:, 4], ci[:, 5], ci[:, 2]], -1),
        ],
        -2,
    )
    mc, mass = ci[:, 6:9], ci[:, 9]
    ang = jnp.einsum("bij,bj->bi", inertia, w) + jnp.cross(mc, lin)
    linear = mass[:, None] * lin - jnp.cross(mc, w)
    return linear.sum(0), ang.sum(0)


def cassie_kinematics(idx: CassieIndices, d: mjx.Data) -> CassieKinematics:
    """Reads the per-tick kinematics from a position- and velocity-level ``mjx.Data``.

    Needs ``xpos``, ``xmat``, ``cdof``, ``cinert``, ``subtree_com`` and ``cvel``, which
    ``mjx.forward`` (and so every ``mjx.step``) computes.
    """
    feet = jnp.asarray(idx.foot_body)
    frot = d.xmat[feet]
    foot_pos = d.xpos[feet] + jnp.einsum("lij,lj->li", frot, jnp.asarray(idx.foot_point))
    foot_axis = jnp.einsum("lij,lj->li", frot, jnp.asarray(idx.foot_axis))
    hips = jnp.asarray(idx.hip_body)
    hip_pos = d.xpos[hips]
    fj = jax.vmap(lambda b, p: point_jacobian(idx, d, b, p))(feet, foot_pos)
    hj = jax.vmap(lambda b, p: point_jacobian(idx, d, b, p))(hips, hip_pos)
    linear, ang = centroidal_momentum(d)
    return CassieKinematics(
        foot_pos=foot_pos,
        foot_axis=foot_axis,
        foot_jacp=fj[0],
        foot_jacr=fj[1],
        hip_pos=hip_pos,
        hip_jacp=hj[0],
        pelvis_rot=d.xmat[idx.pelvis_body],
        com=d.subtree_com[idx.pelvis_body],
        com_vel=linear / idx.mass,
        ang_mom_com=ang,
    )
