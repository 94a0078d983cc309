"""Cassie leg forward kinematics from the encoders, with its covariance (h_p, h_R, J_c of eq. 4.27).

The chain is read from the compiled menagerie model (``load_spec("agility_cassie")``): the bodies
from the IMU site's body (pelvis) down to each foot, with their fixed offsets, joint axes and
reference angles. The four-bar and achilles closures are not needed for FK because the foot
position follows from the serial tree once the passive joints are measured: hip roll, yaw and
pitch, knee, shin (the knee spring), tarsus and the foot joint, 7 encoder angles per leg.
The contact point is a point of the foot's collision capsule axis: its heel end (default), its
middle, or its toe end (the end that is forward in the pelvis frame at the ``home`` keyframe).
Cassie's line foot pivots about the end that touched down first, so that end, not the middle,
is the point that stays put on the ground (heel-first in the held-stepping motion).
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from bttamp.estimation._lie import skew

if TYPE_CHECKING:  # mujoco is needed only to read a model, not to run the filter
    import mujoco

LEGS = ("left", "right")
LEG_JOINTS = ("hip-roll", "hip-yaw", "hip-pitch", "knee", "shin", "tarsus", "foot")


class LegChain(NamedTuple):
    """Serial chains of both legs, from the IMU frame to the contact point (arrays, float)."""

    pos: jax.Array  # (2, 7, 3) m, body offset in its parent, at the joint's reference angle
    rot: jax.Array  # (2, 7, 3, 3) body orientation in its parent at the reference angle
    axis: jax.Array  # (2, 7, 3) unit hinge axis in the body frame
    anchor: jax.Array  # (2, 7, 3) m, hinge position in the body frame
    ref: jax.Array  # (2, 7) rad, joint reference angle (qpos0): rotation is q - ref
    base_pos: jax.Array  # (3,) m, IMU site position in the pelvis
    base_rot: jax.Array  # (3, 3) IMU site orientation in the pelvis
    tip: jax.Array  # (2, 3) m, contact point in the foot body frame
    qpos_adr: np.ndarray  # (2, 7) int, qpos index of each encoder joint (host-side)


def _mat(quat):
    w, x, y, z = np.asarray(quat, float) / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


CONTACT_POINTS = ("toe", "center", "heel")


def cassie_leg_chain(model: mujoco.MjModel, site: str = "imu", contact: str = "heel") -> LegChain:
    """Extracts both legs' chains from a compiled Cassie model.

    Args:
      model: compiled menagerie Cassie (``load_spec("agility_cassie", ...).compile()``).
      site: name of the IMU site; its body must be the root of both legs.
      contact: contact point on the foot capsule axis, one of ``CONTACT_POINTS``.

    Raises:
      ValueError: a joint, body or the foot collision capsule is missing, or a leg does not
        hang from the IMU site's body.
    """
    import mujoco

    if contact not in CONTACT_POINTS:
        raise ValueError(
            f"cassie_leg_chain: contact must be one of {CONTACT_POINTS}, got {contact!r}"
        )
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
    if sid < 0:
        raise ValueError(f"cassie_leg_chain: no site {site!r} in the model")
    root = model.site_bodyid[sid]
    out = {k: [] for k in ("pos", "rot", "axis", "anchor", "ref", "tip", "adr")}
    for leg in LEGS:
        jids = []
        for name in LEG_JOINTS:
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{leg}-{name}")
            if jid < 0 or model.jnt_type[jid] != mujoco.mjtJoint.mjJNT_HINGE:
                raise ValueError(f"cassie_leg_chain: no hinge joint {leg}-{name!s} in the model")
            jids.append(jid)
        bodies = [model.jnt_bodyid[j] for j in jids]
        parents = [root] + bodies[:-1]
        for b, par in zip(bodies, parents, strict=True):
            if model.body_parentid[b] != par:
                raise ValueError(
                    f"cassie_leg_chain: body {model.body(b).name!r} is not a child of "
                    f"{model.body(par).name!r}; the {leg} leg chain is not serial from {site!r}"
                )
        foot = bodies[-1]
        caps = [
            g
            for g in range(model.ngeom)
            if model.geom_bodyid[g] == foot
            and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE
            and model.geom_contype[g] != 0
        ]
        if len(caps) != 1:
            raise ValueError(f"cassie_leg_chain: expected one collision capsule on {leg}-foot")
        out["pos"].append(model.body_pos[bodies])
        out["rot"].append(np.stack([_mat(model.body_quat[b]) for b in bodies]))
        out["axis"].append(model.jnt_axis[jids])
        out["anchor"].append(model.jnt_pos[jids])
        out["ref"].append(model.qpos0[model.jnt_qposadr[jids]])
        g = caps[0]
        half = _mat(model.geom_quat[g])[:, 2] * model.geom_size[g, 1]
        out["tip"].append(
            np.stack([model.geom_pos[g] + half, model.geom_pos[g], model.geom_pos[g] - half])
        )
        out["adr"].append(model.jnt_qposadr[jids])
    f = lambda k: jnp.asarray(np.stack(out[k]), jnp.float32)
    chain = LegChain(
        pos=f("pos"),
        rot=f("rot"),
        axis=f("axis"),
        anchor=f("anchor"),
        ref=f("ref"),
        base_pos=jnp.asarray(model.site_pos[sid], jnp.float32),
        base_rot=jnp.asarray(_mat(model.site_quat[sid]), jnp.float32),
        tip=f("tip")[:, 1],
        qpos_adr=np.stack(out["adr"]),
    )
    if contact == "center":
        return chain
    tips = []
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    data = mujoco.MjData(model)
    data.qpos[:] = model.key_qpos[key] if key >= 0 else model.qpos0
    mujoco.mj_kinematics(model, data)
    base = data.xmat[root].reshape(3, 3)
    for leg, name in enumerate(LEGS):  # order the two ends by x in the pelvis frame at home
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{name}-foot")
        ends = [
            base.T @ (data.xmat[b].reshape(3, 3) @ np.asarray(out["tip"][leg][i])) for i in (0, 2)
        ]
        toe_first = bool(ends[0][0] > ends[1][0])
        i = (0 if toe_first else 2) if contact == "toe" else (2 if toe_first else 0)
        tips.append(f("tip")[leg, i])
    return chain._replace(tip=jnp.stack(tips))


def _axis_angle(axis, angle):
    W = skew(axis)
    return jnp.eye(3, dtype=axis.dtype) + jnp.sin(angle) * W + (1 - jnp.cos(angle)) * (W @ W)


def leg_fk(chain: LegChain, leg: int, q):
    """Contact point and foot orientation of one leg in the IMU frame.

    Args:
      chain: from :func:`cassie_leg_chain`.
      leg: 0 left, 1 right (static).
      q: (7,) encoder angles, rad, in ``LEG_JOINTS`` order (MuJoCo qpos convention).

    Returns:
      (h_p (3,) m, h_R (3, 3)): contact point and foot frame, both in the IMU frame.
    """

    def body(c, x):
        # Body frame: parent * (offset, rot) * rotation about the hinge at its anchor.
        R, p = c
        pos, rot, axis, a, angle = x
        p = p + R @ pos
        R = R @ rot
        Rj = _axis_angle(axis, angle)
        return (R @ Rj, p + R @ (a - Rj @ a)), None

    xs = (chain.pos[leg], chain.rot[leg], chain.axis[leg], chain.anchor[leg], q - chain.ref[leg])
    c0 = (jnp.eye(3, dtype=q.dtype), jnp.zeros(3, q.dtype))
    (R, p), _ = jax.lax.scan(body, c0, xs)  # a scan keeps the compiled graph small
    p = p + R @ chain.tip[leg]
    Bt = chain.base_rot.T
    return Bt @ (p - chain.base_pos), Bt @ R


def _fk_aux(chain, leg, q):
    p, R = leg_fk(chain, leg, q)
    return p, (p, R)


def legs_kinematics(chain: LegChain, q, q_cov):
    """h_p, h_R and J_c Cov J_c^T of both legs (inputs of :class:`RiekfInputs`).

    Args:
      chain: from :func:`cassie_leg_chain`.
      q: (2, 7) encoder angles, rad.
      q_cov: (7, 7) encoder noise covariance, rad^2 (Cov(w^alpha) of eq. 4.27).

    Returns:
      foot_pos (2, 3) m, foot_rot (2, 3, 3), foot_cov (2, 3, 3) m^2, jac (2, 3, 7) m/rad.
    """
    pos, rot, jac = [], [], []
    for leg in range(2):
        fk = functools.partial(_fk_aux, chain, leg)
        J, (p, R) = jax.jacfwd(fk, has_aux=True)(q[leg])  # one FK trace gives h_p, h_R and J_c
        pos.append(p)
        rot.append(R)
        jac.append(J)
    J = jnp.stack(jac)
    cov = J @ q_cov @ jnp.swapaxes(J, -1, -2)
    return jnp.stack(pos), jnp.stack(rot), cov, J


def encoders_from_qpos(chain: LegChain, qpos) -> np.ndarray:
    """(..., nq) MuJoCo qpos -> (..., 2, 7) encoder angles (host-side helper)."""
    return np.asarray(qpos)[..., chain.qpos_adr]
