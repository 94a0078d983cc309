"""Online template cost: ALIP foot placement (eq. 4.2 + 4.5, both axes) plus the eq. 3.4
position-guard recalculation, per robot, under ``jit(vmap(...))`` in float32.

Baseline: the same formulas written in vectorised NumPy float64 (``numpy``), in the same run.
The table gives evaluations/s, ns per robot and the ratio JAX/NumPy. These functions sit in the
2 kHz control loop, so the budget is well under a microsecond per robot.

  .venv/bin/python benchmarks/templates_online.py                 # CPU: batch 1 and 65536
  .venv/bin/python benchmarks/templates_online.py --batches 1 1024 65536 --reps 50
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_enable_concurrency_optimized_scheduler=false")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import bttamp.templates as T  # noqa: E402

M, H, G = 32.0, 0.9, 9.81
OMEGA = float(np.sqrt(G / H))
STEP, GUARD, T_STEP = 0.3, 0.15, 0.35


def online(com, v, lp, t_rem, lp_des):
    """One robot: 2D ALIP footstep (heading 0) and eq. 3.4 recalculation (sagittal)."""
    _, lp_end = T.alip_propagate(com, lp, t_rem, M, H, G)  # eq. 4.2
    foot = T.foot_placement(lp_end, lp_des, T_STEP, M, H, G)  # eq. 4.5
    r = T.recalculate_apex(com[0], v, GUARD, STEP, OMEGA)  # eq. 3.4
    return foot, r.v_apex, r.code


def online_numpy(com, v, lp, t_rem, lp_des):
    """The same maths in NumPy float64 over a batch (the baseline)."""
    w = OMEGA
    c, s = np.cosh(w * t_rem)[:, None], np.sinh(w * t_rem)[:, None]
    lp_end = M * H * w * s * com + c * lp
    cT, sT = np.cosh(w * T_STEP), np.sinh(w * T_STEP)
    foot = -(lp_des - cT * lp_end) / (M * H * w * sT)
    d, x = com[:, 0], GUARD
    v2s = v**2 - (w * d) ** 2 + (w * x) ** 2
    energy = v**2 - (w * d) ** 2  # the CoM turns back before the foot if E < 0 and d < 0
    reached = (v2s > 0) & (v > 0) & ((energy > 0) | (d > 0))
    vs = np.sqrt(np.maximum(v2s, 0.0))
    dn = x - STEP
    sigma = dn**2 * (vs**2 - (w * dn) ** 2)
    disc = vs**4 - 4 * w**2 * sigma
    root = np.where(vs**2 >= 2 * (w * dn) ** 2, 1.0, -1.0)
    u = 0.5 * (vs**2 + root * np.sqrt(np.maximum(disc, 0.0)))
    ok = reached & (disc >= 0) & (u > 0)
    return foot, np.where(ok, np.sqrt(np.maximum(u, 0.0)), 0.0), ok


def _inputs(batch, rng):
    return (
        rng.uniform(-0.08, 0.08, (batch, 2)),
        rng.uniform(0.2, 0.9, batch),
        rng.uniform(-20.0, 20.0, (batch, 2)),
        rng.uniform(0.0, 0.3, batch),
        np.tile([15.0, -4.0], (batch, 1)),
    )


def in_scan(steps):
    """batch-1 evaluations inside a compiled lax.scan, as in the control loop (no dispatch)."""

    def run(com, v, lp, t_rem, lp_des):
        def body(carry, _):
            foot, v_apex, _ = jax.vmap(online)(com + 1e-6 * carry, v, lp, t_rem, lp_des)
            return carry + 1e-3 * (foot.sum() + v_apex.sum()), None  # carried: no hoisting

        return jax.lax.scan(body, jnp.float32(0.0), None, length=steps)[0]

    return jax.jit(run)


def _time(fn, args, reps):
    jax.block_until_ready(fn(*args))  # compile + warm-up
    best = np.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batches", type=int, nargs="+", default=[1, 65536])
    ap.add_argument("--reps", type=int, default=30)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    f = jax.jit(jax.vmap(online))
    print(f"device: {jax.devices()[0].device_kind}, jax {jax.__version__}, float32")
    print(
        f"{'batch':>7} {'numpy eval/s':>14} {'jax eval/s':>14} {'jax ns/robot':>13} {'jax/numpy':>10}"
    )
    for batch in args.batches:
        x = _inputs(batch, rng)
        xj = [jnp.asarray(a, jnp.float32) for a in x]
        t_np = _time(online_numpy, x, args.reps)
        t_jx = _time(f, xj, args.reps)
        foot, v_apex, _ = f(*xj)
        ref_foot, ref_v, _ = online_numpy(*x)
        assert np.allclose(foot, ref_foot, rtol=1e-3, atol=1e-4), "JAX and NumPy disagree"
        # float32 apex speeds sqrt(E') lose digits where E' ~ 0 (the CoM barely passes the foot)
        assert np.allclose(v_apex, ref_v, rtol=1e-3, atol=3e-3), "JAX and NumPy disagree"
        print(
            f"{batch:>7} {batch / t_np:>14.3e} {batch / t_jx:>14.3e} "
            f"{1e9 * t_jx / batch:>13.1f} {t_np / t_jx:>10.2f}"
        )

    steps = 2000
    x = [jnp.asarray(a, jnp.float32) for a in _inputs(1, rng)]
    t_scan = _time(in_scan(steps), x, max(3, args.reps // 10)) / steps
    print(f"{'1 in scan':>7} {'':>14} {1 / t_scan:>14.3e} {1e9 * t_scan:>13.1f} {'':>10}")


if __name__ == "__main__":
    main()
