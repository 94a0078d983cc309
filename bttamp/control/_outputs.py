"""Virtual-constraint outputs of Table 3.1 and their Jacobians, ordered as eq. 3.8.

With leg ``st`` in stance and ``sw`` in swing (thesis Table 3.1 shows right stance),

    gamma_0(q) = [q_roll, q_2st, q_pitch, q_LLst, q_LRsw, q_2sw, q_LPsw, q_LLsw, q_FPsw]  (3.8)

| slot | output | definition | unit |
| --- | --- | --- | --- |
| 0 | torso roll | ZYX roll of the pelvis in the heading frame | rad |
| 1 | stance hip yaw | stance hip-yaw joint angle | rad |
| 2 | torso pitch | ZYX pitch of the pelvis in the heading frame (+: nose down) | rad |
| 3 | stance leg length | hip point to foot capsule centre distance | m |
| 4 | swing leg roll | atan2(r_y, -r_z) of the swing leg vector r (+: foot to the left) | rad |
| 5 | swing hip yaw | swing hip-yaw joint angle | rad |
| 6 | swing leg pitch | atan2(r_x, -r_z) of r in the heading frame (+: foot forward) | rad |
| 7 | swing leg length | abs(r) | m |
| 8 | swing foot pitch | elevation of the heel-to-toe axis (+: toe up) | rad |

The heading frame is the world frame yawed by the commanded heading psi (rad). The
Jacobians are d(gamma)/d(qvel), shape (9, nv), so that d(gamma)/dt = J qvel.
The 9 outputs pair with the 9 motors of :func:`controlled_dofs` in the same order; the
stance foot motor is left passive ("the assumed torque on the stance foot is zero").
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from bttamp.control._indices import CassieIndices
from bttamp.control._kinematics import CassieKinematics

OUTPUT_NAMES = (
    "torso_roll",
    "stance_hip_yaw",
    "torso_pitch",
    "stance_leg_length",
    "swing_leg_roll",
    "swing_hip_yaw",
    "swing_leg_pitch",
    "swing_leg_length",
    "swing_foot_pitch",
)


class Outputs(NamedTuple):
    """Virtual-constraint outputs (eq. 3.8 order) and their Jacobians."""

    y: jax.Array  # (9,) outputs, rad or m (see module table)
    jac: jax.Array  # (9, nv) d y / d qvel


def yaw_rotation(psi: jax.Array) -> jax.Array:
    """(3, 3) rotation about world z by ``psi`` rad."""
    c, s = jnp.cos(psi), jnp.sin(psi)
    z, o = jnp.zeros_like(psi), jnp.ones_like(psi)
    return jnp.array([[c, -s, z], [s, c, z], [z, z, o]])


def controlled_dofs(idx: CassieIndices, stance: jax.Array) -> jax.Array:
    """(9,) dofs of the motors paired with the outputs of eq. 3.8 for a stance leg (0/1).

    Stance hip roll, yaw, pitch, knee, then swing hip roll, yaw, pitch, knee, foot.
    """
    dof = jnp.asarray(idx.motor_dof)
    return jnp.concatenate([dof[stance, :4], dof[1 - stance, :5]])


def controlled_actuators(idx: CassieIndices, stance: jax.Array) -> jax.Array:
    """(9,) actuator ids in the order of :func:`controlled_dofs`."""
    act = jnp.asarray(idx.motor_act)
    return jnp.concatenate([act[stance, :4], act[1 - stance, :5]])


def _atan2_grad(a, b):
    """Gradient of atan2(a, b) with respect to (a, b)."""
    n = a * a + b * b
    return b / n, -a / n


def torso_roll_pitch(rot: jax.Array, psi: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """ZYX roll and pitch of a body in the heading frame, and d(roll, pitch)/d(omega_body).

    Args:
      rot: (3, 3) body orientation in the world.
      psi: heading, rad.

    Returns:
      roll, pitch (rad) and a (2, 3) matrix mapping the body-frame angular velocity
      (MuJoCo's free-joint qvel[3:6]) to their rates.
    """
    r = yaw_rotation(psi).T @ rot
    roll = jnp.arctan2(r[2, 1], r[2, 2])
    pitch = jnp.arcsin(jnp.clip(-r[2, 0], -1.0, 1.0))
    sr, cr, tp = jnp.sin(roll), jnp.cos(roll), jnp.tan(pitch)
    rates = jnp.array([[1.0, sr * tp, cr * tp], [0.0, cr, -sr]])
    return roll, pitch, rates


def leg_polar(r: jax.Array, jr: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(roll, pitch, length) of a leg vector and their Jacobians.

    Args:
      r: (3,) hip-to-foot vector in the heading frame, m.
      jr: (3, nv) its Jacobian.

    Returns:
      (3,) [roll, pitch, length] and (3, nv) Jacobian.
    """
    length = jnp.linalg.norm(r)
    ga, gb = _atan2_grad(r[1], -r[2])
    j_roll = ga * jr[1] - gb * jr[2]
    ga, gb = _atan2_grad(r[0], -r[2])
    j_pitch = ga * jr[0] - gb * jr[2]
    j_len = (r / length) @ jr
    y = jnp.array([jnp.arctan2(r[1], -r[2]), jnp.arctan2(r[0], -r[2]), length])
    return y, jnp.stack([j_roll, j_pitch, j_len])


def stance_leg_target(
    r_xy: jax.Array, v_xy: jax.Array, hip_height: float
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Stance leg-length target that holds the hip ``hip_height`` above the stance foot
    point, and its first and second time derivatives along the hip's motion.

    ``L = sqrt(h^2 + |r|^2)`` with ``r`` the horizontal hip-minus-foot vector; with the foot
    fixed and the hip moving at constant horizontal velocity ``v`` (the ALIP's near-constant
    CoM speed; its acceleration is left out): ``dL = r.v / L``, ``ddL = (|v|^2 - dL^2) / L``.
    Not in the thesis (its y_d of the stance leg length has no rate); used as the passivity
    law's feed-forward (``WalkingConfig.passivity_stance_leg_ff``).

    Args:
      r_xy: (2,) horizontal hip point minus stance foot point, m.
      v_xy: (2,) horizontal hip velocity (the foot is at rest), m/s.
      hip_height: h, m.

    Returns:
      L (m), dL/dt (m/s), d^2L/dt^2 (m/s^2), each ().
    """
    length = jnp.sqrt(hip_height**2 + r_xy @ r_xy)
    rate = (r_xy @ v_xy) / length
    acc = (v_xy @ v_xy - rate**2) / length
    return length, rate, acc


def foot_pitch(axis: jax.Array, jacr: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Elevation (rad, + toe up) of a heel-to-toe axis and its (nv,) Jacobian."""
    rho = jnp.sqrt(axis[0] ** 2 + axis[1] ** 2)
    pitch = jnp.arctan2(axis[2], rho)
    n = rho**2 + axis[2] ** 2
    grad = jnp.array([-axis[2] * axis[0] / rho, -axis[2] * axis[1] / rho, rho]) / n
    # d(axis)/dt = omega x axis  =>  d(pitch)/dt = omega . (axis x grad).
    return pitch, jnp.cross(axis, grad) @ jacr


def foot_pitch_torque(
    axis: jax.Array, jacr: jax.Array, qvel: jax.Array, dof: jax.Array, kp: float, kd: float
) -> jax.Array:
    """() joint torque (N m) at ``dof`` of a PD on a foot's pitch (target 0, flat):
    the ``dof`` entry of ``J^T f`` with ``f = -kp pitch - kd J qvel`` and ``J`` the pitch
    Jacobian of :func:`foot_pitch` (so that the torque's power is ``f`` times the pitch rate
    that ``dof`` alone produces). Not in the thesis (its stance ankle is free, eq. 4.15).

    Args:
      axis: (3,) heel-to-toe unit axis, world. jacr: (3, nv) foot rotational Jacobian.
      qvel: (nv,) velocities. dof: () int, the foot motor's dof. kp: N m/rad. kd: N m s/rad.
    """
    pitch, j_pitch = foot_pitch(axis, jacr)
    return j_pitch[dof] * (-kp * pitch - kd * (j_pitch @ qvel))


def virtual_outputs(
    idx: CassieIndices,
    kin: CassieKinematics,
    qpos: jax.Array,
    stance: jax.Array,
    psi: jax.Array,
) -> Outputs:
    """The nine outputs of Table 3.1 in the order of eq. 3.8, with their Jacobians.

    Args:
      idx: index tables.
      kin: this tick's kinematics.
      qpos: (nq,) joint positions.
      stance: int, 0 (left) or 1 (right) stance leg.
      psi: commanded heading, rad (defines the heading frame).
    """
    st, sw = stance, 1 - stance
    nv = idx.nv
    roll, pitch, rates = torso_roll_pitch(kin.pelvis_rot, psi)
    j_torso = jnp.zeros((2, nv)).at[:, 3:6].set(rates)
    qadr, dof = jnp.asarray(idx.motor_qpos), jnp.asarray(idx.motor_dof)
    eye = jnp.eye(nv)
    hr = yaw_rotation(psi).T

    def leg(l):
        r = hr @ (kin.foot_pos[l] - kin.hip_pos[l])
        return leg_polar(r, hr @ (kin.foot_jacp[l] - kin.hip_jacp[l]))

    y_st, j_st = leg(st)
    y_sw, j_sw = leg(sw)
    fp, j_fp = foot_pitch(kin.foot_axis[sw], kin.foot_jacr[sw])
    y = jnp.stack(
        [roll, qpos[qadr[st, 1]], pitch, y_st[2], y_sw[0], qpos[qadr[sw, 1]], y_sw[1], y_sw[2], fp]
    )
    jac = jnp.stack(
        [
            j_torso[0],
            eye[dof[st, 1]],
            j_torso[1],
            j_st[2],
            j_sw[0],
            eye[dof[sw, 1]],
            j_sw[1],
            j_sw[2],
            j_fp,
        ]
    )
    return Outputs(y=y, jac=jac)
