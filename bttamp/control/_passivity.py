"""Passivity-based torque law of thesis §4.3 (eq. 4.14-4.17) on the reduced model.

With the reduced single-stance dynamics of eq. 4.14 ``Mbar qdd_a + Gbar = Bbar u``
(:func:`bttamp.control.reduced_model`; here ``u`` are the 9 controlled joint torques, so
``Bbar = I``: eq. 4.15 with ``B~_1 = I`` and ``B~_2 = 0`` because no controlled motor
acts on an unactuated coordinate), the law

    u = Mbar qdd_r + Gbar - K_P e - (Cbar + K_D) de                          (4.17)

gives the error dynamics ``Mbar dde + (Cbar + K_D) de + K_P e = 0`` (eq. 4.16). ``Cbar``
may be any matrix with ``d/dt Mbar = Cbar + Cbar^T``; this module takes the symmetric
choice ``Cbar = 1/2 d/dt Mbar``, which makes ``V = 1/2 de^T Mbar de + 1/2 e^T K_P e``
decrease as ``dV/dt = -de^T K_D de`` (the passivity argument behind eq. 4.16).
``d/dt Mbar`` is the directional derivative of ``Mbar(q)`` along the current ``qdot``
(``jax.jvp`` through MJX kinematics, CoM and CRB inertia), not a difference across ticks.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx

from bttamp.control._indices import CassieIndices
from bttamp.control._kinematics import CassieKinematics, cassie_kinematics
from bttamp.control._reduced import ReducedModel, reduced_model


def qpos_rate_fn(model: mujoco.MjModel) -> Callable[[jax.Array, jax.Array], jax.Array]:
    """Returns ``f(qpos, qvel) -> d qpos/dt`` (nq,) for the joint types of ``model``.

    Free joints: world linear velocity and ``1/2 q (0, omega_body)``; ball joints
    ``1/2 q (0, omega_local)``; hinges and slides copy their velocity (MuJoCo's qvel
    conventions, as ``mj_integratePos`` uses them).
    """
    kinds = [int(t) for t in model.jnt_type]
    qadr, vadr = model.jnt_qposadr.tolist(), model.jnt_dofadr.tolist()

    def quat_rate(q, w):
        return 0.5 * jnp.array(
            [
                -q[1] * w[0] - q[2] * w[1] - q[3] * w[2],
                q[0] * w[0] + q[2] * w[2] - q[3] * w[1],
                q[0] * w[1] - q[1] * w[2] + q[3] * w[0],
                q[0] * w[2] + q[1] * w[1] - q[2] * w[0],
            ]
        )

    def rate(qpos, qvel):
        out = []
        for kind, qa, va in zip(kinds, qadr, vadr, strict=True):
            if kind == mujoco.mjtJoint.mjJNT_FREE:
                out += [qvel[va : va + 3], quat_rate(qpos[qa + 3 : qa + 7], qvel[va + 3 : va + 6])]
            elif kind == mujoco.mjtJoint.mjJNT_BALL:
                out.append(quat_rate(qpos[qa : qa + 4], qvel[va : va + 3]))
            else:
                out.append(qvel[va : va + 1])
        return jnp.concatenate(out)

    return rate


def position_data(mx: mjx.Model, d: mjx.Data, qpos: jax.Array) -> mjx.Data:
    """``d`` with the position-level quantities the reduced model reads recomputed at qpos.

    Runs ``mjx.kinematics``, ``mjx.com_pos`` and ``mjx.crb`` (xpos, xmat, xaxis, cdof,
    cinert, subtree_com, M); velocity-level fields are left as they are in ``d``.
    """
    d = d.replace(qpos=qpos)
    return mjx.crb(mx, mjx.com_pos(mx, mjx.kinematics(mx, d)))


def state_data(
    mx: mjx.Model, d: mjx.Data, qpos: jax.Array, qvel: jax.Array, time: jax.Array
) -> mjx.Data:
    """``d`` at (qpos, qvel, time) with every field the walking controllers read recomputed.

    :func:`position_data`, then ``mjx.com_vel``, ``mjx.passive`` and ``mjx.rne`` (cvel,
    qfrc_passive, qfrc_bias): the controller's view of a state stepped elsewhere, e.g. by C
    MuJoCo (a jitted controller on a C plant).
    """
    d = position_data(mx, d.replace(qvel=qvel, time=time), qpos)
    return mjx.rne(mx, mjx.passive(mx, mjx.com_vel(mx, d)))


def reduced_model_rate(
    idx: CassieIndices,
    mx: mjx.Model,
    d: mjx.Data,
    qpos_rate: jax.Array,
    stance: jax.Array,
    perm: jax.Array,
    body_mass: jax.Array,
    extra: Callable[[mjx.Data, CassieKinematics], jax.Array] | None = None,
) -> tuple[ReducedModel, jax.Array, jax.Array | None]:
    """The reduced model of eq. 4.15 at ``d`` and ``d/dt Mbar`` (9, 9) along ``qpos_rate``.

    Args:
      d: data with positions and velocities (``mjx.forward`` or a step filled it).
      qpos_rate: (nq,) d qpos/dt (:func:`qpos_rate_fn` of ``d.qvel``).
      stance, perm, body_mass: as for :func:`bttamp.control.reduced_model`.
      extra: optional position-level quantity ``f(data, kinematics)`` whose rate along
        ``qpos_rate`` is wanted too (one jvp through the kinematics for both).

    Returns:
      The reduced model (line-contact stance foot, free stance ankle), d Mbar/dt
      (kg m^2/s) and the rate of ``extra`` (None without it).
    """

    def model_at(qpos):
        dq = position_data(mx, d, qpos)
        kin = cassie_kinematics(idx, dq)
        red = reduced_model(idx, kin, dq, mjx.full_m(mx, dq), stance, perm, body_mass)
        return red, (None if extra is None else extra(dq, kin))

    (red, _), (tangent, extra_rate) = jax.jvp(model_at, (d.qpos,), (qpos_rate,))
    # The primal reads d's own bias forces; the tangent of gbar is not used (the bias
    # fields are not recomputed inside model_at), only that of mbar.
    return red, tangent.mbar, extra_rate


def measured_base_output_rates(
    out_jac: jax.Array, tmap: jax.Array, qvel: jax.Array, perm: jax.Array
) -> jax.Array:
    """(9,) output rates from the controlled joint rates with the measured pelvis twist.

    ``J_y v`` with ``v = T qdot_c`` (the stance map of
    :func:`bttamp.control.constraint_map`: springs rigid, loops closed) except that the
    floating-base part of ``v`` is the measured one (IMU), ``v[:6] = qvel[:6]``.

    Why: ``T`` holds the stance foot flat *and the stance ankle fixed*, so it infers the
    pelvis motion from the stance motors alone. The passive stance ankle of eq. 4.15 turns
    at about v_x / h while walking (1.7 rad/s at 1.5 m/s), which ``T qdot_c`` reads as a
    pelvis pitch rate of the same size; the swing outputs (leg roll, pitch, length, foot
    pitch, hip yaw: functions of the pelvis orientation and the swing joints only) then get
    a rate bias that grows with speed and brakes the swing through the D term (measured, C
    plant at 1.5 m/s: the swing leg pitch lagged 0.06-0.1 rad, touch-downs 8-12 cm short;
    with these rates 1-3 cm). With rigid springs the swing rows are exact.

    Args:
      out_jac: (9, nv) output Jacobian (:func:`bttamp.control.virtual_outputs`).
      tmap: (nv, 9) stance map. qvel: (nv,) measured velocities. perm: (nv,) dof partition.
    """
    v = (tmap @ qvel[perm[:9]]).at[:6].set(qvel[:6])
    return out_jac @ v


def passivity_torque(
    red: ReducedModel,
    mbar_rate: jax.Array,
    qdd_r: jax.Array,
    e: jax.Array,
    de: jax.Array,
    kp: jax.Array,
    kd: jax.Array,
) -> jax.Array:
    """Controlled joint torques of eq. 4.17 (Bbar = I), N m.

    Args:
      red: reduced model (Mbar (9, 9), Gbar (9,)) at this state.
      mbar_rate: (9, 9) d Mbar/dt; Cbar = mbar_rate / 2 (so Cbar + Cbar^T = d Mbar/dt).
      qdd_r: (9,) reference accelerations of the controlled joints, rad/s^2.
      e, de: (9,) joint errors q_a - q_r (rad) and their rates (rad/s).
      kp, kd: (9,) diagonal gains, N m/rad and N m s/rad.
    """
    cbar = 0.5 * mbar_rate
    return red.mbar @ qdd_r + red.gbar - kp * e - (cbar @ de + kd * de)  # eq. 4.17


def closed_loop_residual(
    red: ReducedModel,
    mbar_rate: jax.Array,
    qdd_a: jax.Array,
    qdd_r: jax.Array,
    e: jax.Array,
    de: jax.Array,
    kp: jax.Array,
    kd: jax.Array,
) -> jax.Array:
    """(9,) left side of eq. 4.16, ``Mbar dde + (Cbar + K_D) de + K_P e`` with dde = qdd_a - qdd_r.

    Zero when the plant's controlled accelerations ``qdd_a`` follow eq. 4.17 exactly.
    """
    return red.mbar @ (qdd_a - qdd_r) + 0.5 * mbar_rate @ de + kd * de + kp * e


__all__ = [
    "closed_loop_residual",
    "measured_base_output_rates",
    "passivity_torque",
    "position_data",
    "state_data",
    "qpos_rate_fn",
    "reduced_model_rate",
]
