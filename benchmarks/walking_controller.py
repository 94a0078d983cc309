"""Walking controller cost against the bare ``mjx.step`` baseline, same run, same batch.

Rows (each ``jit(vmap(lax.scan(...)))`` over ``steps`` ticks at batch B):

* ``mjx.step`` — bare physics, one step (the baseline);
* ``controller`` — one evaluation of the walking controller (PD or passivity) on a fixed
  ``mjx.Data`` (the input is carried through the scan so nothing is hoisted);
* ``loop`` — one tick of the whole closed loop: ``WalkingEnv.step`` = controller +
  ``CassieEnv.step`` (physics, health, sensors).

Per row: microseconds per robot-tick (wall, and process CPU time user+sys, which a loaded
shared CPU distorts less), ratio to ``mjx.step`` and, for batch 1, the real-time factor
``control_dt / time per tick`` (the thesis ran its loop at 2 kHz: RTF >= 1 needs a tick under
500 us).

Measured (session 4, new walking defaults, CPU here: 2 cores shared, load average 24 at the
start; ``--laws pd passivity``), batch 1, per robot-tick, wall / CPU (user+sys):

  PD        mjx.step 5328 / 802 us; controller 500 / 102 us (0.09x / 0.13x of mjx.step);
            loop 4365 / 1058 us (CPU 1.32x of mjx.step), RTF 0.11 wall (0.47 by CPU time)
  passivity mjx.step 6484 / 907 us; controller 506 / 113 us (0.08x / 0.12x);
            loop 3112 / 1356 us (CPU 1.50x), RTF 0.16 wall (0.37 by CPU time)

Loop minus bare step (CPU) is 256 us for PD and 449 us for passivity, but it also holds
CassieEnv's bookkeeping (health, gait contacts, sensors). Rerun of PD with the controller row also
feeding ``qpos`` back (so no configuration-only work can be hoisted; load 10-16): mjx.step 459 /
451 us, controller 417 / 94 us (CPU 0.21x), loop 2383 / 755 us (CPU 1.67x), RTF 1.09 / 0.21 for
bare step / loop by wall. The controller's CPU cost did not change (94 against 102 us), so
nothing was hoisted; CPU time itself varies ~2x with the load (mjx.step 802 against 451 us).

The wall column is dominated by the load (the loop row ran faster than the bare step); the CPU
column is the better measure. Session 3 (old defaults, loaded): PD controller 0.04x, passivity
0.21x, RTF 0.14 / 0.19.

  python benchmarks/walking_controller.py                           # CPU, batch 1
  scripts/gpu_run.sh python3 benchmarks/walking_controller.py --batches 1 16384 --laws pd passivity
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
from mujoco import mjx  # noqa: E402

from bttamp.control import WalkCommand, WalkingConfig, WalkingEnv  # noqa: E402
from bttamp.sim.cassie import CassieEnv  # noqa: E402

_CPU = {}  # "last": CPU seconds per call of the latest _time (a side channel for the rows)


def _time(fn, arg, reps):
    """Wall seconds per call; the CPU seconds (user + sys of this process) go to _CPU["last"]."""
    jax.block_until_ready(fn(arg))  # compile + warm-up
    start, cpu = time.perf_counter(), time.process_time()
    for _ in range(reps):
        out = fn(arg)
    jax.block_until_ready(out)
    _CPU["last"] = (time.process_time() - cpu) / reps
    return (time.perf_counter() - start) / reps


def _batch(tree, batch):
    return jax.tree.map(lambda x: jnp.broadcast_to(x, (batch, *jnp.shape(x))), tree)


def bare(env: WalkingEnv, state, steps, reps):
    sys = env.unwrapped.sys

    def roll(d):
        return jax.lax.scan(lambda d, _: (mjx.step(sys, d), None), d, None, length=steps)[0]

    return _time(jax.jit(jax.vmap(roll)), state.pipeline_state.data, reps) / steps


def _cpu(steps):
    return _CPU["last"] / steps


def controller(env: WalkingEnv, state, steps, reps):
    ctl = env.controller
    cmd = WalkCommand(jnp.array([0.5, 0.0]), jnp.zeros(()))

    def roll(carry):
        def tick(c, _):
            ws, d = c
            ctrl, ws = ctl.step(ws, d, cmd)
            # Feed the torque back into the data so the evaluation cannot be hoisted: into
            # ``qpos`` too (by a float32 no-op XLA cannot prove), else everything that depends
            # on the configuration only (kinematics, mass matrix) is loop-invariant and may be
            # hoisted out of the scan (session 4: 102 us CPU with ``ctrl`` only, against 256 us
            # for loop minus bare step).
            qpos = d.qpos.at[7].add(1e-30 * ctrl[0])
            return (ws, d.replace(ctrl=ctrl, qpos=qpos)), None

        return jax.lax.scan(tick, carry, None, length=steps)[0]

    carry = (state.info["walk"], state.pipeline_state.data)
    return _time(jax.jit(jax.vmap(roll)), carry, reps) / steps


def loop(env: WalkingEnv, state, steps, reps):
    cmd = jnp.array([0.5, 0.0, 0.0])

    def roll(s):
        return jax.lax.scan(lambda s, _: (env.step(s, cmd), None), s, None, length=steps)[0]

    return _time(jax.jit(jax.vmap(roll)), state, reps) / steps


def _settle(env: WalkingEnv):
    def run(s):
        return jax.lax.scan(lambda s, _: (env.step(s, jnp.zeros(3)), None), s, None, 1000)[0]

    return run


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batches", type=int, nargs="+", default=[1])
    parser.add_argument("--laws", nargs="+", default=["pd"], choices=["pd", "passivity"])
    parser.add_argument("--steps", type=int, default=200, help="ticks per timed call")
    parser.add_argument("--reps", type=int, default=3)
    parser.add_argument("--json", type=pathlib.Path, help="also write the rows here")
    args = parser.parse_args()
    cassie = CassieEnv()
    dt = cassie.dt
    rows = []
    print(f"device: {jax.devices()[0].device_kind}  control_dt: {dt * 1e3:g} ms")
    print(f"load average: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    print(
        f"{'law':>9} {'batch':>6} {'row':>10} {'us/robot-tick':>14} {'x mjx.step':>11} {'RTF':>7}"
        f" {'cpu us/tick':>12} {'cpu x mjx':>10}"
    )
    for law in args.laws:
        env = WalkingEnv(cassie, WalkingConfig.for_law(law))
        one = jax.jit(env.reset)(jax.random.PRNGKey(0))
        # A walking state (0.5 s of stepping in place) rather than the home pose.
        one = jax.jit(_settle(env))(one)
        for batch in args.batches:
            state = _batch(one, batch)
            base = bare(env, state, args.steps, args.reps)
            base_cpu = _cpu(args.steps)
            for name, fn in (("mjx.step", None), ("controller", controller), ("loop", loop)):
                t = base if fn is None else fn(env, state, args.steps, args.reps)
                cpu = base_cpu if fn is None else _cpu(args.steps)
                per = t / batch
                rtf = dt / t if batch == 1 else float("nan")
                rows.append({"law": law, "batch": batch, "row": name, "us_per_robot_tick": per * 1e6,
                             "ratio_to_mjx_step": t / base, "rtf": rtf,
                             "cpu_us_per_robot_tick": cpu / batch * 1e6,
                             "cpu_ratio_to_mjx_step": cpu / base_cpu,
                             "load_average": os.getloadavg()[0]})  # fmt: skip
                print(f"{law:>9} {batch:>6} {name:>10} {per * 1e6:14.1f} {t / base:11.2f} "
                      f"{rtf:7.2f} {cpu / batch * 1e6:12.1f} {cpu / base_cpu:10.2f}",
                      flush=True)  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
