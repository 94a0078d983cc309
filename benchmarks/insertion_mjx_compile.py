"""Where the batched MJX insertion rollout's compile time goes (issue 10): the pieces, one by one.

Builds ``MjxBatch`` for the first ``--batch`` of ``insertion_table``'s trials of ``--category``
(as ``insertion_mjx_bench.py --policy``) and lowers + compiles, with the persistent cache off,
each of

| piece | what |
| --- | --- |
| ``mjx_step`` | ``vmap(mjx.step)`` alone |
| ``tick`` | ``vmap(policy.step(obs, st, tick=True))``: observe, the tree tick (all leaves, the edge search), servo |
| ``servo`` | ``vmap(policy.step(obs, st, tick=False))``: observe + servo, no tick |
| ``period`` | one control period: ``lax.scan`` over ``control_steps`` physics steps, ``lax.cond`` tick on the first |
| ``chunk1`` | ``MjxBatch``'s chunk function with ``chunk=1`` (one period, no scan over periods) |
| ``chunkN`` | the same with ``chunk=--chunk`` (``lax.scan`` over periods) |
| ``while`` | the session-4 rollout: chunks of ``--chunk`` under a ``lax.while_loop`` |

and prints, per piece, the trace+lower s, the XLA compile s, process CPU s of both, and the
StableHLO size (lines). ``--pieces`` picks some. CPU here: ``MENAGERIE_ROOT=/work/shared/menagerie
nice -n 10 .venv/bin/python benchmarks/insertion_mjx_compile.py --pieces mjx_step tick period``;
GPU: ``scripts/gpu_run.sh python3 benchmarks/insertion_mjx_compile.py --json $OUT/compile.json``.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import jax
import jax.numpy as jnp

from bttamp.experiments.insertion_mjx import xmlschema_fallback

xmlschema_fallback()
from bttamp.bt import RUNNING  # noqa: E402
from bttamp.manipulation.skills.insertion_contact import diagonal  # noqa: E402

PIECES = ("mjx_step", "tick", "servo", "period", "chunk1", "chunkN", "while")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--category", default="dsub")
    ap.add_argument("--batch", type=int, default=2)
    ap.add_argument("--chunk", type=int, default=100)
    ap.add_argument("--pieces", nargs="*", default=list(PIECES), choices=PIECES)
    ap.add_argument("--json", default="")
    args = ap.parse_args()
    jax.config.update("jax_enable_compilation_cache", False)
    from mujoco import mjx

    from bttamp.manipulation.skills.insertion_jax import InsertionPolicy
    from bttamp.manipulation.skills.insertion_jax_plant import MjxBatch
    from bttamp.manipulation.skills.insertion_phases import SearchConfig

    sys_path = pathlib.Path(__file__).resolve().parent
    import sys

    sys.path.insert(0, str(sys_path))
    from insertion_mjx_bench import table_trials

    trials = table_trials()
    sel = [t for t in trials if t["category"] == args.category][: args.batch]
    r_max = max(0.6 * diagonal(t["g"]) for t in trials) + 1e-3
    policy = InsertionPolicy(search=SearchConfig("edge"), r_max=r_max)
    t0 = time.perf_counter()
    b = MjxBatch(policy, [t["g"] for t in sel], [t["err"] for t in sel], chunk=args.chunk)
    res = {"category": args.category, "batch": len(sel), "device": str(jax.devices()[0]),
           "build_s": time.perf_counter() - t0, "nv": int(b.model.nv), "ngeom": int(b.model.ngeom),
           "nbody": int(b.model.nbody)}  # fmt: skip
    print(json.dumps(res), flush=True)
    mx, ax, d, st = b.mxb, b.axes, b.d0, b.st0
    t = jnp.float32(40.0)

    def fn(piece):
        if piece == "mjx_step":
            return jax.vmap(mjx.step, in_axes=(ax, 0)), (mx, d)
        if piece in ("tick", "servo"):
            tk = piece == "tick"
            return jax.vmap(lambda d, s: policy.step(b._obs(d), s, tk)), (d, st)
        if piece == "period":
            return jax.vmap(b._period, in_axes=(ax, 0, 0, None)), (mx, d, st, t)
        if piece == "chunk1":
            c = MjxBatch.__new__(MjxBatch)
            c.__dict__.update(b.__dict__, chunk=1)
            return c._chunk, (mx, d, st, t)
        if piece == "chunkN":
            return b._chunk, (mx, d, st, t)

        def going(c):
            s = c[1]
            return jnp.any((s.status == RUNNING) & (policy.time(s) < t - 1e-6))

        return (
            lambda mx, d, st, t: jax.lax.while_loop(going, lambda c: b._chunk(mx, *c, t), (d, st))
        ), (mx, d, st, t)

    for piece in args.pieces:
        f, a = fn(piece)
        c0, w0 = time.process_time(), time.perf_counter()
        low = jax.jit(f).lower(*a)
        lower_s, lower_cpu = time.perf_counter() - w0, time.process_time() - c0
        lines = low.as_text().count("\n")
        c0, w0 = time.process_time(), time.perf_counter()
        low.compile()
        r = {"piece": piece, "lower_s": lower_s, "lower_cpu_s": lower_cpu,
             "compile_s": time.perf_counter() - w0, "compile_cpu_s": time.process_time() - c0,
             "hlo_lines": lines}  # fmt: skip
        res[piece] = r
        print(json.dumps(r), flush=True)
    if args.json:
        p = pathlib.Path(args.json)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
