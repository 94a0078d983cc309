"""Passivity + ALIP walking in MJX (the full plant), one vmap over speeds: issue-7 table.

Runs ``bttamp.experiments.walk_common.batched_walks`` (MJX Cassie at 2 kHz, controller at
2 kHz, explicit torque clipping counted per motor in the controller's ``sat_count``) and
writes a JSON table per speed: speed error after ``--settle``, footstep error median/max,
peak-to-valley, fall time, step time and saturated ticks per motor.

    MENAGERIE_ROOT=/work/shared/menagerie .venv/bin/python scripts/walk_passivity_mjx.py \
        --speeds 0.5 1.0 1.5 2.0 --seconds 60 --out results/walk_passivity/s4_60s.json

The controller is ``WalkingConfig.for_law(--law)`` (since session 4 the passivity law's
T = 0.3 s and max_step 0.8 m are its defaults, no ``--set`` needed), then ``--set``;
``--variants "" "key=value ..."`` runs several controller variants side by side in one
rollout (robots = variants x speeds x seeds, one compile that holds them all).

Measured (session 3, CPU here, 2 cores at load 20-30; 669 s CPU, 5002 s wall with a 7 min
compile), ``--seconds 60 --set step_period=0.3 max_step=0.8``, passivity_base_rate on:
0.5 m/s no fall, speed error -0.0005 m/s, footsteps 1.2 / 1.3 cm, peak-to-valley 0.088;
1.0 m/s no fall, -0.0013 m/s, 3.9 / 5.6 cm, 0.090; 1.5 and 2.0 m/s fell at 4.1 and 4.0 s.
Saturated ticks of 120k: knees 15k each at 0.5 m/s, 3k at 1.0 m/s (right after
touch-down); after a fall the counts keep running.

Measured (session 5, CPU here, 321 s CPU / 323 s wall with the compile, ``--speeds 0 0.5 1.0 1.5
2.0 --seconds 60 --settle 3``, the session-5 passivity defaults): no fall at any speed; speed
error +0.0003 / +0.0028 / +0.0038 / +0.0040 / +0.0052 m/s, footsteps 0.03/0.07, 0.13/0.13,
0.42/0.56, 1.11/1.46, 2.36/3.88 cm (median/max), peak-to-valley 0.119 / 0.092 / 0.102 / 0.127 /
0.141 m/s (results/walk_passivity/s5_mjx_60s.json).

Noisy starts (session 6): ``--init-noise 0.01 --accel 1`` is walk_sweep's start (CassieEnv's
joint noise for env seed ``1000 --seed + b``, ramp at 1 m/s^2); ``--robot-seeds`` picks seeds.
CPU here, 8 s: PD 1.0 m/s seed 1 (fell at 4.55 s in the session-5 sweep) fell at 4.545 s again
with the session-5 defaults (footstep 29 cm off at 4.40 s, after a lateral weave of +-0.3 m) and
walked with ``speed_integral_lateral_gain=0`` (the default since: footsteps 1.18 / 1.27 cm
median / max, speed error +0.038 m/s over 3-8 s, peak-to-valley 0.096 m/s); passivity 2.0 m/s
seed 3 (fell at 4.19 s in the sweep) walked 8 s here (footsteps 2.5 / 3.8 cm, +0.060 m/s): the
same start in a batch of 8 with both laws' controllers (the sweep) and alone part ways in
float32, so that fall is the 2 m/s gait's sensitivity, not a start that always fails. Seeds 0-7
at 2.0 m/s, 6 s, ``--variants "" "speed_integral_hold_rate=0.1"`` (16 robots, one compile):
16 / 16 walked; speed error over 3-6 s +0.093..+0.096 m/s without the ramp hold, +0.076..+0.078
with it (the overshoot after the ramp: the integral wound up during it), footsteps 2.6 / 3.8 and
2.6 / 3.4-3.5 cm median / max, peak-to-valley 0.16 / 0.155 m/s (results/walk_start/
s6_mjx_passivity2_hold.json).

On a GPU: ``scripts/gpu_run.sh python3 scripts/walk_passivity_mjx.py --speeds 0.5 1.0 1.5 2.0
--seconds 60 --out walk_passivity/s4_60s.json`` (writes under ``$OUT`` when it is set; batch-1
MJX Cassie steps at ~820/s on an H100, benchmarks/RESULTS.md, so 60 s is ~150 s of physics
plus the controller and the compile; ``--seconds 30`` if the 5 min budget is short).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import resource
import time

import numpy as np


def _walking_overrides(items) -> dict:
    """``--set key=value`` items as WalkingConfig keywords, parsed by
    :func:`bttamp.config.parse_override` (YAML values; lists become tuples)."""
    from bttamp.config import parse_override

    out = {}
    for item in items or []:
        path, value = parse_override(item)
        if len(path) != 1:
            raise SystemExit(f"--set {item!r}: WalkingConfig keys are not dotted")
        out[path[0]] = tuple(value) if isinstance(value, list) else value
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--speeds", type=float, nargs="+", default=[0.5, 1.0, 1.5, 2.0])
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--ramp", type=float, default=2.0, help="s to full speed (see --accel)")
    ap.add_argument("--accel", type=float, default=None, help="m/s^2 ramp rate (walk_sweep)")
    ap.add_argument("--init-noise", type=float, default=0.0, help="rad, CassieEnv noise")
    ap.add_argument("--seed", type=int, default=0, help="robot b: env seed 1000 seed + b")
    ap.add_argument("--robot-seeds", type=int, nargs="+", default=None,
                    help="explicit env seed per --speeds entry (with --seeds 1)")  # fmt: skip
    ap.add_argument("--settle", type=float, default=4.0)
    ap.add_argument("--record-every", type=int, default=20)
    ap.add_argument("--law", default="passivity")
    ap.add_argument("--set", nargs="*", help="WalkingConfig overrides key=value")
    ap.add_argument(
        "--variants",
        nargs="*",
        default=None,
        help="controller variants run side by side in one rollout (one compile), each a string "
        'of key=value overrides on top of --set, e.g. "swing_yaw_heading=0" ""; robots = '
        "variants x speeds x seeds",
    )
    ap.add_argument("--out", default="results/walk_passivity/run.json")
    args = ap.parse_args()

    import jax.numpy as jnp

    from bttamp.control import WalkingConfig, walk_summary
    from bttamp.experiments.sim_config import CassieSimSection
    from bttamp.experiments.walk_common import batched_walks, split_log
    from bttamp.sim.cassie import CassieEnv

    base = _walking_overrides(args.set)
    variants = [""] if args.variants is None else args.variants
    wcfgs = [
        WalkingConfig.for_law(
            args.law, footstep="alip", **{**base, **_walking_overrides(v.split())}
        )
        for v in variants
    ]
    env = CassieEnv(CassieSimSection(init_qpos_noise=args.init_noise).env_config())
    speeds1 = np.repeat(np.asarray(args.speeds, np.float32), args.seeds)
    speeds = np.tile(speeds1, len(variants))
    which = np.repeat(np.arange(len(variants)), len(speeds1))
    ramps = np.full_like(speeds, args.ramp) if args.accel is None else speeds / args.accel
    params = np.stack([speeds, ramps], axis=1)

    def schedule(t, p):
        a = jnp.clip(t / jnp.maximum(p[1], 1e-9), 0.0, 1.0)
        return jnp.stack([a * p[0], jnp.zeros(()), jnp.zeros(())])

    env_seeds = 1000 * args.seed + np.arange(len(speeds)) % len(speeds1)
    if args.robot_seeds is not None:
        if args.seeds != 1 or len(args.robot_seeds) != len(args.speeds):
            raise SystemExit("--robot-seeds: one seed per --speeds entry, with --seeds 1")
        env_seeds = np.tile(np.asarray(args.robot_seeds), len(variants))
    c0, w0 = time.process_time(), time.time()
    log = batched_walks(
        env,
        wcfgs if len(wcfgs) > 1 else wcfgs[0],
        schedule,
        params,
        env_seeds,
        args.seconds,
        args.record_every,
        config_index=which if len(wcfgs) > 1 else None,
    )
    cpu, wall = time.process_time() - c0, time.time() - w0
    names = [env.mj_model.actuator(i).name for i in range(env.mj_model.nu)]
    out = pathlib.Path(os.environ["OUT"]) / args.out if os.environ.get("OUT") else None
    out = out or pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out.with_suffix(".npz"), **log._asdict())  # first: the raw log
    rows = []
    for b, v in enumerate(speeds):
        one = split_log(log, b)
        s = walk_summary(one, args.settle)
        new = np.flatnonzero(np.diff(one.step_count) > 0) + 1
        new = new[one.time[new] > args.settle]
        s["step_time"] = float(one.t_step[new - 1].mean()) if new.size else float("nan")
        s["sat_per_motor"] = {n: int(c) for n, c in zip(names, one.sat_count[-1], strict=True)}
        seed = int(env_seeds[b])
        row = {"variant": variants[which[b]], "speed": float(v), "seed": seed}
        rows.append({**row, **{k: _py(x) for k, x in s.items()}})
        print(json.dumps(rows[-1]), flush=True)
    ru = resource.getrusage(resource.RUSAGE_SELF)
    summary = dict(
        config={k: _py(v) for k, v in vars(wcfgs[0]).items()},
        variants=variants,
        seconds=args.seconds,
        init_noise=args.init_noise,
        accel=args.accel,
        settle=args.settle,
        run_cpu_s=cpu,
        run_wall_s=wall,
        process_cpu_s=ru.ru_utime + ru.ru_stime,
        rows=rows,
    )
    out.write_text(json.dumps(summary, indent=1))
    print(f"wrote {out} (run {cpu:.0f} s CPU, {wall:.0f} s wall)")


def _py(x):
    if isinstance(x, (np.generic, np.ndarray)):
        return x.tolist()
    if isinstance(x, tuple):
        return list(x)
    return x


if __name__ == "__main__":
    main()
