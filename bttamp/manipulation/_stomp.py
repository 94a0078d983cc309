"""Batched STOMP in JAX: collision-free joint trajectories (thesis §5.5, "STOMP + MoveIt").

Kalakrishnan et al., "STOMP: Stochastic Trajectory Optimization for Motion Planning", ICRA
2011. The trajectory is N interior waypoints theta (N, nq) between fixed start and goal. With
A the second-difference matrix of the interior points, R = A^T A and M = R^-1 with columns
scaled to a maximum of 1 / N, each iteration

    eps_k ~ N(0, sigma^2 R^-1)                         K smooth noisy samples (vmapped)
    S_k,i = q(theta_i + eps_k,i)                      state cost per waypoint
    P_k,i = exp(-h (S_k,i - min_k S) / (max_k S - min_k S)), normalised over k
    theta <- theta + M sum_k P_k,i eps_k,i

The state cost is the obstacle cost: the arm as spheres (``arm_spheres``, read from the
model's collision geoms) against sphere and box obstacles and the table plane,
sum max(0, safety - signed distance)^2, plus a joint-limit penalty. The whole optimisation is
one ``lax.scan``; ``jax.vmap`` over start/goal pairs or PRNG keys batches problems.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from bttamp.manipulation._jax_kinematics import Chain, axis_angle

__all__ = [
    "ArmSpheres",
    "Obstacles",
    "StompConfig",
    "arm_spheres",
    "path_cost",
    "sphere_centres",
    "state_cost",
    "stomp",
    "stomp_batch",
]


class ArmSpheres(NamedTuple):
    """Spheres covering the chain's collision geoms.

    Attributes:
      centre: (S, 3) centres in the frame of joint ``frame`` (after its rotation), m.
      radius: (S,) m.
      frame: (S,) int joint index whose frame carries the sphere (-1: the fixed base).
    """

    centre: jax.Array
    radius: jax.Array
    frame: jax.Array

    def padded(self, capacity: int) -> ArmSpheres:
        """Padded to ``capacity`` spheres (far above the scene, radius 0: zero cost), so that
        problems of different sizes share one compiled ``stomp_batch``."""
        n = self.centre.shape[0]
        if n > capacity:
            raise ValueError(f"{n} arm spheres exceed the capacity {capacity}")
        pad = capacity - n
        far = jnp.tile(jnp.asarray([[0.0, 0.0, 1e3]], self.centre.dtype), (pad, 1))
        return ArmSpheres(jnp.concatenate([self.centre, far]),
                          jnp.concatenate([self.radius, jnp.zeros(pad, self.radius.dtype)]),
                          jnp.concatenate([jnp.asarray(self.frame), -jnp.ones(pad, jnp.int32)]))  # fmt: skip

    def extended(self, centre, radius, frame: int) -> ArmSpheres:
        """With more spheres (centres (k, 3) in the frame of joint ``frame``), e.g. a tool."""
        c = jnp.concatenate([self.centre, jnp.asarray(centre, self.centre.dtype)])
        r = jnp.concatenate([self.radius, jnp.asarray(radius, self.radius.dtype)])
        f = jnp.concatenate([jnp.asarray(self.frame), jnp.full(len(radius), frame, jnp.int32)])
        return ArmSpheres(c, r, f)


class Obstacles(NamedTuple):
    """World obstacles: spheres (centre (O, 3), radius (O,)), axis-aligned boxes (centre
    (B, 3), half-size (B, 3)) and a floor height (m) (use -inf for none)."""

    sphere_c: jax.Array
    sphere_r: jax.Array
    box_c: jax.Array
    box_h: jax.Array
    floor: float = 0.0

    def padded(self, spheres: int, boxes: int) -> Obstacles:
        """Padded with far-away, zero-size obstacles to fixed capacities (one compile)."""

        def pad(x, n, fill):
            x = jnp.asarray(x, jnp.float32)
            if x.shape[0] > n:
                raise ValueError(f"{x.shape[0]} obstacles exceed the capacity {n}")
            return jnp.concatenate([x, jnp.full((n - x.shape[0], *x.shape[1:]), fill, x.dtype)])

        return Obstacles(pad(self.sphere_c, spheres, -1e3), pad(self.sphere_r, spheres, 0.0),
                         pad(self.box_c, boxes, -1e3), pad(self.box_h, boxes, 0.0),
                         jnp.asarray(self.floor, jnp.float32))  # fmt: skip


class StompConfig(NamedTuple):
    """STOMP settings: waypoints, samples per iteration, iterations, noise std (rad),
    sensitivity h, safety distance (m), joint-limit weight."""

    n_points: int = 30
    n_samples: int = 10
    iters: int = 40
    noise: float = 0.3
    h: float = 10.0
    safety: float = 0.03
    limit_weight: float = 100.0


def _geom_points(model, g):
    """(centres (k, 3), radius) covering geom ``g`` in its body frame."""
    size, typ = model.geom_size[g], int(model.geom_type[g])
    G = mujoco.mjtGeom
    if typ == int(G.mjGEOM_SPHERE):
        return np.zeros((1, 3)), size[0]
    if typ in (int(G.mjGEOM_CAPSULE), int(G.mjGEOM_CYLINDER)):
        r, hl = size[0], size[1]
        k = max(2, int(np.ceil(2 * hl / r)) + 1)
        z = np.linspace(-hl, hl, k)
        local = np.stack([np.zeros(k), np.zeros(k), z], 1)
        rad = r if typ == int(G.mjGEOM_CAPSULE) else np.hypot(r, hl / (k - 1))
    elif typ == int(G.mjGEOM_BOX):
        i = int(np.argmax(size))
        others = np.delete(size, i)
        rad = float(np.linalg.norm(others))
        k = max(2, int(np.ceil(2 * size[i] / rad)) + 1)
        local = np.zeros((k, 3))
        local[:, i] = np.linspace(-size[i], size[i], k)
        rad = np.hypot(rad, size[i] / (k - 1))
    else:
        raise ValueError(f"geom {model.geom(g).name!r}: type {typ} has no sphere cover")
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, model.geom_quat[g])
    return local @ R.reshape(3, 3).T + model.geom_pos[g], float(rad)


def arm_spheres(model: mujoco.MjModel, site: str, dtype=jnp.float32) -> ArmSpheres:
    """Spheres on every colliding geom of the bodies on ``site``'s chain (as ``Chain``)."""
    from bttamp.manipulation._jax_kinematics import _T

    b = int(model.site(site).bodyid[0])
    bodies = []
    while b > 0:
        bodies.append(b)
        b = int(model.body_parentid[b])
    F, frame, cs, rs, fs = np.eye(4), -1, [], [], []
    for b in bodies[::-1]:
        F = F @ _T(model.body_pos[b], model.body_quat[b])
        if model.body_jntnum[b]:
            frame += 1
            F = _T(-model.jnt_pos[model.body_jntadr[b]])  # joint frame -> body frame
        for g in np.nonzero(model.geom_bodyid == b)[0]:
            if not (model.geom_contype[g] or model.geom_conaffinity[g]):
                continue
            c, r = _geom_points(model, g)
            cs.append(c @ F[:3, :3].T + F[:3, 3])
            rs += [r] * len(c)
            fs += [frame] * len(c)
    return ArmSpheres(jnp.asarray(np.concatenate(cs), dtype), jnp.asarray(rs, dtype),
                      jnp.asarray(fs, jnp.int32))  # fmt: skip


def _frames(chain: Chain, q):
    """World (R, p) of each joint frame after its rotation: (nq, 3, 3), (nq, 3)."""
    R, p = chain.fixed[0, :3, :3], chain.fixed[0, :3, 3]
    Rs, ps = [], []
    for j in range(chain.axis.shape[0]):
        R = R @ axis_angle(chain.axis[j], q[j])
        Rs.append(R)
        ps.append(p)
        F = chain.fixed[j + 1]
        p = p + R @ F[:3, 3]
        R = R @ F[:3, :3]
    return jnp.stack(Rs), jnp.stack(ps)


def sphere_centres(chain: Chain, spheres: ArmSpheres, q) -> jax.Array:
    """(S, 3) world centres of the arm spheres at joints ``q``."""
    Rs, ps = _frames(chain, q)
    base = jnp.eye(3, dtype=q.dtype)[None], jnp.zeros((1, 3), q.dtype)
    Rs, ps = jnp.concatenate([base[0], Rs]), jnp.concatenate([base[1], ps])
    f = spheres.frame + 1
    return jnp.einsum("sij,sj->si", Rs[f], spheres.centre) + ps[f]


def _signed_distances(c, r, obs: Obstacles):
    """(S, O + B + 1) distances between sphere surfaces and obstacles (negative inside)."""
    d_s = jnp.linalg.norm(c[:, None] - obs.sphere_c[None], axis=-1) - obs.sphere_r[None]
    rel = jnp.abs(c[:, None] - obs.box_c[None]) - obs.box_h[None]
    outside = jnp.linalg.norm(jnp.maximum(rel, 0.0), axis=-1)
    d_b = outside + jnp.minimum(jnp.max(rel, axis=-1), 0.0)
    d_f = (c[:, 2] - obs.floor)[:, None]
    return jnp.concatenate([d_s, d_b, d_f], axis=1) - r[:, None]


def state_cost(chain, spheres, obs, cfg: StompConfig, q, skip_floor=None):
    """Obstacle plus joint-limit cost of one configuration (scalar)."""
    d = _signed_distances(sphere_centres(chain, spheres, q), spheres.radius, obs)
    if skip_floor is not None:  # spheres at the base rest on the table by design
        d = d.at[:, -1].set(jnp.where(skip_floor, jnp.inf, d[:, -1]))
    pen = jnp.sum(jnp.maximum(cfg.safety - d, 0.0) ** 2)
    lim = jnp.sum(jnp.maximum(q - chain.upper, 0) ** 2 + jnp.maximum(chain.lower - q, 0) ** 2)
    return 1e3 * pen + cfg.limit_weight * lim


def _smoothing(n: int):
    A = np.zeros((n + 2, n))
    for i in range(n):
        A[i : i + 3, i] = [1.0, -2.0, 1.0]
    R = A.T @ A
    Rinv = np.linalg.inv(R)
    M = Rinv / (Rinv.max(axis=0, keepdims=True) * n)
    return np.linalg.cholesky(Rinv / Rinv.max()), M


def stomp(chain: Chain, spheres: ArmSpheres, obs: Obstacles, q_start, q_goal, key,
          cfg: StompConfig | None = None):  # fmt: skip
    """Optimises a joint trajectory from ``q_start`` to ``q_goal`` (nq,) around ``obs``.

    Each iteration evaluates the current trajectory together with its K noisy samples in one
    batch (the cost is traced once, which keeps the compile short) and keeps the best.

    Returns:
      (trajectory (n_points + 2, nq) including the endpoints, cost of the best trajectory so
      far per iteration (iters,)). A cost of 0 means every sphere keeps ``safety`` from every
      obstacle at every waypoint (check a denser interpolation, e.g. with MuJoCo, before
      executing: ``path_cost`` or ``ArmWorld.collisions``).
    """
    cfg = StompConfig() if cfg is None else cfg
    n, nq = cfg.n_points, q_start.shape[0]
    L, M = (jnp.asarray(x, q_start.dtype) for x in _smoothing(n))
    s = jnp.linspace(0.0, 1.0, n + 2, dtype=q_start.dtype)[1:-1, None]
    theta0 = q_start + s * (q_goal - q_start)
    floor_skip = spheres.frame < 1  # base and shoulder: mounted on the table
    cost = jax.vmap(jax.vmap(lambda q: state_cost(chain, spheres, obs, cfg, q, floor_skip)))

    def iteration(carry, key):
        theta, best, best_c = carry
        z = jax.random.normal(key, (cfg.n_samples, n, nq), q_start.dtype)
        eps = cfg.noise * jnp.einsum("ij,kjq->kiq", L, z)
        eps = jnp.concatenate([jnp.zeros_like(eps[:1]), eps])  # sample 0: theta itself
        S = cost(theta[None] + eps)  # (K + 1, N)
        c = jnp.sum(S[0])
        best, best_c = jnp.where(c < best_c, theta, best), jnp.minimum(c, best_c)
        S, eps = S[1:], eps[1:]
        lo, hi = S.min(0, keepdims=True), S.max(0, keepdims=True)
        P = jax.nn.softmax(-cfg.h * (S - lo) / jnp.maximum(hi - lo, 1e-9), axis=0)
        theta = theta + M @ jnp.einsum("ki,kiq->iq", P, eps)
        return (theta, best, best_c), best_c

    keys = jax.random.split(key, cfg.iters)
    inf = jnp.asarray(jnp.inf, q_start.dtype)
    (_, best, _), hist = jax.lax.scan(iteration, (theta0, theta0, inf), keys)
    return jnp.concatenate([q_start[None], best, q_goal[None]]), hist


def path_cost(chain, spheres, obs, cfg, traj, upsample: int = 4):
    """(m,) state cost along ``traj`` (n, nq) linearly upsampled ``upsample`` times."""
    s = jnp.linspace(0.0, 1.0, upsample, endpoint=False, dtype=traj.dtype)[None, :, None]
    dense = (traj[:-1, None] + s * (traj[1:] - traj[:-1])[:, None]).reshape(-1, traj.shape[1])
    dense = jnp.concatenate([dense, traj[-1:]])
    skip = spheres.frame < 1
    return jax.vmap(lambda q: state_cost(chain, spheres, obs, cfg, q, skip))(dense)


@functools.partial(jax.jit, static_argnames="cfg")
def stomp_batch(chain, spheres, obs, q_start, q_goal, keys, cfg: StompConfig):
    """``stomp`` vmapped over PRNG ``keys`` (restarts), every input an argument: problems of
    equal (padded) shapes reuse one compilation. Returns (trajs (R, n+2, nq), hist (R, iters))."""
    return jax.vmap(lambda k: stomp(chain, spheres, obs, q_start, q_goal, k, cfg))(keys)
