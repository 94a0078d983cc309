"""Cassie MJX throughput: bare ``mjx.step`` (the baseline) against ``CassieEnv.step``.

Both run ``jit(vmap(lax.scan(...)))`` over the same batch with zero torque; the table gives
env-steps/s and the ratio env/bare (target: within 10%).

  ./venv-run python benchmarks/mjx_throughput.py                     # CPU: 1, 32, 256
  python benchmarks/mjx_throughput.py --batches 1 1024 4096 16384 65536   # GPU
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import time

os.environ.setdefault(
    "XLA_FLAGS", "--xla_cpu_enable_concurrency_optimized_scheduler=false"
)  # CPU deadlock workaround (DESIGN.md)

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import mujoco  # noqa: E402
from mujoco import mjx  # noqa: E402

from bttamp.sim.cassie import CassieEnv, CassieEnvConfig  # noqa: E402
from bttamp.sim.cassie_model import CassieModelConfig  # noqa: E402


def _time(fn, arg, reps):
    out = fn(arg)
    jax.block_until_ready(out)  # compile + warm-up
    start = time.perf_counter()
    for _ in range(reps):
        out = fn(arg)
    jax.block_until_ready(out)
    return (time.perf_counter() - start) / reps


def bare(env: CassieEnv, batch: int, steps: int, reps: int) -> float:
    model, sys = env.mj_model, env.sys
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    d0 = jax.tree.map(lambda x: jnp.broadcast_to(x, (batch, *x.shape)), mjx.put_data(model, data))

    def roll(d):
        return jax.lax.scan(lambda d, _: (mjx.step(sys, d), None), d, None, length=steps)[0]

    return batch * steps / _time(jax.jit(jax.vmap(roll)), d0, reps)


def wrapped(env: CassieEnv, batch: int, steps: int, reps: int) -> float:
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), batch))
    zero = jnp.zeros(env.action_size)

    def roll(s):
        return jax.lax.scan(lambda s, _: (env.step(s, zero), None), s, None, length=steps)[0]

    return batch * steps / _time(jax.jit(jax.vmap(roll)), states, reps)


def main():
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--batches", type=int, nargs="+", default=[1, 32, 256])
    p.add_argument("--env-batches", type=int, nargs="*", default=None,
                   help="batches for CassieEnv.step (default: same as --batches)")  # fmt: skip
    p.add_argument("--steps", type=int, default=100, help="physics steps per timed call")
    p.add_argument("--reps", type=int, default=2)
    p.add_argument("--iterations", type=int, default=4)
    p.add_argument("--ls-iterations", type=int, default=8)
    p.add_argument("--collision", default="feet_pelvis")
    p.add_argument("--out", default="results/benchmarks/mjx_throughput.json")
    args = p.parse_args()
    cfg = CassieEnvConfig(model=CassieModelConfig(
        iterations=args.iterations, ls_iterations=args.ls_iterations, collision=args.collision))  # fmt: skip
    env = CassieEnv(cfg)
    device = str(jax.devices()[0].device_kind)
    print(f"device: {device}; Newton {args.iterations}/{args.ls_iterations}, dt "
          f"{cfg.model.timestep * 1e3:g} ms, collision {args.collision}")  # fmt: skip
    print(f"{'batch':>7} {'bare mjx.step/s':>16} {'CassieEnv.step/s':>17} {'env/bare':>9}")
    rows = []
    env_batches = args.batches if args.env_batches is None else args.env_batches
    for b in sorted(set(args.batches) | set(env_batches)):
        base = bare(env, b, args.steps, args.reps)
        ours = wrapped(env, b, args.steps, args.reps) if b in env_batches else float("nan")
        rows.append({"batch": b, "bare_steps_per_s": base, "env_steps_per_s": ours,
                     "ratio": ours / base})  # fmt: skip
        print(f"{b:>7} {base:>16,.0f} {ours:>17,.0f} {ours / base:>9.2f}", flush=True)
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"device": device, "args": vars(args), "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
