"""Batched Cartesian-move rollouts of the UR10e in MJX: rollouts/s and steps/s per batch size.

Each rollout is a 1 s Cartesian move (500 steps of 2 ms): the coupling-site target slides on
a straight line to a per-rollout goal; every step the pure-JAX differential IK
(``jax_kinematics.dls_step``) updates the position-servo reference and ``mjx.step`` advances
the arm (arm-only scene: capsule colliders and the floor). The baseline is the same rollout
at batch 1 in the same run, and at every batch the bare ``mjx.step`` of the same model
over the same steps (servo reference held: no IK), so ``x bare`` is the price of the Cartesian
layer. The table also prints the final position error (mean over the batch) so a fast but wrong
loop shows. Results go to ``$OUT/arm_batched_rollouts.json`` when ``OUT`` is set, else to
``results/benchmarks/arm_batched_rollouts.json``.

Run (CPU, tiny): ``MENAGERIE_ROOT=/work/shared/menagerie .venv/bin/python
benchmarks/arm_batched_rollouts.py --batch 1 4 --steps 50``
GPU: ``scripts/gpu_run.sh python3 benchmarks/arm_batched_rollouts.py --batch 1 1024 4096 16384``
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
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

    def bare(goal):  # same model and steps, the reference held at the goal's first IK step
        def step(dx, _):
            return mjx.step(mx, dx), None

        dx = dx0.replace(ctrl=dx0.ctrl.at[:6].add(1e-3 * jnp.sum(goal)))
        dx, _ = jax.lax.scan(step, dx, None, length=steps)
        return jnp.linalg.norm(dx.site_xpos[site] - goal)

    return jax.jit(jax.vmap(rollout)), jax.jit(jax.vmap(bare)), np.asarray(T0[:3, 3])


def compile_all(fns, args):
    """AOT-compiles every (fn, arg) pair in parallel threads (XLA compiles release the GIL);
    returns the compiled executables and the wall time of the whole batch of compiles."""
    from concurrent.futures import ThreadPoolExecutor

    t = time.perf_counter()
    with ThreadPoolExecutor(max_workers=max(1, min(len(args), os.cpu_count() or 1))) as pool:
        out = list(pool.map(lambda fa: fa[0].lower(fa[1]).compile(), zip(fns, args, strict=True)))
    return out, time.perf_counter() - t


def timed(fn, x, repeats: int = 2):
    """(best wall s of ``repeats`` calls after a warm-up call, output) of a compiled fn."""
    fn(x).block_until_ready()
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn(x).block_until_ready()
        best = min(best, time.perf_counter() - t)
    return best, out


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, nargs="+", default=[1, 16])
    p.add_argument("--steps", type=int, default=500)
    args = p.parse_args()
    warnings.filterwarnings("ignore", "Attach conflict")
    t_start = time.perf_counter()
    run, bare, p0 = make(args.steps)
    rng = np.random.default_rng(0)
    goals = [jnp.asarray(p0 + rng.uniform(-0.15, 0.15, size=(b, 3)), jnp.float32)
             for b in args.batch]  # fmt: skip
    n = len(goals)
    exe, compile_s = compile_all([run] * n + [bare] * n, goals + goals)
    print(f"compiled {2 * n} executables in {compile_s:.1f} s (parallel)")
    rows = []
    for b, g, f_run, f_bare in zip(args.batch, goals, exe[:n], exe[n:], strict=True):
        w, err = timed(f_run, g)
        wb, _ = timed(f_bare, g)
        rows.append(dict(batch=b, wall_s=w, rollouts_per_s=b / w, steps_per_s=b * args.steps / w,
                         bare_wall_s=wb, bare_steps_per_s=b * args.steps / wb,
                         final_err_mm=float(jnp.mean(err)) * 1e3))  # fmt: skip
    base = rows[0]["rollouts_per_s"]
    dev = jax.devices()[0].device_kind
    print(f"device: {dev}; {args.steps} steps of 2 ms per rollout")
    print(f"{'batch':>6s} {'wall s':>8s} {'rollouts/s':>11s} {'steps/s':>10s} "
          f"{'x batch 1':>9s} {'bare steps/s':>12s} {'x bare':>6s} {'final err mm':>12s}")  # fmt: skip
    for r in rows:
        r["x_first_batch"] = r["rollouts_per_s"] / base
        r["x_bare"] = r["steps_per_s"] / r["bare_steps_per_s"]
        print(f"{r['batch']:6d} {r['wall_s']:8.3f} "
              f"{r['rollouts_per_s']:11.1f} {r['steps_per_s']:10.0f} {r['x_first_batch']:9.1f} "
              f"{r['bare_steps_per_s']:12.0f} {r['x_bare']:6.2f} {r['final_err_mm']:12.2f}")  # fmt: skip
    out = pathlib.Path(os.environ.get("OUT") or "results/benchmarks")
    out.mkdir(parents=True, exist_ok=True)
    doc = dict(device=dev, steps=args.steps, dt=0.002, compile_s=compile_s, rows=rows,
               total_s=time.perf_counter() - t_start)  # fmt: skip
    (out / "arm_batched_rollouts.json").write_text(json.dumps(doc, indent=1))
    print(f"wrote {out / 'arm_batched_rollouts.json'} ({doc['total_s']:.0f} s in all)")


if __name__ == "__main__":
    main()
