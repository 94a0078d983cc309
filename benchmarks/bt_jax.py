"""JAX tick throughput: robot-ticks per second at batch 1, 1k and 65k, and (with --mjx)
the cost of one batched tick as a fraction of one batched MJX Cassie step.

Trees of 10, 100 and 1000 nodes with mixed composites (``bt_common.mixed_tree``). Modes:

- ``static``: one fixed tree compiled into the bit-parallel tick (``bt.compile(...,
  static=True)``, ``tick_batch`` with robots on the last axis): the fast path;
- ``shared``: the data-driven tick, one table for the batch (``bt.batch_in_axes(True)``):
  slots can be filled at run time;
- ``batched``: the data-driven tick, one table per robot (mixed trees in one batch).

Each timed call is ``jit(scan(tick over the batch))`` over ``--ticks`` ticks; the best of
``--reps`` calls, wall time and process CPU time (all threads). ``compile s`` is the first
call (trace, compile, run). ``x base`` is the tick over a fixed baseline measured in the
same run (``x * 3 + 1`` over one (nodes, batch) int32 array; CPU time on CPU, wall time on
a GPU), so a shared machine's load cancels out; the load average is printed and saved.
Targets (issue 3): a 100-node tree at 65k robots under 1 us per robot-tick on this CPU; on
the GPU under 5% of one batched MJX Cassie step (``tick/MJX step``, wall times).

  .venv/bin/python benchmarks/bt_jax.py --sizes 100 --batches 1024 65536 --modes static
  scripts/gpu_run.sh python3 benchmarks/bt_jax.py --mjx --sizes 100 1000 \
      --batches 1024 65536 --modes static shared --ticks 10 --max-work 7e7   # GPU

JSON goes to ``--out``, else ``$OUT/bt_jax.json`` when OUT is set, else
``results/benchmarks/bt_jax.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import time

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_enable_concurrency_optimized_scheduler=false")
sys.path.insert(0, str(pathlib.Path(__file__).parent))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
from bt_common import PATTERN, built  # noqa: E402

from bttamp import bt  # noqa: E402

_PATTERN = jnp.asarray(PATTERN, jnp.int32)


def bench_leaf(inputs, ctx):
    return _PATTERN[(7 * inputs["step"] + 3 * inputs["id"]) % 5]


REPS = 3


def _best(fn, *args, reps=None):
    """(best wall s, best CPU s) of ``reps`` (default ``--reps``) calls after a warm-up."""
    reps = reps or REPS
    jax.block_until_ready(fn(*args))  # compile and warm up
    wall, cpu = [], []
    for _ in range(reps):
        start, c0 = time.perf_counter(), time.process_time()
        jax.block_until_ready(fn(*args))
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - c0)
    return min(wall), min(cpu)


def time_tick(
    tree: bt.Tree, mode: str, batch: int, ticks: int, chunk: int = 0
) -> tuple[float, float, float]:
    """(wall s per batched tick, CPU s per batched tick, compile+first-call s)."""
    start = time.perf_counter()
    compiled = bt.compile(tree, {"Bench": bench_leaf}, static=mode == "static")
    bb = {"step": jnp.zeros((batch,), jnp.int32)}
    if mode == "static":
        return _time_static(compiled, bb, batch, ticks, chunk, start)
    one = compiled.init({"step": jnp.int32(0)})
    state = jax.tree.map(lambda x: jnp.broadcast_to(x, (batch, *x.shape)), one)
    axes = bt.batch_in_axes(shared_table=mode != "batched")
    if mode != "batched":
        state = state._replace(table=one.table)
    tick = jax.vmap(compiled.tick, in_axes=(axes, 0, None), out_axes=(0, axes, 0))
    if chunk and batch > chunk and mode != "shared":
        # Cache-sized chunks of robots, one after the other (lax.map with batch_size).
        tick = lambda s, b, t: jax.lax.map(
            lambda a: compiled.tick(a[0], a[1], t), (s, b), batch_size=chunk
        )

    @jax.jit
    def run(state, bb):
        def body(carry, t):
            state, bb = carry
            root, state, bb = tick(state, {"step": bb["step"] + 1}, t * 0.01)
            return (state, bb), root[0]

        return jax.lax.scan(body, (state, bb), jnp.arange(ticks, dtype=jnp.float32))

    jax.block_until_ready(run(state, bb))
    first = time.perf_counter() - start
    wall, cpu = _best(run, state, bb)
    return wall / ticks, cpu / ticks, first


def _time_static(compiled, bb, batch, ticks, chunk, start):
    """The bit-parallel tick over the batch (robots last), or over chunks of robots in turn
    (state (chunks, N, chunk): ``lax.map`` over the leading axis)."""
    chunks = batch // chunk if chunk and batch > chunk and batch % chunk == 0 else 1
    size = batch // chunks
    one = compiled.init_batch({"step": jnp.int32(0)}, size)
    state = jax.tree.map(lambda x: jnp.broadcast_to(x, (chunks, *x.shape)), one)
    bb = {"step": bb["step"].reshape(chunks, size)}

    @jax.jit
    def run(state, bb):
        def body(carry, t):
            state, bb = carry
            step = {"step": bb["step"] + 1}
            tick = lambda a: compiled.tick_batch(a[0], a[1], t * 0.01)
            root, state, _ = jax.lax.map(tick, (state, step))
            return (state, step), root[0, 0]

        return jax.lax.scan(body, (state, bb), jnp.arange(ticks, dtype=jnp.float32))

    jax.block_until_ready(run(state, bb))
    first = time.perf_counter() - start
    wall, cpu = _best(run, state, bb)
    return wall / ticks, cpu / ticks, first


def time_baseline(n: int, batch: int, ticks: int, reps: int = 3) -> tuple[float, float]:
    """(wall s, CPU s) per step of a fixed elementwise op over one (n, batch) int32 array
    (``x * 3 + 1`` in a scan of ``ticks`` steps): measured in the same run as the ticks,
    so ``tick / baseline`` is robust to the machine's load."""

    @jax.jit
    def run(x):
        return jax.lax.scan(lambda x, _: (x * 3 + 1, None), x, None, length=ticks)[0]

    wall, cpu = _best(run, jnp.zeros((n, batch), jnp.int32), reps=reps)
    return wall / ticks, cpu / ticks


def time_mjx_step(batch: int, steps: int) -> float:
    """Seconds per batched ``mjx.step`` of Cassie (bttamp.sim's MJX model), same batch."""
    import mujoco
    from mujoco import mjx

    from bttamp.sim.cassie import CassieEnv, CassieEnvConfig

    env = CassieEnv(CassieEnvConfig())
    data = mujoco.MjData(env.mj_model)
    mujoco.mj_resetDataKeyframe(env.mj_model, data, 0)
    d0 = jax.tree.map(
        lambda x: jnp.broadcast_to(x, (batch, *x.shape)), mjx.put_data(env.mj_model, data)
    )
    sys_ = env.sys

    @jax.jit
    def roll(d):
        step = jax.vmap(lambda d: mjx.step(sys_, d))
        return jax.lax.scan(lambda d, _: (step(d), None), d, None, length=steps)[0]

    return _best(roll, d0)[0] / steps


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000])
    p.add_argument("--batches", type=int, nargs="+", default=[1, 1024, 65536])
    p.add_argument("--modes", nargs="+", default=["static", "shared", "batched"])
    p.add_argument("--ticks", type=int, default=20, help="ticks per timed call")
    p.add_argument(
        "--max-work", type=float, default=2e7, help="skip runs with batch x nodes above this"
    )
    p.add_argument("--mjx", action="store_true", help="also time one batched MJX Cassie step")
    p.add_argument(
        "--chunk",
        type=int,
        default=0,
        help="tick the batch in chunks of this many robots (0: all at once)",
    )
    p.add_argument("--reps", type=int, default=3, help="timed calls per run (the best counts)")
    p.add_argument(
        "--out",
        default=None,
        help="JSON path (default: $OUT/bt_jax.json if OUT is set, else results/benchmarks/bt_jax.json)",
    )
    args = p.parse_args()
    global REPS
    REPS = args.reps
    if args.out is None:
        out_dir = os.environ.get("OUT")
        args.out = f"{out_dir}/bt_jax.json" if out_dir else "results/benchmarks/bt_jax.json"
    device = jax.devices()[0].device_kind
    load0 = os.getloadavg()
    print(f"device: {device} ({jax.default_backend()}); jax {jax.__version__}")
    print(f"load average (1, 5, 15 min): {load0[0]:.1f} {load0[1]:.1f} {load0[2]:.1f}")
    started = time.perf_counter()
    mjx_time = {}
    if args.mjx:
        for b in args.batches:
            mjx_time[b] = time_mjx_step(b, steps=10)
            print(f"MJX Cassie step, batch {b}: {mjx_time[b] * 1e3:.3f} ms", flush=True)
    head = f"{'nodes':>6} {'mode':>8} {'batch':>7} {'ms/tick':>9} {'robot-ticks/s':>14} {'us/robot-tick':>14} {'CPU us':>8} {'x base':>7} {'compile s':>10}"
    print(head + (f" {'tick/MJX step':>14}" if args.mjx else ""))
    rows = []
    gpu = jax.default_backend() != "cpu"
    for n in args.sizes:
        tree = built(n)
        for mode in args.modes:
            for b in args.batches:
                if b * n > args.max_work:
                    print(f"{n:>6} {mode:>8} {b:>7} {'skipped (batch x nodes > --max-work)':>40}")
                    continue
                sec, cpu, first = time_tick(tree, mode, b, args.ticks, args.chunk)
                base_wall, base_cpu = time_baseline(n, b, args.ticks)
                # x base: the tick over the baseline op, CPU time on CPU, wall time on a GPU.
                ratio = sec / base_wall if gpu else cpu / base_cpu
                row = {
                    "nodes": n,
                    "mode": mode,
                    "batch": b,
                    "s_per_tick": sec,
                    "cpu_s_per_tick": cpu,
                    "robot_ticks_per_s": b / sec,
                    "cpu_us_per_robot_tick": cpu / b * 1e6,
                    "baseline_s_per_step": base_wall,
                    "baseline_cpu_s_per_step": base_cpu,
                    "tick_over_baseline": ratio,
                    "compile_s": first,
                    "load_average": os.getloadavg()[0],
                }
                line = f"{n:>6} {mode:>8} {b:>7} {sec * 1e3:>9.3f} {b / sec:>14,.0f} {sec / b * 1e6:>14.4f} {cpu / b * 1e6:>8.4f} {ratio:>7.1f} {first:>10.1f}"
                if b in mjx_time:
                    row["fraction_of_mjx_step"] = sec / mjx_time[b]
                    line += f" {sec / mjx_time[b]:>14.2%}"
                rows.append(row)
                print(line, flush=True)
    total = time.perf_counter() - started
    load1 = os.getloadavg()
    print(
        f"total {total:.0f} s wall; load average now {load1[0]:.1f} {load1[1]:.1f} {load1[2]:.1f}"
    )
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps(
            {
                "device": device,
                "backend": jax.default_backend(),
                "jax": jax.__version__,
                "args": vars(args),
                "load_average_start": load0,
                "load_average_end": load1,
                "total_wall_s": total,
                "mjx_step_s": mjx_time,
                "rows": rows,
            },
            indent=2,
        )
    )
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
