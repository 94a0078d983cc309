"""Collision-free joint paths for the skills: the scene as STOMP obstacles, STOMP, MuJoCo check.

``plan_joint_path(world, q_goal)`` turns the current scene into padded STOMP inputs (the arm's
sphere cover plus the tool in hand, every other colliding body as axis-aligned boxes, the table
plane), runs ``stomp_batch`` with a few restarts, keeps the cheapest, verifies a dense
interpolation with MuJoCo's own collision detection (``ArmWorld.collisions``) and times it
with a quintic along the path within the joint speed limits.

Obstacle boxes: one AABB per body; a body larger than ``_SPLIT`` m gets one AABB per geom
above 2 cm and one for its small geoms (the tool rack's rails and posts stay apart).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from bttamp.manipulation import _stomp as st
from bttamp.manipulation._jax_kinematics import chain_from_model
from bttamp.manipulation._skill_base import SkillError
from bttamp.manipulation._trajectory import quintic
from bttamp.sim import arm_constants as K

__all__ = ["CAPACITY", "plan_joint_path", "robot_spheres", "scene_obstacles"]

CAPACITY = {"arm_spheres": 80, "spheres": 4, "boxes": 40}
_SPLIT = 0.25


def _geom_aabb(model, data, g):
    """(centre (3,), half-size (3,)) world AABB of geom ``g``."""
    R = data.geom_xmat[g].reshape(3, 3)
    lo, hi = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
    return data.geom_xpos[g] + R @ lo, np.abs(R) @ hi


def _union(boxes):
    c, h = np.array([b[0] for b in boxes]), np.array([b[1] for b in boxes])
    lo, hi = (c - h).min(0), (c + h).max(0)
    return 0.5 * (lo + hi), 0.5 * (hi - lo)


def scene_obstacles(world, allow=()) -> st.Obstacles:
    """Every colliding non-robot body as boxes (see the module doc), padded to ``CAPACITY``."""
    m, d = world.model, world.data
    robot = world._robot | world._tool_bodies()
    skip = set()
    for name in allow:
        skip |= set(np.nonzero(m.body_rootid == m.body(name).id)[0])
    per_body: dict[int, list] = {}
    for g in range(m.ngeom):
        b = int(m.geom_bodyid[g])
        if not (m.geom_contype[g] or m.geom_conaffinity[g]) or robot[b] or b in skip:
            continue
        if m.geom_type[g] == 0:  # the table plane is the floor term
            continue
        per_body.setdefault(b, []).append(_geom_aabb(m, d, g))
    boxes = []
    for geoms in per_body.values():
        c, h = _union(geoms)
        if np.max(2 * h) <= _SPLIT:
            boxes.append((c, h))
            continue
        big = [x for x in geoms if np.max(x[1]) > 0.02]
        small = [x for x in geoms if np.max(x[1]) <= 0.02]
        boxes += big + ([_union(small)] if small else [])
    z = np.zeros((0, 3))
    obs = st.Obstacles(z, np.zeros(0), np.array([b[0] for b in boxes]),
                       np.array([b[1] for b in boxes]), 0.0)  # fmt: skip
    return obs.padded(CAPACITY["spheres"], CAPACITY["boxes"])


def _chain_and_arm(world):
    if getattr(world, "_stomp_cache", None) is None:
        m = world.kin.model
        world._stomp_cache = (chain_from_model(m, K.COUPLING_SITE),
                              st.arm_spheres(m, K.COUPLING_SITE))  # fmt: skip
    return world._stomp_cache


def robot_spheres(world) -> st.ArmSpheres:
    """The arm's spheres plus the tool in hand's (in the last joint frame), padded."""
    _, arm = _chain_and_arm(world)
    tool = world.tool()
    if tool is not None:
        m, d = world.model, world.data
        w3 = m.body("wrist_3_link").id
        T_jf = np.eye(4)
        T_jf[:3, :3] = d.xmat[w3].reshape(3, 3)
        T_jf[:3, 3] = d.xpos[w3] + T_jf[:3, :3] @ m.jnt_pos[m.body_jntadr[w3]]
        inv = np.linalg.inv(T_jf)
        cs, rs = [], []
        for g in np.nonzero(m.body_rootid[m.geom_bodyid] == m.body(tool).id)[0]:
            if not (m.geom_contype[g] or m.geom_conaffinity[g]):
                continue
            local, r = st._geom_points(m, g)
            b = m.geom_bodyid[g]
            world_pts = local @ d.xmat[b].reshape(3, 3).T + d.xpos[b]
            cs.append(world_pts @ inv[:3, :3].T + inv[:3, 3])
            rs += [r] * len(local)
        if cs:
            arm = arm.extended(np.concatenate(cs), np.array(rs), 5)
    return arm.padded(CAPACITY["arm_spheres"])


def plan_joint_path(world, q_goal, allow=(), restarts: int = 2, seed: int = 0, cfg=None):
    """A collision-free path from the servo reference to ``q_goal`` (6,).

    Returns:
      (times (m,) s, qs (m, 6) rad) for ``Track``.
    Raises:
      SkillError: no restart reached zero cost, or MuJoCo still finds a contact.
    """
    cfg = st.StompConfig() if cfg is None else cfg
    chain, _ = _chain_and_arm(world)
    f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
    keys = jax.random.split(jax.random.key(seed), restarts)
    trajs, hist = st.stomp_batch(chain, robot_spheres(world), scene_obstacles(world, allow),
                                 f32(world.q_cmd), f32(q_goal), keys, cfg)  # fmt: skip
    best = int(np.argmin(np.asarray(hist[:, -1])))
    cost = float(hist[best, -1])
    if cost > 0:
        raise SkillError(f"no collision-free path found by STOMP (best cost {cost:.3g})")
    way = np.asarray(trajs[best], float)
    way[0], way[-1] = world.q_cmd, q_goal
    s_way = np.linspace(0.0, 1.0, len(way))
    peak = np.max(np.abs(np.diff(way, axis=0)) / np.diff(s_way)[:, None] / world.qd_limit)
    T = max(0.2, 15.0 / 8.0 * peak)  # quintic along the path: peak ds/dt = 15 / (8 T)
    times = np.arange(0.0, T + 0.004, 0.004)
    s = quintic(times, T)[0]
    qs = np.stack([np.interp(s, s_way, way[:, j]) for j in range(6)], axis=1)
    hits = world.collisions(qs[::5], allow)
    if hits:
        i, a, b, pen = hits[0]
        raise SkillError(f"STOMP path collides in MuJoCo: {a} with {b} ({pen * 1e3:.1f} mm)")
    return times, qs
