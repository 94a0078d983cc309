"""Second refinement stage of the TO-feasibility table (issue 12, Deliver 4): every feasible
OWS primitive is tracked in batched MJX by the walking controller; transitions the robot
cannot track are removed.

"Track" here, concretely (one OWS = one step of the swing foot w, thesis §3.3.6):

1. **Start**: the full menagerie Cassie (``bttamp.sim.CassieEnv``: springs, rods and the
   foot-crank linkage, contacts) is put in the primitive's initial apex state: its rigid TO
   coordinates (ZYX-Euler base, leg joints) at the first stage point mapped onto the full
   model (``to_full_state``: free-joint quaternion and body-frame angular velocity, springs
   at rest, the passive rod / crank / plantar-rod coordinates and rates solved from the four
   ``connect`` equalities with C MuJoCo).
2. **Follow**: ``bttamp.control.make_walking_controller`` (public API only). Until the
   first touch-down its footstep planner is frozen from phase 0 (``WalkingConfig.
   freeze_phase = 0``), so the swing foot w aims at the primitive's foot placement
   (``target``: the capsule centre of the landing foot at the primitive's touch-down) over
   the primitive's domain-1 duration T0; after it, the unmodified controller (ALIP footstep)
   lifts s for the next step, of period 2 T1 (domain 2 ends at the apex, about half of that
   step). Heading command 0, velocity command the end keyframe's.
3. **Verdict** (``track_verdict``) at the primitive's end time T0 + T1: not fallen (the
   environment's health flags) and finite, exactly one touch-down so far with the swing foot
   now in stance, the touch-down point within ``foot_tol`` of the target (horizontal), and
   the end apex state - CoM position relative to the new stance-foot capsule centre and CoM
   velocity, (x, y) - within one cell width of the target keyframe per axis (the
   phase-space cells' margins, ``CandidateSpec`` sag/lat pos/vel margins).

The module needs numpy, mujoco, jax and ``bttamp.control`` / ``bttamp.sim`` only (no casadi),
so the MJX stage runs on a GPU node whose wheels have no casadi: ``tracking_inputs`` (host,
C MuJoCo) writes a small npz and ``track_primitives`` (MJX, vmapped over primitives) reads
it; ``benchmarks/trajopt_track.py`` loads this file without importing ``bttamp.trajopt``.

Measured (session 3, CPU here, 2 cores at load ~20; the first two primitives of the session-2
library, PD law): the rollout runs (one touch-down each, not fallen, lateral CoM within
1 cm of the target, touch-down 3-6 cm short of the target), but neither is tracked: at the end
apex the CoM is 0.35-0.38 m past the new stance foot at 1.7-1.8 m/s against the primitive's
0 m and 0.5 m/s (the robot pitches forward, CoM height 0.80-0.82 m against 0.88 m), with the
gait's or the primitive's hip/CoM heights alike. These primitives start with the swing foot
0.39 m high and 0.54 m ahead of the stance foot (median over the 671 re-checked primitives:
0.52 m high): the OWS keyframes fix the CoM state and the foot placement only, so the apex
swing-foot state is whatever the feasible (not optimal) IPOPT stop left. 130-140 CPU s, almost
all XLA compile (15-21 min wall at that load); the GPU command is in
``benchmarks/trajopt_track.py``.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

__all__ = ["TrackConfig", "to_full_state", "tracking_inputs", "track_primitives"]
__all__ += ["track_verdict", "euler_zyx_quat"]

# rigid-model foot capsule ends (bttamp.trajopt._cassie_model.FOOT_TOE / FOOT_HEEL); copied
# so that this module does not import the casadi side of the package (tests check equality)
FOOT_TOE = (-0.052821, 0.092622, 0.0)
FOOT_HEEL = (0.069746, -0.010224, 0.0)
LEGS = ("left", "right")


@dataclasses.dataclass(frozen=True)
class TrackConfig:
    """Tolerances of the tracking verdict (SI units)."""

    foot_tol: float = 0.05  # m, horizontal touch-down error against the primitive's target
    pos_tol: tuple[float, float] = (0.04, 0.02)  # m, end CoM (x, y) rel. stance foot: the
    # sagittal / lateral position cell widths (CandidateSpec.sag/lat_pos_margin)
    vel_tol: tuple[float, float] = (0.1, 0.12)  # m/s, end CoM velocity (x, y): the velocity
    # cell widths (CandidateSpec.sag/lat_vel_margin)


# ------------------------------------------------------------------ TO state -> full model
def euler_zyx_quat(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """(w, x, y, z) of R = Rz(yaw) Ry(pitch) Rx(roll) (the TO model's base hinges, in order)."""
    out = np.zeros(4)
    q = np.zeros(4)
    mujoco.mju_axisAngle2Quat(out, np.array([0.0, 0.0, 1.0]), yaw)
    mujoco.mju_axisAngle2Quat(q, np.array([0.0, 1.0, 0.0]), pitch)
    mujoco.mju_mulQuat(out, out.copy(), q)
    mujoco.mju_axisAngle2Quat(q, np.array([1.0, 0.0, 0.0]), roll)
    mujoco.mju_mulQuat(out, out.copy(), q)
    return out


def _rot(axis: int, a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def _kin(m: mujoco.MjModel, d: mujoco.MjData, qpos: np.ndarray) -> None:
    """Positions and the quantities ``mj_jac`` reads (cdof, subtree CoMs) at ``qpos``."""
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)


def _connect_rows(m: mujoco.MjModel, d: mujoco.MjData):
    """Residuals (3 per connect equality, world, m) and their (3 k, nv) Jacobian."""
    res, jac = [], []
    for e in range(m.neq):
        if m.eq_type[e] != mujoco.mjtEq.mjEQ_CONNECT:
            continue
        pts = []
        for body, local in (
            (m.eq_obj1id[e], m.eq_data[e, 0:3]),
            (m.eq_obj2id[e], m.eq_data[e, 3:6]),
        ):
            p = d.xpos[body] + d.xmat[body].reshape(3, 3) @ local
            J = np.zeros((3, m.nv))
            mujoco.mj_jac(m, d, J, None, p, body)
            pts.append((p, J))
        res.append(pts[0][0] - pts[1][0])
        jac.append(pts[0][1] - pts[1][1])
    return np.concatenate(res), np.vstack(jac)


def to_full_state(
    full: mujoco.MjModel, to_joints: tuple[str, ...], q: np.ndarray, v: np.ndarray,
    iters: int = 60,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The full model's (qpos (nq,), qvel (nv,)) for rigid TO coordinates (q, v).

    ``to_joints``: the TO model's joint names in coordinate order (``tree.joint_names``: base
    x, y, z, yaw, pitch, roll, then leg hinges, 1 coordinate each). Leg hinges map by name;
    springs (joints absent from the TO model among hinges with stiffness) stay at 0; the
    remaining joints (achilles-rod balls, foot crank, plantar rod) are solved so that every
    ``connect`` equality holds (Gauss-Newton on their coordinates, then least squares for
    their rates with J_eq qvel = 0). Raises ValueError naming the joint when a TO joint is
    missing from ``full``, or when the equalities cannot be closed (residual > 1e-6 m).
    """
    q, v = np.asarray(q, float), np.asarray(v, float)
    d = mujoco.MjData(full)
    qpos, qvel = full.qpos0.copy(), np.zeros(full.nv)
    base = {n: i for i, n in enumerate(to_joints) if n.startswith("base-")}
    qpos[0:3] = q[[base["base-x"], base["base-y"], base["base-z"]]]
    yaw, pitch, roll = (q[base[f"base-{k}"]] for k in ("yaw", "pitch", "roll"))
    qpos[3:7] = euler_zyx_quat(yaw, pitch, roll)
    Rz, Ry, Rx = _rot(2, yaw), _rot(1, pitch), _rot(0, roll)
    rates = v[[base["base-yaw"], base["base-pitch"], base["base-roll"]]]
    w_world = rates[0] * np.array([0, 0, 1.0]) + rates[1] * (Rz @ [0, 1.0, 0])
    w_world = w_world + rates[2] * (Rz @ Ry @ [1.0, 0, 0])
    qvel[0:3] = v[[base["base-x"], base["base-y"], base["base-z"]]]
    qvel[3:6] = (Rz @ Ry @ Rx).T @ w_world  # free joint: body-frame angular velocity
    mapped = np.zeros(full.nv, bool)
    mapped[0:6] = True
    for i, name in enumerate(to_joints):
        if name in base:
            continue
        jid = mujoco.mj_name2id(full, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise ValueError(f"to_full_state: TO joint {name!r} is not in the full model")
        qpos[full.jnt_qposadr[jid]], qvel[full.jnt_dofadr[jid]] = q[i], v[i]
        mapped[full.jnt_dofadr[jid]] = True
    free = np.zeros(full.nv, bool)  # coordinates closed by the equalities
    for j in range(full.njnt):
        dof, name = full.jnt_dofadr[j], full.joint(j).name
        if mapped[dof] or full.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            continue
        if full.jnt_stiffness[j] > 0:  # springs: rigid at rest in the TO model
            qpos[full.jnt_qposadr[j]] = full.qpos_spring[full.jnt_qposadr[j]]
            continue
        n = 3 if full.jnt_type[j] == mujoco.mjtJoint.mjJNT_BALL else 1
        free[dof : dof + n] = True
        del name
    _kin(full, d, qpos)
    r, J = _connect_rows(full, d)
    for _ in range(iters):  # Gauss-Newton with step halving (the rods' balls are nonlinear)
        if np.abs(r).max() < 1e-11:
            break
        dq = np.zeros(full.nv)
        dq[free] = -np.linalg.lstsq(J[:, free], r, rcond=None)[0]
        for alpha in 0.5 ** np.arange(12):
            trial = qpos.copy()
            mujoco.mj_integratePos(full, trial, dq, alpha)
            _kin(full, d, trial)
            r2, J2 = _connect_rows(full, d)
            if r2 @ r2 < r @ r:
                qpos, r, J = trial, r2, J2
                break
        else:
            break
    _kin(full, d, qpos)
    r, J = _connect_rows(full, d)
    if np.abs(r).max() > 1e-6:
        raise ValueError(f"to_full_state: connect equalities left open by {np.abs(r).max():.3g} m "
                         "(the TO loops do not close in the full model)")  # fmt: skip
    qvel[free] = -np.linalg.lstsq(J[:, free], J[:, ~free] @ qvel[~free], rcond=None)[0]
    return qpos, qvel


def _foot_centre(m: mujoco.MjModel, d: mujoco.MjData, leg: str) -> np.ndarray:
    b = m.body(f"{leg}-foot").id
    local = 0.5 * (np.asarray(FOOT_TOE) + np.asarray(FOOT_HEEL))
    return d.xpos[b] + d.xmat[b].reshape(3, 3) @ local


def tracking_inputs(lib, keep: np.ndarray, full: mujoco.MjModel, to_joints) -> dict:
    """Per kept primitive, what ``track_primitives`` needs (host side, C MuJoCo).

    Args:
      lib: a ``GaitLibrary`` (q, v at the stage points, durations, params, stance).
      keep: (n,) bool, the primitives to track (e.g. solver-feasible and re-check passed).
      full: the simulation model (``CassieEnv(...).mj_model``).
      to_joints: the TO model's joint names in coordinate order.

    Returns ``{"row": (k,) library rows, "qpos": (k, nq), "qvel": (k, nv), "stance": (k,) 0/1,
    "target": (k, 3) m world landing capsule centre, "durations": (k, 2) s, "end_pos": (k, 2)
    m CoM rel. new stance foot centre, "end_vel": (k, 2) m/s, "start_foot": (k, 3) m swing foot
    capsule centre at the start}`` (numpy arrays, savable with ``np.savez``).
    """
    rows = np.flatnonzero(np.asarray(keep, bool))
    d = mujoco.MjData(full)
    out = {k: [] for k in ("qpos", "qvel", "target", "start_foot")}
    for i in rows:
        qpos, qvel = to_full_state(full, to_joints, lib.q[i, 0, :, 0], lib.v[i, 0, :, 0])
        out["qpos"].append(qpos)
        out["qvel"].append(qvel)
        swing = LEGS[1 - int(lib.stance[i])]
        d.qpos[:] = qpos
        mujoco.mj_kinematics(full, d)
        out["start_foot"].append(_foot_centre(full, d, swing))
        land, _ = to_full_state(full, to_joints, lib.q[i, 0, :, -1], lib.v[i, 0, :, -1])
        d.qpos[:] = land
        mujoco.mj_kinematics(full, d)
        out["target"].append(_foot_centre(full, d, swing))
    res = {k: np.array(v, float).reshape(len(rows), -1) for k, v in out.items()}
    res.update(
        row=rows, stance=np.asarray(lib.stance)[rows].astype(np.int32),
        durations=np.asarray(lib.durations)[rows].astype(float),
        end_pos=np.asarray(lib.params)[rows, 4:6].astype(float),
        end_vel=np.asarray(lib.params)[rows, 6:8].astype(float),
    )  # fmt: skip
    return res


# ------------------------------------------------------------------ verdict (pure numpy)
def track_verdict(end: dict, inputs: dict, config: TrackConfig | None = None) -> dict:
    """Per primitive, whether the walking controller tracked it (module docstring, step 3).

    Args:
      end: arrays at each primitive's end time, leading axis k: ``fallen`` (bool, sticky),
        ``ok`` (bool: finite, not frozen), ``step_count`` (int), ``stance`` (0/1),
        ``td_pos`` (k, 3) m first touch-down point, ``com`` (k, 3) m, ``com_vel`` (k, 3) m/s,
        ``stance_foot`` (k, 3) m capsule centre of the stance foot.
      inputs: ``tracking_inputs`` (``stance``, ``target``, ``end_pos``, ``end_vel``).

    Returns ``{"tracked": (k,) bool, "reason": (k,) str, "foot_err": m, "pos_err": (k, 2) m,
    "vel_err": (k, 2) m/s}``; ``reason`` names the first failed test ("" when tracked).
    """
    c = TrackConfig() if config is None else config
    f = {k: np.asarray(v) for k, v in end.items()}
    swing = 1 - np.asarray(inputs["stance"])
    foot_err = np.linalg.norm(f["td_pos"][:, :2] - np.asarray(inputs["target"])[:, :2], axis=1)
    pos_err = f["com"][:, :2] - f["stance_foot"][:, :2] - np.asarray(inputs["end_pos"])
    vel_err = f["com_vel"][:, :2] - np.asarray(inputs["end_vel"])
    tests = [
        ("fell", ~f["fallen"].astype(bool)),
        ("diverged", f["ok"].astype(bool)),
        ("no single touch-down", (f["step_count"] == 1) & (f["stance"] == swing)),
        ("touch-down off target", foot_err <= c.foot_tol),
        ("end CoM position off the cell", np.all(np.abs(pos_err) <= np.asarray(c.pos_tol), 1)),
        ("end CoM velocity off the cell", np.all(np.abs(vel_err) <= np.asarray(c.vel_tol), 1)),
    ]
    tracked = np.ones(len(foot_err), bool)
    reason = np.full(len(foot_err), "", dtype=object)
    for name, ok in tests:
        reason[tracked & ~ok] = name
        tracked &= ok
    return {"tracked": tracked, "reason": reason.astype(str), "foot_err": foot_err,
            "pos_err": pos_err, "vel_err": vel_err}  # fmt: skip


# ------------------------------------------------------------------ MJX stage
def track_primitives(
    inputs: dict, env=None, walking=None, batch: int = 0, match_height: bool = True
) -> dict:
    """Tracks every primitive of ``inputs`` in batched MJX; returns the ``end`` dict of
    ``track_verdict`` (numpy, leading axis k; ``td_pos`` is the *first* touch-down point, NaN
    if none) plus ``time`` (k,) s of each end record and ``last_td`` (k, 3) m, the latest.

    Two controllers of ``bttamp.control.make_walking_controller`` share the state: until the
    first touch-down, one with its footstep frozen (``freeze_phase = 0``) whose target and
    first-step duration are the primitive's (swing foot w to the foot placement in T0); after
    it, the unmodified one (ALIP footstep for the next swing of s, commanded the end
    keyframe's velocity). Both use ``step_period = 2 T1``: domain 2 ends at the apex, about
    half of the next step, so s is mid-swing at the end time T0 + T1.

    Args:
      inputs: ``tracking_inputs`` (e.g. loaded from its npz).
      env: a ``bttamp.sim.CassieEnv`` (default: its default config, 2 kHz control).
      walking: base ``bttamp.control.WalkingConfig`` (default: PD law).
      batch: primitives per vmapped call (0: all at once).
      match_height: the controller's ``hip_height`` and ``com_height`` are the primitive's at
        its start (stance hip and CoM above the stance foot) instead of the walking gait's
        0.87 / 0.85 m (the TO apex keeps the CoM at 0.89 m: crouching to 0.87 m hip height
        would turn height into forward speed).
    """
    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    from bttamp.control import (
        WalkCommand,
        WalkingConfig,
        cassie_kinematics,
        make_walking_controller,
    )
    from bttamp.sim.cassie import CassieEnv

    env = CassieEnv() if env is None else env
    base = WalkingConfig() if walking is None else walking
    dt = env.dt
    k = len(inputs["row"])
    T = np.asarray(inputs["durations"], float)
    n_ticks = int(np.ceil(T.sum(axis=1).max() / dt)) + 1
    end_tick = np.round(T.sum(axis=1) / dt).astype(np.int32)
    state0 = env.reset(jax.random.PRNGKey(0))
    idx = make_walking_controller(env.mj_model, env.sys, base, dt).indices

    def one(qpos, qvel, stance, target, durations, end_vel, end_tick):
        data = mjx.forward(env.sys, state0.pipeline_state.data.replace(qpos=qpos, qvel=qvel))
        kin = cassie_kinematics(idx, data)
        foot_z = kin.foot_pos[stance, 2]
        cfg = dataclasses.replace(
            base,
            step_period=2.0 * durations[1],
            step_period_slope=0.0,  # T is the primitive's, not speed-scheduled
            hip_height=kin.hip_pos[stance, 2] - foot_z if match_height else base.hip_height,
            com_height=kin.com[2] - foot_z if match_height else base.com_height,
        )
        follow = make_walking_controller(
            env.mj_model, env.sys, dataclasses.replace(cfg, freeze_phase=0.0), dt
        )
        free = make_walking_controller(env.mj_model, env.sys, cfg, dt)
        sim = state0.pipeline_state.replace(data=data)
        ws = follow.init(data, 0)._replace(stance=stance, duration=durations[0], target=target)
        ws = ws._replace(swing_start=kin.foot_pos[1 - stance])
        cmd = WalkCommand(velocity=end_vel.astype(jnp.float32), heading=jnp.zeros(()))
        st = state0.replace(pipeline_state=sim)

        def record(st, ws, first_td):
            d = st.pipeline_state.data
            kin = cassie_kinematics(idx, d)
            return dict(
                fallen=st.pipeline_state.health.fallen, ok=~st.pipeline_state.health.frozen,
                step_count=ws.step_count, stance=ws.stance, td_pos=first_td, com=kin.com,
                com_vel=kin.com_vel, stance_foot=kin.foot_pos[ws.stance],
                time=st.pipeline_state.time, last_td=ws.td_pos,
            )  # fmt: skip

        def tick(carry, t):
            st, ws, first_td, rec = carry
            d = st.pipeline_state.data
            u1, ws1 = follow.step(ws, d, cmd)
            u2, ws2 = free.step(ws, d, cmd)
            before = ws.step_count == 0
            u = jnp.where(before, u1, u2)
            ws = jax.tree.map(lambda a, b: jnp.where(before, a, b), ws1, ws2)
            first_td = jnp.where(before & (ws.step_count == 1), ws.td_pos, first_td)
            st = env.step(st, u)
            now = record(st, ws, first_td)
            rec = jax.tree.map(lambda a, b: jnp.where(t + 1 == end_tick, a, b), now, rec)
            return (st, ws, first_td, rec), None

        nan3 = jnp.full(3, jnp.nan, jnp.float32)
        rec0 = record(st, ws, nan3)
        (_, _, first_td, rec), _ = jax.lax.scan(tick, (st, ws, nan3, rec0), jnp.arange(n_ticks))
        return rec

    run = jax.jit(jax.vmap(one))
    args = (inputs["qpos"], inputs["qvel"], inputs["stance"], inputs["target"], T,
            inputs["end_vel"], end_tick)  # fmt: skip
    args = [jnp.asarray(a, jnp.int32 if np.asarray(a).dtype.kind == "i" else jnp.float32)
            for a in args]  # fmt: skip
    size = k if batch <= 0 else batch
    parts = []
    for s in range(0, k, size):
        sl = [a[s : s + size] for a in args]
        n = sl[0].shape[0]
        if n < size:  # pad the last batch (one compile)
            sl = [jnp.concatenate([a, jnp.repeat(a[-1:], size - n, 0)]) for a in sl]
        parts.append(jax.tree.map(lambda x, n=n: np.asarray(x)[:n], run(*sl)))
    return {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
