"""The insertion bench in batched MJX against C MuJoCo: agreement and step cost (issue 10, part 2).

``--policy``: the whole insertion in the loop. The JAX insertion policy (``insertion_jax``: the
phase state machine compiled with ``bt.compile``, the edge search included (``--strategy``),
plus the compliance controller) drives the first ``--batch`` of ``insertion_table``'s trials of
``--category`` (its sampler and seed: position error up to ``--error`` x the diagonal,
+-``--angle`` deg, variants 0, 2, 4, 6, 8 cycled) as ONE MJX rollout (``MjxBatch``: the variants
share one model structure, ``vmap`` over trials in ``lax.scan``, a jitted chunk called from a
Python loop until every trial's trees ended or ``--t-max``), and the same trials one by one on the C-MuJoCo
bench with the same jitted policy (``run_host``); it prints each trial's final phase on both
plants, the outcome agreement and the times (``--json PATH`` writes them, with the build,
compile and rollout wall times). MJX runs with ``insertion_mjx``'s MJX-only solver settings
(``MjxSolver``: 20 iterations, 8 line-search iterations, the category's contact cap; session 6);
``--mujoco-solver``: MuJoCo's, as the measurements below (sessions 3-5).

Measured ``--policy``, CPU here (2 cores, load 25-36, nice 5), D-Sub, batch 2 (variants DE-9 and
DA-15 in one rollout), ``--t-max 6``: build 19 s, compile 880 s wall (the XLA CPU compile of the
vmapped scan of policy + ``mjx.step``; the whole process 164 CPU s), rollout 3000 steps in 82 s
wall (27 ms per step for the batch); both trials inserted and removed on MJX and on the host
(agreement 2/2), MJX search ends at 2.84 / 3.26 s against the host's 3.23 / 3.02 s (float32 MJX
contacts move the located edges a little), unplug 0.91 s on both. ``--t-max 1.2``: compile 714 s
wall, both in Search with the host's Meet times.
GPU (the lead): ``configs/insertion_mjx_gpu.yaml`` (the experiment: one category, or all five,
compared per trial with ``benchmarks/insertion_mjx_seed0``); this script alone: ``scripts/gpu_run.sh
python3 benchmarks/insertion_mjx_bench.py --policy --category bnc --batch 50 --t-max 40 --no-host
--json $OUT/insertion_mjx_policy_bnc.json``.

Only the physics half of the batched Table 5.4 run: the bench of ``insertion_world`` (one port,
the plug on a stiff 6-axis servo, F/T at the tip) is put into MJX unchanged, ``--batch`` copies
start at different hand offsets (the position error, uniform up to ``--error`` x the connector
diagonal; the servo reference is the start pose lowered by 6 mm, so every copy presses onto the
port top or slides in) and are rolled out ``--steps`` steps with ``jax.vmap(mjx.step)`` inside
``lax.scan``. The same copies run in C MuJoCo. The phase state machine (Meet/Search/Embed as a
JAX tick) is NOT part of this benchmark yet.

| column | meaning |
| --- | --- |
| compile s | jit of the scanned, vmapped step (first call) |
| MJX us/step/env | wall time per physics step per copy, batched |
| C us/step | C MuJoCo per step (one copy) |
| max dq | largest joint difference MJX - C at the end, m or rad |
| max dF | largest F/T sensor difference at the end, N or N m |

Measured, CPU here (2 shared cores), BNC, batch 2, 300 steps (the plug presses on the post):
compile 325 s, MJX 28 ms/step/env, C 21 us/step, max dq 1.5e-6, max dF 0.04 N.

CPU here: ``MENAGERIE_ROOT=/work/shared/menagerie .venv/bin/python
benchmarks/insertion_mjx_bench.py --batch 2 --steps 100``. GPU (the lead):
``scripts/gpu_run.sh python3 benchmarks/insertion_mjx_bench.py --batch 50 --steps 2000``.
"""

from __future__ import annotations

import argparse
import math
import time

import jax
import mujoco
import numpy as np
from mujoco import mjx

from bttamp.experiments.insertion_mjx import xmlschema_fallback

xmlschema_fallback()  # the GPU wheels lack xmlschema (never used here)
from bttamp.manipulation.skills.insertion_contact import diagonal  # noqa: E402
from bttamp.manipulation.skills.insertion_world import make_bench  # noqa: E402
from bttamp.sim.arm_connectors import CATEGORIES, connector_variants  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--category", default="bnc", choices=CATEGORIES)
    ap.add_argument("--batch", type=int, default=2)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--error", type=float, default=0.5, help="x the connector diagonal")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--policy", action="store_true", help="the JAX insertion policy in the loop")
    ap.add_argument("--strategy", default="edge", choices=("edge", "spiral"),
                    help="--policy: the JAX policy's Search")  # fmt: skip
    ap.add_argument("--angle", type=float, default=1.0, help="--policy: deg per axis")
    ap.add_argument("--t-max", type=float, default=30.0, help="--policy: s simulated")
    ap.add_argument("--no-host", action="store_true", help="--policy: MJX only")
    ap.add_argument("--json", default="", help="--policy: write the results here")
    ap.add_argument("--mujoco-solver", action="store_true",
                    help="--policy: MuJoCo's solver settings in MJX (default: insertion_mjx's "
                    "mjx_* keys, MjxSolver)")  # fmt: skip
    args = ap.parse_args()
    if args.policy:
        return policy_main(args)
    g = connector_variants(args.category)[0]
    b = make_bench(g)
    m = b.model
    rng = np.random.default_rng(args.seed)
    r = rng.uniform(0, args.error * diagonal(g), args.batch)
    phi = rng.uniform(0, 2 * math.pi, args.batch)
    q0 = np.tile(b.data.qpos, (args.batch, 1))
    q0[:, b.qadr[0]] += r * np.cos(phi)
    q0[:, b.qadr[1]] += r * np.sin(phi)
    ctrl = np.zeros((args.batch, m.nu))
    ctrl[:, b.act] = q0[:, b.qadr] - np.r_[0, 0, 0.006, 0, 0, 0]

    # C MuJoCo
    qc, sc = [], []
    t0 = time.perf_counter()
    for k in range(args.batch):
        d = mujoco.MjData(m)
        d.qpos[:] = q0[k]
        d.ctrl[:] = ctrl[k]
        mujoco.mj_forward(m, d)
        for _ in range(args.steps):
            mujoco.mj_step(m, d)
        qc.append(d.qpos.copy())
        sc.append(d.sensordata.copy())
    c_us = (time.perf_counter() - t0) / (args.batch * args.steps) * 1e6

    # MJX, batched
    mx = mjx.put_model(m)
    d0 = mjx.put_data(m, mujoco.MjData(m))

    def init(q, u):
        return mjx.forward(mx, d0.replace(qpos=q, ctrl=u))

    def roll(d):
        return jax.lax.scan(lambda d, _: (mjx.step(mx, d), None), d, None, length=args.steps)[0]

    run = jax.jit(lambda q, u: jax.vmap(roll)(jax.vmap(init)(q, u)))
    t0 = time.perf_counter()
    out = run(q0, ctrl)
    jax.block_until_ready(out.qpos)
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = run(q0, ctrl)
    jax.block_until_ready(out.qpos)
    mjx_us = (time.perf_counter() - t0) / (args.batch * args.steps) * 1e6
    dq = float(np.abs(np.asarray(out.qpos) - np.array(qc)).max())
    dF = float(np.abs(np.asarray(out.sensordata) - np.array(sc)).max())
    print(f"{'category':8s} {'batch':>5s} {'steps':>6s} {'compile s':>9s} {'MJX us/step/env':>15s} "
          f"{'C us/step':>9s} {'max dq':>9s} {'max dF':>9s}  device")  # fmt: skip
    print(f"{args.category:8s} {args.batch:5d} {args.steps:6d} {compile_s:9.1f} {mjx_us:15.1f} "
          f"{c_us:9.1f} {dq:9.2e} {dF:9.2e}  {jax.devices()[0]}")  # fmt: skip


def policy_main(args) -> None:
    import json
    import pathlib

    from bttamp.manipulation.skills.insertion_jax import InsertionPolicy
    from bttamp.manipulation.skills.insertion_jax_plant import MjxBatch, run_host
    from bttamp.manipulation.skills.insertion_phases import SearchConfig

    trials = table_trials(args.seed, args.error, args.angle)
    sel = [t for t in trials if t["category"] == args.category][: args.batch]
    gs, errs = [t["g"] for t in sel], [t["err"] for t in sel]
    r_max = max(0.6 * diagonal(t["g"]) for t in trials) + 1e-3  # as the experiment's policy
    policy = InsertionPolicy(search=SearchConfig(args.strategy), r_max=r_max)
    t0 = time.perf_counter()
    batch = MjxBatch(policy, gs, errs, solver=None if args.mujoco_solver else mjx_solver(sel))
    build_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    batch.compile(args.t_max)
    compile_s = time.perf_counter() - t0
    outs, st, rollout_s, _ = batch.run(args.t_max)
    steps = int(np.max(np.asarray(st.k)))
    res = {"category": args.category, "variants": [g.name for g in gs], "batch": len(sel),
           "t_max": args.t_max, "strategy": args.strategy, "device": str(jax.devices()[0]),
           "solver": list(batch.solver),
           "build_s": build_s, "compile_s": compile_s, "rollout_s": rollout_s, "steps": steps,
           "mjx_ms_per_step": 1e3 * rollout_s / max(steps, 1),
           "mjx_final": [_final(o) for o in outs], "mjx_removed": [o["removed"] for o in outs],
           "mjx_time": [o["time"] for o in outs]}  # fmt: skip
    if not args.no_host:
        cpu = jax.devices("cpu")[0]
        t0 = time.perf_counter()
        with jax.default_device(cpu):
            host = [
                run_host(policy, g, e, t_max=args.t_max)[0] for g, e in zip(gs, errs, strict=True)
            ]
        res["host_s"] = time.perf_counter() - t0
        res["host_final"] = [_final(o) for o in host]
        res["host_time"] = [o["time"] for o in host]
        same = [
            _final(a) == _final(b) and a["removed"] == b["removed"]
            for a, b in zip(outs, host, strict=True)
        ]
        res["agreement"] = float(np.mean(same))
    print(json.dumps({k: v for k, v in res.items() if not k.endswith("_time")}))
    if args.json:
        p = pathlib.Path(args.json)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(res, indent=1))


def mjx_solver(sel):
    """``insertion_mjx``'s MJX-only settings (its Config defaults) for the trials ``sel``."""
    from bttamp.experiments.insertion_mjx import Config
    from bttamp.manipulation.skills.insertion_jax_plant import MjxSolver

    c = Config()
    k = max(c.mjx_max_contacts.get(t["category"], -1) for t in sel)
    return MjxSolver(c.mjx_iterations, c.mjx_ls_iterations, c.mjx_tolerance, c.mjx_ls_tolerance, k)


def table_trials(seed=0, error=0.5, angle_deg=1.0, trials=50, variants=(0, 2, 4, 6, 8)):
    """``insertion_table``'s trials (its sampler and order): list of {category, index, g, err}."""
    from bttamp.experiments.insertion_table import _error

    rng = np.random.default_rng(seed)
    out = []
    for cat in ("dsub", "iec", "bnc", "rj45", "hdmi"):
        for i in range(trials):
            g = connector_variants(cat)[variants[i % len(variants)]]
            err = _error(rng, diagonal(g), error, math.radians(angle_deg))
            out.append({"category": cat, "index": i, "g": g, "err": err})
    return out


def _final(o) -> str:
    return next((p for p in ("Meet", "Search", "Embed", "Lock", "Unlock", "Unplug")
                 if not o["ok"][p]), "done")  # fmt: skip


if __name__ == "__main__":
    main()
