"""Passivity (or PD) + ALIP walking on a C-MuJoCo Cassie plant: fast tuning and diagnostics.

B robots (one per commanded speed) are stepped by C MuJoCo; the jitted walking controller
runs vmapped over them each tick on MJX quantities recomputed from the C states (as in
tests/control/test_walk_passivity.py). The controller is built on a copy of the model with
very wide motor ranges, so it returns the *raw* torque demand; this script clips it at the
real motor limits itself (explicit saturation, counted per motor). No external forces.

Reports per speed: fall time, mean speed after ``--settle``, footstep error median/max,
step time, peak-to-valley CoM speed per step, saturated ticks per motor and the raw demand
percentiles relative to each motor's limit.

    MENAGERIE_ROOT=/work/shared/menagerie .venv/bin/python scripts/walk_passivity_cplant.py \
        --speeds 1.0 1.5 2.0 --seconds 20 [--set key=value ...] [--contacts]

The controller is ``WalkingConfig.for_law(--law)`` (the per-law defaults, so passivity gets
its T and max_step without ``--set``), then the ``--set`` overrides. ``--contacts`` logs per
foot the contact count, the total normal force and the contact yaw moment about the capsule
centre (``mj_contactForce``); ``--foot-condim`` / ``--foot-torsion`` / ``--cone`` edit the
*plant* only (diagnostics of the contact model, not used by the experiments).
``--torque-scale K`` multiplies the plant's motor limits (and so the clip and the saturation
counts) by K: does saturation break a run? The ``--log`` npz also holds per tick the ALIP
state about the stance contact (``com_rel``: CoM minus stance foot point, ``ang_st``: angular
momentum about that point, world frame), both foot points and the footstep target.

Session 5, 2.0 m/s, 6 s (CPU here, 2 cores, load ~7; ~16 s loop CPU per 3 s robot-run):
fell at 3.22 s with the real limits and at 3.24 s with 3x limits (the trajectories agree to
3 digits until 2.8 s), so saturation does not break it. The ALIP prediction holds: L_x at
touch-down predicted from phase 0.3 / 0.6 / 0.85 of the step that starts at 2.0 s was 4.61 /
4.99 / 4.93 kg m^2/s, measured 4.75. The first fault is the stance foot turning in yaw on
the floor: 0.14 rad in that step (<= 0.05 rad in every step before), with a floor yaw moment
on the foot of up to 41 N m (24-29 N m at 1.0-1.5 m/s) against the ~mu N 0.08 m = 18-25 N m
that two capsule contacts hold; the pelvis yaw follows (0.06 -> 0.22 -> 0.56 rad peak per
step), then the swing leg roll error and the lateral footstep error (2 -> 7 -> 19 cm).
The moment follows the swing foot's forward acceleration (+ in the first third of the step,
- in the last, sign by stance side): the swing leg's angular momentum about z.

Noisy starts (session 6): ``--init-noise 0.01 --seed S --seeds N`` (or ``--robot-seeds``) draw
the home-pose joint noise exactly as ``CassieEnv.reset`` does for env seed ``1000 S + b`` (robot
b, speeds repeated N times: walk_sweep's robots), the controller starts from that state, and
``--accel A`` ramps each speed at A m/s^2 (walk_sweep's ``accel``). ``vy_step_max`` /
``vy_step_rms``: the step-mean lateral CoM velocity after ``--settle`` (~0 for a P2 gait; a
lateral weave shows here first). The MJX sweep's failing PD start (1.0 m/s, seed 1: fell at
4.5 s in MJX) did not fall here in 6 s (MJX float32 and the C solver part ways), but weaved the
same way from the same first fault: step-mean v_y +-0.6 m/s with a ~3.7 s period (both plants;
``WalkingConfig.speed_integral_lateral_gain``).
"""

from __future__ import annotations

import argparse
import json
import resource
import time

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from bttamp.config import parse_override
from bttamp.control import (
    WalkCommand,
    WalkingConfig,
    cassie_indices,
    cassie_kinematics,
    make_walking_controller,
    state_data,
)
from bttamp.sim import cassie_constants as names
from bttamp.sim.cassie_model import build_model


def _walking_overrides(items) -> dict:
    """``--set key=value`` items as WalkingConfig keywords, parsed by
    :func:`bttamp.config.parse_override` (YAML values; lists become tuples)."""
    out = {}
    for item in items or []:
        path, value = parse_override(item)
        if len(path) != 1:
            raise SystemExit(f"--set {item!r}: WalkingConfig keys are not dotted")
        out[path[0]] = tuple(value) if isinstance(value, list) else value
    return out


def reset_noise(model: mujoco.MjModel, seed: int, scale: float) -> np.ndarray:
    """(nq - 7,) the joint noise ``CassieEnv.reset`` adds to the home pose for env seed
    ``seed`` (``jax.random.PRNGKey(seed)`` split in 4, the first key, uniform in [-1, 1])."""
    k_q = jax.random.split(jax.random.PRNGKey(np.uint32(seed)), 4)[0]
    u = jax.random.uniform(k_q, (model.nq - 7,), minval=-1.0, maxval=1.0)
    return scale * np.asarray(u, np.float64)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--speeds", type=float, nargs="+", default=[1.0, 1.5, 2.0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--ramp", type=float, default=2.0, help="s to full speed (see --accel)")
    ap.add_argument(
        "--accel", type=float, default=None,
        help="m/s^2: ramp each speed at this rate (walk_sweep's accel), instead of --ramp",
    )  # fmt: skip
    ap.add_argument(
        "--init-noise", type=float, default=0.0,
        help="rad, uniform joint noise on the home pose, drawn as CassieEnv.reset does",
    )  # fmt: skip
    ap.add_argument(
        "--seed", type=int, default=0,
        help="experiment seed: robot b (speeds repeated --seeds times) starts from env seed "
        "1000 seed + b, as walk_sweep",
    )  # fmt: skip
    ap.add_argument("--seeds", type=int, default=1, help="robots per speed (walk_sweep seeds)")
    ap.add_argument(
        "--robot-seeds", type=int, nargs="+", default=None,
        help="explicit env seed per robot (one per --speeds entry; --seeds 1)",
    )  # fmt: skip
    ap.add_argument("--settle", type=float, default=4.0)
    ap.add_argument("--substeps", type=int, default=1)  # physics steps per control tick
    ap.add_argument("--law", default="passivity")
    ap.add_argument("--set", nargs="*", help="WalkingConfig overrides key=value")
    ap.add_argument("--out", default=None, help="JSON file for the summary")
    ap.add_argument("--log", default=None, help="npz file for the per-tick log")
    ap.add_argument(
        "--contacts",
        action="store_true",
        help="log per-foot contact count, normal force, yaw moment",
    )
    ap.add_argument("--foot-condim", type=int, default=None, help="plant only: foot condim")
    ap.add_argument("--foot-torsion", type=float, default=None, help="plant: torsional mu, m")
    ap.add_argument("--cone", default=None, help="plant only: pyramidal / elliptic")
    ap.add_argument(
        "--torque-scale",
        type=float,
        default=1.0,
        help="plant only: motor limits times this (diagnostic: does saturation break it?)",
    )
    args = ap.parse_args()

    model = build_model()
    for g in cassie_indices(model).foot_geom:  # plant-only contact edits (diagnostics)
        if args.foot_condim is not None:
            model.geom_condim[g] = args.foot_condim
        if args.foot_torsion is not None:
            model.geom_friction[g, 1] = args.foot_torsion
    if args.cone == "elliptic":
        model.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    wide = build_model()
    wide.actuator_ctrlrange[:] = np.array([-1e6, 1e6])
    lo, hi = model.actuator_ctrlrange.T.astype(np.float32)
    lo, hi = lo * args.torque_scale, hi * args.torque_scale  # saturation counts at these
    config = WalkingConfig.for_law(args.law, footstep="alip", **_walking_overrides(args.set))
    dt = args.substeps * model.opt.timestep
    mx = mjx.put_model(wide)
    ctl = make_walking_controller(wide, mx, config, dt)
    d0 = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d0, model.key(names.HOME_KEY).id)
    mujoco.mj_forward(model, d0)
    dx0 = mjx.put_data(model, d0)
    speeds = np.repeat(np.asarray(args.speeds, np.float32), args.seeds)
    if args.robot_seeds is not None:
        if args.seeds != 1 or len(args.robot_seeds) != len(args.speeds):
            raise SystemExit("--robot-seeds: one seed per --speeds entry, with --seeds 1")
        env_seeds = np.asarray(args.robot_seeds, np.int64)
    else:
        env_seeds = 1000 * args.seed + np.arange(len(speeds))
    if args.accel is not None:
        ramps = np.maximum(speeds / args.accel, 0.0).astype(np.float64)
    else:
        ramps = np.full(len(speeds), args.ramp, np.float64)

    def tick(cs, qpos, qvel, t, vx):
        dx = state_data(mx, dx0, qpos, qvel, t)
        raw, cs = ctl.step(cs, dx, WalkCommand(jnp.stack([vx, 0.0]), jnp.zeros(())))
        kin = cassie_kinematics(ctl.indices, dx)
        # Lateral/sagittal ALIP state about the stance contact (world frame, heading 0):
        # CoM minus stance foot point and the angular momentum about that point.
        rel = kin.com - kin.foot_pos[cs.stance]
        ang = kin.ang_mom_com + ctl.indices.mass * jnp.cross(rel, kin.com_vel)
        return raw, cs, kin.com_vel, kin.foot_axis, (rel, ang, kin.foot_pos, cs.target)

    vtick = jax.jit(jax.vmap(tick))
    nb = len(speeds)
    ds = [mujoco.MjData(model) for _ in range(nb)]
    for d, seed in zip(ds, env_seeds, strict=True):
        mujoco.mj_resetDataKeyframe(model, d, model.key(names.HOME_KEY).id)
        d.qpos[7:] += reset_noise(model, int(seed), args.init_noise)
        mujoco.mj_forward(model, d)
    f32 = lambda x: jnp.asarray(np.asarray(x), jnp.float32)  # noqa: E731
    vinit = jax.jit(jax.vmap(lambda q, v: ctl.init(state_data(mx, dx0, q, v, jnp.zeros(())))))
    cs = vinit(f32([d.qpos for d in ds]), f32([d.qvel for d in ds]))
    n = int(round(args.seconds / dt))
    alive = np.ones(nb, bool)
    fall_t = np.full(nb, np.nan)
    sat = np.zeros((nb, model.nu), np.int64)
    keys = (
        "t",
        "vx",
        "raw",
        "stance",
        "step",
        "td_pos",
        "td_target",
        "t_step",
        "height",
        "y",
        "y_des",
        "vy",
        "foot_yaw",
    )
    log = {k: [] for k in keys}
    foot_geoms = [int(g) for g in ctl.indices.foot_geom]
    if args.contacts:
        log.update(ncon=[], fn=[], myaw=[])
    log["pelvis_yaw"] = []
    log.update(com_rel=[], ang_st=[], foot_pos=[], target=[])
    force6 = np.zeros(6)
    c0, w0 = time.process_time(), time.time()
    for i in range(n):
        t = ds[0].time
        vx = (np.clip(t / np.maximum(ramps, 1e-9), 0.0, 1.0) * speeds).astype(np.float32)
        qpos = np.stack([d.qpos for d in ds]).astype(np.float32)
        qvel = np.stack([d.qvel for d in ds]).astype(np.float32)
        raw, cs, com_vel, foot_axis, extra = vtick(cs, qpos, qvel, jnp.full(nb, t, jnp.float32), vx)
        for k, v in zip(("com_rel", "ang_st", "foot_pos", "target"), extra, strict=True):
            log[k].append(np.asarray(v))
        raw = np.asarray(raw)
        ctrl = np.clip(raw, lo, hi)
        sat += alive[:, None] & ((raw < lo) | (raw > hi))
        for b, d in enumerate(ds):
            if alive[b]:
                d.ctrl[:] = ctrl[b]
                mujoco.mj_step(model, d, nstep=args.substeps)
                if d.qpos[2] < 0.55 or not np.isfinite(d.qpos).all():
                    alive[b] = False
                    fall_t[b] = d.time
        if i == 0:
            c0, w0 = time.process_time(), time.time()  # after compile
        if args.contacts:  # per foot: contacts, total normal force (N), yaw moment (N m)
            ncon, fn, myaw = np.zeros((nb, 2)), np.zeros((nb, 2)), np.zeros((nb, 2))
            for b, d in enumerate(ds):
                for j in range(d.ncon):
                    con = d.contact[j]
                    side = [k for k, g in enumerate(foot_geoms) if g in (con.geom1, con.geom2)]
                    if not side:
                        continue
                    mujoco.mj_contactForce(model, d, j, force6)
                    frame = con.frame.reshape(3, 3)
                    f_w = frame.T @ force6[:3]  # on geom2 (floor is geom1: on the foot)
                    if con.geom1 in foot_geoms:
                        f_w = -f_w
                    r = con.pos - d.geom_xpos[foot_geoms[side[0]]]
                    ncon[b, side[0]] += 1
                    fn[b, side[0]] += f_w[2]
                    myaw[b, side[0]] += r[0] * f_w[1] - r[1] * f_w[0]
            log["ncon"].append(ncon)
            log["fn"].append(fn)
            log["myaw"].append(myaw)
        log["pelvis_yaw"].append(
            np.array([np.arctan2(2 * (d.qpos[3] * d.qpos[6] + d.qpos[4] * d.qpos[5]),
                                 1 - 2 * (d.qpos[5] ** 2 + d.qpos[6] ** 2)) for d in ds])
        )  # fmt: skip
        for k, v in zip(
            keys,
            (t, np.asarray(com_vel)[:, 0], raw, np.asarray(cs.stance), np.asarray(cs.step_count),
             np.asarray(cs.td_pos), np.asarray(cs.td_target), np.asarray(cs.t_step),
             np.array([d.qpos[2] for d in ds]), np.asarray(cs.outputs),
             np.asarray(cs.outputs_des), np.asarray(com_vel)[:, 1],
             np.arctan2(np.asarray(foot_axis)[..., 1], np.asarray(foot_axis)[..., 0])),
            strict=True,
        ):  # fmt: skip
            log[k].append(v)
        if not alive.any():
            break
    cpu, wall = time.process_time() - c0, time.time() - w0
    L = {k: np.asarray(v) for k, v in log.items()}
    names_m = [model.actuator(i).name for i in range(model.nu)]
    lim = hi.astype(np.float64)
    rows = []
    for b, v in enumerate(speeds):
        end = len(L["t"]) if alive[b] else int(np.searchsorted(L["t"], fall_t[b]))
        tt = L["t"][:end]
        late = tt > args.settle
        vxb = L["vx"][:end, b]
        step = L["step"][:end, b]
        new = np.flatnonzero(np.diff(step) > 0) + 1
        new_late = new[tt[new] > args.settle]
        err = np.linalg.norm(L["td_pos"][new_late, b, :2] - L["td_target"][new_late, b, :2], axis=1)
        ptv = [np.ptp(vxb[a:c]) for a, c in zip(new_late[:-1], new_late[1:], strict=True)]
        # Lateral weave: the step-mean lateral CoM velocity (a P2 gait has ~0 in every step).
        vyb = L["vy"][:end, b]
        vy_step = [vyb[a:c].mean() for a, c in zip(new_late[:-1], new_late[1:], strict=True)]
        # Overshoot after the ramp: the largest step-mean v_x minus the command, whole run.
        vx_step = [vxb[a:c].mean() for a, c in zip(new[:-1], new[1:], strict=True)]
        tstep = L["t_step"][new_late - 1, b] if new_late.size else np.array([np.nan])
        ratio = np.abs(L["raw"][:end, b]) / lim
        rows.append(
            dict(
                speed=float(v),
                seed=int(env_seeds[b]),
                fell_at=None if alive[b] else float(fall_t[b]),
                duration=float(tt[-1]) if tt.size else 0.0,
                mean_speed=float(vxb[late].mean()) if late.any() else None,
                footstep_median_cm=float(np.median(err) * 100) if err.size else None,
                footstep_max_cm=float(err.max() * 100) if err.size else None,
                step_time=float(np.mean(tstep)),
                steps=int(step[-1]) if step.size else 0,
                ptv=float(np.median(ptv)) if ptv else None,
                vx_step_overshoot=float(np.max(vx_step) - v) if vx_step else None,
                vy_step_max=float(np.max(np.abs(vy_step))) if vy_step else None,
                vy_step_rms=float(np.sqrt(np.mean(np.square(vy_step)))) if vy_step else None,
                sat={nm: int(s) for nm, s in zip(names_m, sat[b], strict=True) if s},
                demand_p99={
                    nm: round(float(np.percentile(r, 99)), 2)
                    for nm, r in zip(names_m, ratio.T, strict=True)
                },  # fmt: skip
            )
        )
    ru = resource.getrusage(resource.RUSAGE_SELF)
    summary = dict(
        config={k: v for k, v in vars(config).items()},
        law=args.law,
        substeps=args.substeps,
        init_noise=args.init_noise,
        accel=args.accel,
        ramp=None if args.accel is not None else args.ramp,
        plant=dict(
            foot_condim=args.foot_condim,
            foot_torsion=args.foot_torsion,
            cone=args.cone,
            torque_scale=args.torque_scale,
        ),
        loop_cpu_s=cpu,
        loop_wall_s=wall,
        process_cpu_s=ru.ru_utime + ru.ru_stime,
        rows=rows,
    )
    print(json.dumps(summary, indent=1, default=str))
    if args.out:
        with open(args.out, "w") as f:
            json.dump(summary, f, indent=1, default=str)
    if args.log:
        np.savez_compressed(args.log, speeds=speeds, **L)


if __name__ == "__main__":
    main()
