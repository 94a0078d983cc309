"""Pure-JAX forward and differential inverse kinematics of a serial chain, for batched rollouts.

``chain_from_model(model, site)`` reads the kinematic chain of ``site`` from a compiled
``MjModel`` (body offsets, hinge axes and anchors), so the JAX kinematics and MuJoCo's agree by
construction of the data and are checked against each other in the tests. Everything else is a
pure function of (chain, q, ...) that ``jax.jit``/``jax.vmap`` accept.

MuJoCo's convention per body i: T_i = T_parent (p_i, R_i) and, for a hinge at anchor a_i with
axis u_i (body frame), the joint rotates the body about the line a_i + s u_i:
T_i <- T_i Trans(a_i) Rot(u_i, q_j) Trans(-a_i). The fixed factors are folded on the host in
float64 (``Chain.fixed``), so a forward pass is nq Rodrigues rotations and 2 nq small products.

Differential IK (damped least squares, Nakamura & Hanafusa 1986; Buss 2004):
    dq = J^T (J J^T + mu^2 I)^-1 e,   e = (p_d - p, log(R_d R^T)),
clipped to the joint limits after each step.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

__all__ = ["Chain", "cartesian_rollout", "chain_from_model", "fk", "ik", "jacobian", "pose_err"]


class Chain(NamedTuple):
    """A serial chain from the world to a site with nq hinge joints, fixed parts folded.

    FK = F_0 Rot(u_0, q_0) F_1 Rot(u_1, q_1) ... Rot(u_{nq-1}, q_{nq-1}) F_nq, where F_j (4, 4)
    collects every fixed transform between joint j-1 and joint j (body offsets, and the joint
    anchors: each joint frame sits at its anchor), and F_nq ends at the site.

    Attributes:
      fixed: (nq + 1, 4, 4) folded fixed transforms, m.
      axis: (nq, 3) hinge axes in their joint frames.
      lower, upper: (nq,) joint limits, rad.
    """

    fixed: jax.Array
    axis: jax.Array
    lower: jax.Array
    upper: jax.Array


def _T(pos, quat=(1.0, 0, 0, 0)):
    T = np.eye(4)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat, float))
    T[:3, :3], T[:3, 3] = R.reshape(3, 3), pos
    return T


def chain_from_model(model: mujoco.MjModel, site: str, dtype=jnp.float32) -> Chain:
    """The chain of ``site`` in ``model``, folded in float64; every joint on it must be a
    hinge with one dof (MuJoCo: the hinge rotates its body about the line through its anchor
    a along u, by q - qpos0).

    Raises:
      ValueError: a non-hinge joint or a body with several joints on the chain.
    """
    s = model.site(site)
    bodies = []
    b = int(s.bodyid[0])
    while b > 0:
        bodies.append(b)
        b = int(model.body_parentid[b])
    fixed, axes, lims, F = [], [], [], np.eye(4)
    for b in bodies[::-1]:
        F = F @ _T(model.body_pos[b], model.body_quat[b])
        nj = int(model.body_jntnum[b])
        if nj == 0:
            continue
        j = int(model.body_jntadr[b])
        if nj > 1 or model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            raise ValueError(
                f"body {model.body(b).name!r} on the chain of {site!r}: needs one hinge"
            )
        if model.qpos0[model.jnt_qposadr[j]] != 0:
            raise ValueError(f"joint {model.joint(j).name!r}: qpos0 != 0 is not supported")
        fixed.append(F @ _T(model.jnt_pos[j]))  # to the joint frame at the anchor
        axes.append(model.jnt_axis[j])
        lims.append(model.jnt_range[j])
        F = _T(-model.jnt_pos[j])  # back from the anchor to the body frame
    fixed.append(F @ _T(s.pos, s.quat))
    lims = np.array(lims)
    f = lambda x: jnp.asarray(np.asarray(x), dtype)  # noqa: E731
    return Chain(f(fixed), f(axes), f(lims[:, 0]), f(lims[:, 1]))


def axis_angle(u, th):
    """(3, 3) rotation by ``th`` rad about unit axis ``u`` (Rodrigues)."""
    K = jnp.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    return jnp.eye(3) + jnp.sin(th) * K + (1 - jnp.cos(th)) * K @ K


def _forward(chain: Chain, q):
    """World (R, p) of the site and per-joint world axes and anchors (nq, 3), (nq, 3)."""
    R, p = chain.fixed[0, :3, :3], chain.fixed[0, :3, 3]
    axes, anchors = [], []
    for j in range(chain.axis.shape[0]):
        axes.append(R @ chain.axis[j])
        anchors.append(p)
        R = R @ axis_angle(chain.axis[j], q[j])
        F = chain.fixed[j + 1]
        p = p + R @ F[:3, 3]
        R = R @ F[:3, :3]
    return R, p, jnp.stack(axes), jnp.stack(anchors)


def fk(chain: Chain, q) -> jax.Array:
    """(4, 4) world pose of the site at joints ``q`` (nq,) rad."""
    R, p, _, _ = _forward(chain, q)
    return jnp.eye(4, dtype=q.dtype).at[:3, :3].set(R).at[:3, 3].set(p)


def jacobian(chain: Chain, q) -> jax.Array:
    """(6, nq) geometric Jacobian [linear; angular] of the site, world frame:
    column j = (u_j x (p - a_j), u_j)."""
    _, p, u, a = _forward(chain, q)
    return jnp.concatenate([jnp.cross(u, p - a).T, u.T], axis=0)


def so3_log(R):
    """(3,) rotation vector of R (angle below pi - 1e-3; differential IK steps are small)."""
    c = jnp.clip(0.5 * (jnp.trace(R) - 1.0), -1.0, 1.0)
    th = jnp.arccos(c)
    w = 0.5 * jnp.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = jnp.sin(th)
    return w * jnp.where(s > 1e-6, th / jnp.where(s > 1e-6, s, 1.0), 1.0)


def pose_err(T_d, T) -> jax.Array:
    """(6,) error (p_d - p, log(R_d R^T)), world frame."""
    return jnp.concatenate([T_d[:3, 3] - T[:3, 3], so3_log(T_d[:3, :3] @ T[:3, :3].T)])


def dls_step(chain: Chain, q, T_d, damping=1e-2, max_step=0.2):
    """One damped least-squares step towards ``T_d``; returns (q, error (6,))."""
    R, p, u, a = _forward(chain, q)  # one pass for the error and the Jacobian
    e = jnp.concatenate([T_d[:3, 3] - p, so3_log(T_d[:3, :3] @ R.T)])
    J = jnp.concatenate([jnp.cross(u, p - a).T, u.T], axis=0)
    dq = J.T @ jnp.linalg.solve(J @ J.T + damping**2 * jnp.eye(6, dtype=q.dtype), e)
    dq = dq * jnp.minimum(1.0, max_step / (jnp.max(jnp.abs(dq)) + 1e-12))
    return jnp.clip(q + dq, chain.lower, chain.upper), e


def ik(chain: Chain, q0, T_d, iters: int = 50, damping=1e-2):
    """Differential IK from ``q0``: returns (q (nq,), position error m, rotation error rad).
    Vmap it over seeds and/or targets for batches."""
    q = jax.lax.fori_loop(0, iters, lambda _, q: dls_step(chain, q, T_d, damping)[0], q0)
    e = pose_err(T_d, fk(chain, q))
    return q, jnp.linalg.norm(e[:3]), jnp.linalg.norm(e[3:])


def cartesian_rollout(chain: Chain, q0, T_goal, steps: int, damping=1e-2):
    """A Cartesian move as a scan: the site's target slides linearly (position) and along the
    rotation geodesic towards ``T_goal`` over ``steps`` ticks, one DLS step per tick.

    Returns:
      (q (steps, nq) after each tick, site position (steps, 3) at the start of each tick).
    """
    T0 = fk(chain, q0)
    w = so3_log(T_goal[:3, :3] @ T0[:3, :3].T)
    th = jnp.linalg.norm(w)
    u = w / jnp.maximum(th, 1e-9)

    def tick(q, k):
        s = (k + 1.0) / steps
        R = axis_angle(u, s * th) @ T0[:3, :3]
        p = T0[:3, 3] + s * (T_goal[:3, 3] - T0[:3, 3])
        T = jnp.eye(4, dtype=q.dtype).at[:3, :3].set(R).at[:3, 3].set(p)
        q, e = dls_step(chain, q, T, damping)
        return q, (q, T[:3, 3] - e[:3])  # the site position before the step

    _, out = jax.lax.scan(tick, q0, jnp.arange(steps, dtype=q0.dtype))
    return out
