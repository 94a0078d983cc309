"""Where a batched MJX insertion step spends its time (issue 10): solver iterations and contacts.

Runs the first ``--trials`` of ``insertion_table``'s trials of ``--category`` on the C-MuJoCo
host with the JAX policy (``run_host``'s loop), keeping the C state every ``--every`` s; picks
the states in the middle of each phase the trial went through (Meet, Search, Embed, Lock) and
puts them, as ONE batch (one row per trial and phase), into MJX with each solver setting of
``--configs``; rolls every row ``--steps`` physics steps with the servo reference held (physics
only, ``vmap(mjx.step)`` in ``lax.scan``) and reports per phase

| column | meaning |
| --- | --- |
| ``niter`` | mean / max MJX solver iterations per step (``tap_niter``) |
| ``c_niter`` | mean C-MuJoCo solver iterations per step, same states (host settings) |
| ``ncon`` | contacts with ``dist < 0`` per step, mean (of the ``ncon`` MJX computes) |
| ``dq`` | largest joint difference MJX - C after ``--steps`` steps, mm / mrad |
| ``dF`` | largest F/T sensor difference after ``--steps`` steps, N / N m |

and per setting the wall and CPU ms per batched step (the second call; ``--policy``: also the
vmapped policy step with and without the tree tick on the same rows; ``--count``: the jaxpr
equations a step executes, ``count_eqns``, without and per solver iteration: on a GPU, where
this batch of tiny ops is bound by kernel launches, the step cost follows them).

A vmapped solver ``while_loop`` runs until the slowest row converges, and MJX's line search is a
``lax.scan`` of ``ls_iterations`` with a ``lax.cond`` per iteration, which under ``vmap`` (a
batched predicate) becomes a select: every line search costs all ``ls_iterations`` evaluations,
every step ``max_niter x ls_iterations`` of them.

``--configs``: ``name=iterations,ls_iterations,tolerance,ls_tolerance[,cone]`` (cone ``e``
elliptic, ``p`` pyramidal; defaults MuJoCo's 100, 50, 1e-8, 0.01, the bench's elliptic).
CPU here: ``MENAGERIE_ROOT=/work/shared/menagerie nice -n 10 .venv/bin/python
benchmarks/insertion_mjx_solver.py --category dsub --trials 2``.

Measured (session 6, CPU here, 2 cores at load 6-10, nice 10; ``--category dsub --trials 3
--every-row 0.5 --steps 30``: 37 rows, one batch, both settings in the same run):

| setting | CPU ms / batched step | MJX niter per row: mean, p90, max; batch max per step | contacts (max) | dq mm | dF N |
| --- | --- | --- | --- | --- | --- |
| MuJoCo's (100, 50, 1e-8, 0.01, all 180 contacts) | 445 (another run: 346) | 1.1-3.4, 4, 10; 6.6 | 1.3-7.1 (12) | 0.14 | 5.5 |
| ``insertion_mjx``'s (20, 8, 1e-8, 0.01, 24 contacts) | 17.7 (24.1) | 1.1-3.4, 4, 9; 6.6 | 1.3-7.1 (12) | 0.15 | 5.5 |

(niter: MJX's, tapped from its solver loop, ``tap_niter``; C MuJoCo 0.4-1.3 per row on the
same states. dq, dF: largest MJX - C difference after 30 steps, C at MuJoCo's settings; the
5.5 N is one Search row at either setting.) Other runs of the same rows: 24 contacts with 50
line-search iterations 38, with 6 17.1 (dF 0.6 N), with 4 16.5 (dF 8 N); pyramidal cones (6
rows, batch 6) 4.9 against 13.8 elliptic, dF 3.5 N. BNC (2 trials, 32 rows): MuJoCo's
settings 1014 CPU ms per batched step, ``insertion_mjx``'s (64 contacts) 39.3 (another run of
the same rows), the same states after 30 steps (dq 0.63 mm, dF 21.8 N in one Meet row at both:
MJX's capsule/box contacts against C's), iterations per row 1.5-3.7, max 10, batch max 7.6;
penetrating contacts at most 45 (4 trials, 125 rows: 47, batch max iterations 8.1); RJ45 (29
rows) 16. ``--count`` (D-Sub): 11.0k equations per step plus
7.4k per solver iteration (MuJoCo's settings 12.0k + 42.4k); the tick 22-32k per call.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import pathlib
import sys
import time

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_enable_concurrency_optimized_scheduler=false")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from bttamp.experiments.insertion_mjx import xmlschema_fallback  # noqa: E402

xmlschema_fallback()
from bttamp.bt import RUNNING  # noqa: E402
from bttamp.manipulation.skills.insertion_contact import diagonal  # noqa: E402

DEFAULT = "default=100,50,1e-8,0.01"
STATE = ("qpos", "qvel", "act", "ctrl", "xfrc_applied", "qacc_warmstart")
PHASES = ("Meet", "Search", "Embed", "Lock")


def parse_config(s: str) -> dict:
    """``name=it,ls,tol,ls_tol[,cone[,max_contacts]]`` -> {name, iterations, ls_iterations,
    tolerance, ls_tolerance, cone, max_contacts}."""
    name, _, v = s.partition("=")
    p = v.split(",")
    if not 4 <= len(p) <= 6:
        raise ValueError(
            f"--configs {s!r}: want name=iterations,ls_iterations,tol,ls_tol[,e|p[,K]]"
        )
    return {"name": name, "iterations": int(p[0]), "ls_iterations": int(p[1]),
            "tolerance": float(p[2]), "ls_tolerance": float(p[3]),
            "cone": p[4] if len(p) > 4 else "e", "max_contacts": int(p[5]) if len(p) > 5 else -1}  # fmt: skip


_NITER: list = []  # the solver's iteration count of the step being traced (``tap_niter``)


def tap_niter() -> None:
    """Makes MJX's solver leave its iteration count in ``_NITER`` (MJX 3.17 never writes
    ``Data.solver_niter``: what ``put_data`` copied from C stays there): its
    ``jax.lax.while_loop`` is wrapped so the final context's ``solver_niter`` (a tracer of the
    step being traced) is kept; the caller reads it right after ``mjx.step``. A benchmark
    hook only: the solver's results are unchanged."""
    import types

    from mujoco.mjx._src import solver

    if getattr(solver, "_tapped", False):
        return
    real = jax.lax.while_loop

    def while_loop(cond, body, init):
        out = real(cond, body, init)
        if hasattr(out, "solver_niter"):
            _NITER.append(out.solver_niter)
        return out

    solver.jax = types.SimpleNamespace(
        **{k: getattr(jax, k) for k in dir(jax) if not k.startswith("__")}
    )
    solver.jax.lax = types.SimpleNamespace(**{k: getattr(jax.lax, k) for k in dir(jax.lax)
                                              if not k.startswith("__")})  # fmt: skip
    solver.jax.lax.while_loop = while_loop
    solver._tapped = True


def count_eqns(jaxpr, while_trip: float, mult: float = 1.0, acc=None, scan_len: int = 1) -> dict:
    """Equations of a jaxpr executed per call: scan bodies times their length, while bodies
    times ``while_trip``, a ``cond`` its largest branch, a ``switch`` (> 2 branches: the tick's
    leaf call inside its scan over the tree's events, where every leaf runs once per tick) the
    sum of its branches once per enclosing scan, nested calls inlined: the sequential ops a
    GPU launches (before fusion)."""
    acc = {"eqns": 0.0} if acc is None else acc
    for e in jaxpr.eqns:
        name, prm = e.primitive.name, e.params
        if name == "scan":
            count_eqns(prm["jaxpr"].jaxpr, while_trip, mult * prm["length"], acc, prm["length"])
        elif name == "while":
            count_eqns(prm["body_jaxpr"].jaxpr, while_trip, mult * while_trip, acc)
            count_eqns(prm["cond_jaxpr"].jaxpr, while_trip, mult * while_trip, acc)
        elif name == "cond":
            sub = [
                count_eqns(b.jaxpr, while_trip, scan_len=scan_len)["eqns"] for b in prm["branches"]
            ]
            acc["eqns"] += mult * (max(sub) if len(sub) <= 2 else sum(sub) / scan_len)
        else:
            inner = [v for v in prm.values() if hasattr(v, "eqns") or hasattr(v, "jaxpr")]
            if inner:
                j = inner[0]
                count_eqns(getattr(j, "jaxpr", j), while_trip, mult, acc, scan_len)
            else:
                acc["eqns"] += mult
    return acc


def host_states(policy, g, err, t_max, every):
    """``run_host`` with C-state copies: (outcome, [(t, MjData copy, policy state)])."""
    from bttamp.manipulation.skills.insertion_jax_plant import _ids, c_obs, trial_params
    from bttamp.manipulation.skills.insertion_world import make_bench

    _, conn = trial_params(policy, g)
    bench = make_bench(g, np.asarray(err, float))
    jids = _ids(bench)
    st = policy.init(conn, c_obs(bench, jids), bench.q_ref)
    keep, k, n_every = [], 0, max(1, round(every / bench.dt))
    while True:
        st = policy.jit_stop(st, float(t_max)) if k % policy.control_steps == 0 else st
        if k % n_every == 0:
            keep.append((bench.time, copy.copy(bench.data), jax.tree.map(np.asarray, st)))
        ctrl, press, st = policy.jit_policy(c_obs(bench, jids), st)
        k += 1
        if k % policy.control_steps == 1 and int(st.status) != RUNNING:
            break
        bench.q_ref = np.asarray(ctrl, float)
        bench.press_tab(float(press))
        bench.step()
    return policy.outcome(st), keep


def pick(outcome, keep, every_row=0.0):
    """The kept state nearest the middle of each phase the trial passed: [(phase, index)];
    ``every_row`` > 0: every kept state ``every_row`` s apart, labelled with its phase (the
    removal's phases: ``Unplug``)."""
    t, out, t0 = outcome["time"], [], 0.0
    ts = np.array([k[0] for k in keep])
    ends = []
    for ph in PHASES:
        t1 = t[ph]
        if not np.isfinite(t1) or t1 <= t0:
            continue
        out.append((ph, int(np.argmin(np.abs(ts - 0.5 * (t0 + t1))))))
        ends.append((t1, ph))
        t0 = t1
    if every_row <= 0:
        return out
    out, step = [], max(1, round(every_row / (ts[1] - ts[0])))
    for i in range(0, len(ts), step):
        ph = next((p for t1, p in ends if ts[i] <= t1), "Unplug")
        out.append((ph, i))
    return out


def mjx_bench(g, err, c):
    """The MJX bench (``make_bench(visual=False)``) of a row with config ``c``'s settings."""
    from bttamp.manipulation.skills.insertion_jax_plant import MjxSolver
    from bttamp.manipulation.skills.insertion_world import BenchConfig, make_bench

    b = make_bench(g, np.asarray(err, float), BenchConfig(max_contacts=c["max_contacts"]),
                   visual=False)  # fmt: skip
    MjxSolver(c["iterations"], c["ls_iterations"], c["tolerance"], c["ls_tolerance"]).apply(b.model)
    if c["cone"] == "p":
        b.model.opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    return b.model


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--category", default="dsub")
    ap.add_argument("--trials", type=int, default=2)
    ap.add_argument("--first", type=int, default=0, help="index of the first trial")
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--every", type=float, default=0.05, help="s between kept host states")
    ap.add_argument("--t-max", type=float, default=40.0)
    ap.add_argument("--configs", nargs="*", default=[DEFAULT])
    ap.add_argument(
        "--every-row",
        type=float,
        default=0.0,
        help="s: every kept state this far apart is a row (0: one per phase)",
    )
    ap.add_argument(
        "--count",
        action="store_true",
        help="also count the jaxpr equations per step (solver trips 0 and 1)",
    )
    ap.add_argument("--policy", action="store_true", help="also time the vmapped policy step")
    ap.add_argument("--json", default="")
    args = ap.parse_args()
    from mujoco import mjx

    tap_niter()
    from bttamp.manipulation.skills.insertion_jax import InsertionPolicy
    from bttamp.manipulation.skills.insertion_jax_plant import batch_models
    from bttamp.manipulation.skills.insertion_phases import SearchConfig
    from bttamp.manipulation.skills.insertion_world import make_bench

    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
    from insertion_mjx_bench import table_trials

    trials = table_trials()
    sel = [t for t in trials if t["category"] == args.category]
    sel = sel[args.first : args.first + args.trials]
    r_max = max(0.6 * diagonal(t["g"]) for t in trials) + 1e-3
    policy = InsertionPolicy(search=SearchConfig("edge"), r_max=r_max)
    rows = []  # (trial, phase, g, err, MjData, policy state)
    c0 = time.process_time()
    try:  # the host runs on the CPU device (on a GPU machine: no launch per physics step)
        cpu = jax.devices("cpu")[0]
    except RuntimeError:
        cpu = jax.devices()[0]
    with jax.default_device(cpu):
        for t in sel:
            o, keep = host_states(policy, t["g"], t["err"], args.t_max, args.every)
            for ph, i in pick(o, keep, args.every_row):
                rows.append((t["index"], ph, t["g"], t["err"], keep[i][1], keep[i][2]))
    res = {"category": args.category, "device": str(jax.devices()[0]), "jax": jax.__version__,
           "xla_flags": os.environ.get("XLA_FLAGS", ""), "rows": [f"{r[0]}:{r[1]}" for r in rows],
           "host_cpu_s": time.process_time() - c0, "configs": {}}  # fmt: skip
    print(json.dumps(res), flush=True)
    benches = [make_bench(r[2], np.asarray(r[3], float), visual=False) for r in rows]

    def c_ref(b, d_src, m):
        """C MuJoCo from the row's state, ``m``'s settings: (qpos, sensordata, mean niter)."""
        d = mujoco.MjData(m)
        for f in ("qpos", "qvel", "act", "ctrl", "xfrc_applied", "qacc_warmstart"):
            getattr(d, f)[:] = getattr(d_src, f)
        d.time = d_src.time
        mujoco.mj_forward(m, d)
        it = []
        for _ in range(args.steps):
            mujoco.mj_step(m, d)
            it.append(int(d.solver_niter[0]))
        return d.qpos.copy(), d.sensordata.copy(), float(np.mean(it))

    host_ref = [c_ref(b, r[4], b.model) for b, r in zip(benches, rows, strict=True)]
    phases = [r[1] for r in rows]
    for cs in args.configs:
        c = parse_config(cs)
        ms = [mjx_bench(r[2], r[3], c) for r in rows]
        with jax.default_device(cpu):  # many small arrays: build on the host, one transfer
            mxb, axes = batch_models([mjx.put_model(m) for m in ms])
            ds = []
            for m, r in zip(ms, rows, strict=True):
                # the row's state into fresh MJX data (not put_data: C MuJoCo's box-box makes
                # up to 8 contacts per pair, MJX's 4, so a C state can hold more contacts than
                # a capped MJX model); mjx.step derives the rest from it
                src = {f: np.asarray(getattr(r[4], f)) for f in STATE}
                ds.append(mjx.make_data(m).replace(time=np.float32(r[4].time), **src))
            d0 = jax.tree.map(lambda *a: jnp.stack(a), *ds)
        mxb, d0 = jax.device_put((mxb, d0), jax.devices()[0])

        def roll(mx, d):
            def body(d, _):
                d = mjx.step(mx, d)
                ncon = jnp.sum(d._impl.contact.dist < 0)
                # iterations = 1 has no while loop (one solver iteration)
                niter = _NITER.pop() if _NITER else jnp.int32(min(mx.opt.iterations, 1))
                return d, (niter, ncon)

            return jax.lax.scan(body, d, None, length=args.steps)

        if args.count:
            step = jax.make_jaxpr(jax.vmap(mjx.step, in_axes=(axes, 0)))(mxb, d0).jaxpr
            eq = [count_eqns(step, w)["eqns"] for w in (0, 1)]
            res.setdefault("eqns", {})[c["name"]] = {"base": eq[0], "per_iteration": eq[1] - eq[0]}
            print(json.dumps({"config": cs, "eqns_base": eq[0], "eqns_per_iteration": eq[1] - eq[0]}),
                  flush=True)  # fmt: skip
        _NITER.clear()
        f = jax.jit(jax.vmap(roll, in_axes=(axes, 0)))
        w0, p0 = time.perf_counter(), time.process_time()
        exe = f.lower(mxb, d0).compile()
        comp = (time.perf_counter() - w0, time.process_time() - p0)
        jax.block_until_ready(exe(mxb, d0))
        w0, p0 = time.perf_counter(), time.process_time()
        d1, (niter, ncon) = jax.block_until_ready(exe(mxb, d0))
        wall, cpu_s = time.perf_counter() - w0, time.process_time() - p0
        niter, ncon = np.asarray(niter), np.asarray(ncon)
        cref = [c_ref(b, r[4], m) for b, r, m in zip(benches, rows, ms, strict=True)]
        q1, s1 = np.asarray(d1.qpos), np.asarray(d1.sensordata)
        per = {}
        for j, ph in enumerate(phases):
            q_c, s_c, it_c = host_ref[j]
            e = per.setdefault(ph, {"niter": [], "niter_max": [], "c_niter": [], "c_cfg_niter": [],
                                    "ncon": [], "dq": [], "dF": []})  # fmt: skip
            e["niter"].append(float(niter[j].mean()))
            e["niter_max"].append(int(niter[j].max()))
            e["c_niter"].append(it_c)
            e["c_cfg_niter"].append(cref[j][2])
            e["ncon"].append(float(ncon[j].mean()))
            e["dq"].append(1e3 * float(np.abs(q1[j] - q_c).max()))
            e["dF"].append(float(np.abs(s1[j] - s_c).max()))
        out = {"compile_s": comp[0], "compile_cpu_s": comp[1],
               "ms_per_step": 1e3 * wall / args.steps, "cpu_ms_per_step": 1e3 * cpu_s / args.steps,
               "batch": len(rows), "batch_max_niter_mean": float(niter.max(0).mean()),
               "batch_max_niter_max": int(niter.max()),
               "niter_pct": {q: float(np.percentile(niter, q)) for q in (50, 90, 99, 100)},
               "ncon_max": int(ncon.max()),
               "phases": {ph: {k: (max(v) if k in ("niter_max", "dq", "dF") else float(np.mean(v)))
                               for k, v in e.items()} for ph, e in per.items()}}  # fmt: skip
        res["configs"][c["name"]] = out
        print(json.dumps({"config": cs, **out}), flush=True)
    if args.policy:
        from bttamp.manipulation.skills.insertion_jax_plant import MjxBatch

        st = jax.device_put(jax.tree.map(lambda *a: np.stack(a), *[r[5] for r in rows]))
        b = MjxBatch.__new__(MjxBatch)
        jids = np.array(
            [benches[0].model.joint(j).id for j in ("hx", "hy", "hz", "hrx", "hry", "hrz")]
        )
        b.tip, b.ft_adr, b.jids = benches[0].tip, benches[0].ft_adr, jids
        for tick in (True, False):
            f = jax.jit(jax.vmap(lambda d, s, tk=tick: policy.step(b._obs(d), s, tk)))
            if args.count:
                j = jax.make_jaxpr(f)(d0, st).jaxpr
                res[f"policy_tick_{tick}_eqns"] = [count_eqns(j, w)["eqns"] for w in (1, 3)]
            w0, p0 = time.perf_counter(), time.process_time()
            exe = f.lower(d0, st).compile()
            comp = time.perf_counter() - w0, time.process_time() - p0
            jax.block_until_ready(exe(d0, st))
            n = 20
            w0, p0 = time.perf_counter(), time.process_time()
            for _ in range(n):
                jax.block_until_ready(exe(d0, st))
            r = {"tick": tick, "compile_s": comp[0], "compile_cpu_s": comp[1],
                 "ms_per_call": 1e3 * (time.perf_counter() - w0) / n,
                 "cpu_ms_per_call": 1e3 * (time.process_time() - p0) / n}  # fmt: skip
            res[f"policy_tick_{tick}"] = r
            print(json.dumps(r), flush=True)
    if args.json:
        p = pathlib.Path(args.json)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
