"""Batched Cartesian-move rollouts of the UR10e in MJX: rollouts/s and steps/s per batch size.

Each rollout is a 1 s Cartesian move (500 steps of 2 ms): the coupling-site target slides on
a straight line to a per-rollout goal; every step the pure-JAX differential IK
(``jax_kinematics.dls_step``) updates the position-servo reference and ``mjx.step`` advances
the arm (arm-only scene: capsule colliders and the floor). The baseline is the same rollout
at batch 1 in the same run; the table also prints the final position error (mean over the
batch) so a fast but wrong loop shows.

Run: ``MENAGERIE_ROOT=... .venv/bin/python benchmarks/arm_batched_rollouts.py --batch 1 64``
"""

from __future__ import annotations

import argparse
import time
import warnings

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from bttamp.manipulation import jax_kinematics as jk
from bttamp.sim import arm_constants as K
from bttamp.sim.arm import ArmSceneConfig, build_arm_spec


def make(steps: int):
    spec = build_arm_spec(ArmSceneConfig(tools=False, task=False))
    spec.option.iterations, spec.option.ls_iterations = 4, 8
    for g in list(spec.geoms):  # visual meshes: not simulated, and their files need not travel
        if g.type == mujoco.mjtGeom.mjGEOM_MESH:
            spec.delete(g)
    for mesh in list(spec.meshes):
        spec.delete(mesh)
    model = spec.compile()
    mx = mjx.put_model(model)
    chain = jk.chain_from_model(model, K.COUPLING_SITE)
    site = model.site(K.COUPLING_SITE).id
    d0 = mujoco.MjData(model)
    d0.qpos[:6] = K.HOME_Q
    d0.ctrl[:6] = K.HOME_Q
    mujoco.mj_forward(model, d0)
    dx0 = mjx.put_data(model, d0)
    T0 = jk.fk(chain, jnp.asarray(K.HOME_Q, jnp.float32))

    def rollout(goal):
        def step(carry, k):
            dx, q_ref = carry
            s = jnp.minimum(1.0, (k + 1.0) / (0.8 * steps))
            s = s**3 * (10 - 15 * s + 6 * s**2)
            T = T0.at[:3, 3].set(T0[:3, 3] + s * (goal - T0[:3, 3]))
            q_ref, _ = jk.dls_step(chain, q_ref, T)
            dx = mjx.step(mx, dx.replace(ctrl=dx.ctrl.at[:6].set(q_ref)))
            return (dx, q_ref), None

        (dx, _), _ = jax.lax.scan(step, (dx0, dx0.qpos[:6]), jnp.arange(steps, dtype=jnp.float32))
        return jnp.linalg.norm(dx.site_xpos[site] - goal)

    return jax.jit(jax.vmap(rollout)), np.asarray(T0[:3, 3])


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, nargs="+", default=[1, 16])
    p.add_argument("--steps", type=int, default=500)
    args = p.parse_args()
    warnings.filterwarnings("ignore", "Attach conflict")
    run, p0 = make(args.steps)
    rng = np.random.default_rng(0)
    rows = []
    for b in args.batch:
        goals = jnp.asarray(p0 + rng.uniform(-0.15, 0.15, size=(b, 3)), jnp.float32)
        t = time.perf_counter()
        err = run(goals).block_until_ready()
        compile_s = time.perf_counter() - t
        t = time.perf_counter()
        err = run(goals).block_until_ready()
        wall = time.perf_counter() - t
        rows.append((b, compile_s, wall, b / wall, b * args.steps / wall, float(jnp.mean(err))))
    base = rows[0][3]
    print(f"device: {jax.devices()[0].device_kind}; {args.steps} steps of 2 ms per rollout")
    print(f"{'batch':>6s} {'compile s':>9s} {'wall s':>8s} {'rollouts/s':>11s} {'steps/s':>10s} "
          f"{'x batch 1':>9s} {'final err mm':>12s}")  # fmt: skip
    for b, c, w, r, s, e in rows:
        print(f"{b:6d} {c:9.1f} {w:8.3f} {r:11.1f} {s:10.0f} {r / base:9.1f} {e * 1e3:12.2f}")


if __name__ == "__main__":
    main()
