"""Thesis Fig. 4.2-4.4: RIEKF against dead reckoning, low-passed kinematics and a QEKF on Cassie.

The estimators consume a :class:`bttamp.estimation.ProprioLog` (IMU, encoders, contact flags,
ground truth) written by a rollout. Until the walking controllers exist (issue 7) the rollout is
``held_stepping``: C-MuJoCo Cassie whose pelvis is *carried* by a virtual spring-damper (an
external wrench, like a gantry) along a straight path at ``speed`` with lateral sway and small
attitude oscillations, while joint PD servos make the legs step alternately (0.4 s steps). The
feet really touch down, carry most of the weight (the holder takes the rest) and lift off, so
contact switches, impacts and foot rolling are real physics; the balance is not the robot's.
``motion: walking`` is the hook for the walking rollout of issue 7 (47 s at 0.45 m/s).
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pydantic
from scipy.spatial.transform import Rotation

from bttamp.config import ExperimentConfig, Section
from bttamp.estimation import (
    ProprioLog,
    Qekf,
    Vn100,
    cassie_leg_chain,
    dead_reckoning,
    filter_noise,
    finite_difference,
    integrate_position,
    kinematic_velocity,
    log_inputs,
    low_pass,
    riekf_init,
    riekf_run,
)
from bttamp.results import RunDir

__all__ = ["Config", "held_stepping", "run"]

_VN = Vn100()
MOTIONS = {
    "held_stepping": "Cassie carried at {speed} m/s, legs stepping (C MuJoCo; not walking)",
    "walking": "Cassie walking at {speed} m/s (issue 7 controller)",
}


class ImuSection(Section):
    """Simulated IMU; defaults are the VN-100 figures (bttamp.estimation.Vn100)."""

    rate_hz: float = pydantic.Field(_VN.rate_hz, gt=0)  # Hz
    gyro_density: float = pydantic.Field(_VN.gyro_density, ge=0)  # rad/s/sqrt(Hz)
    accel_density: float = pydantic.Field(_VN.accel_density, ge=0)  # m/s^2/sqrt(Hz)
    gyro_bias: float = pydantic.Field(_VN.gyro_bias, ge=0)  # rad/s, turn-on std and stability
    accel_bias: float = pydantic.Field(_VN.accel_bias, ge=0)  # m/s^2
    bias_time: float = pydantic.Field(_VN.bias_time, gt=0)  # s, random walk reaches stability
    encoder_std: float = pydantic.Field(2e-4, ge=0)  # rad (menagerie's shin/tarsus noise)

    def vn100(self) -> Vn100:
        fields = {f.name for f in dataclasses.fields(Vn100)}
        return Vn100(**{k: v for k, v in self.model_dump().items() if k in fields})


class FilterSection(Section):
    """Estimator tuning (filter noise = simulated IMU noise times ``imu_scale``)."""

    contact_noise: float = pydantic.Field(0.05, gt=0)  # m/s/sqrt(Hz), foot slip/roll
    imu_scale: float = pydantic.Field(3.0, gt=0)  # inflation of the IMU densities
    bias_scale: float = pydantic.Field(1.0, gt=0)
    encoder_std: float = pydantic.Field(1e-3, gt=0)  # rad, assumed (covers FK/contact model)
    init_rot_std_deg: float = pydantic.Field(2.0, gt=0)  # prior, deg
    init_tilt_error_deg: float = pydantic.Field(30.0, ge=0)  # the convergence run's error, deg
    lowpass_tau: float = pydantic.Field(0.1, ge=0)  # s, first-order filter time constant
    qekf: bool = True  # also run the filterpy QEKF (host-side, ~10 s per 47 s of log)


class Config(ExperimentConfig):
    experiment: Literal["riekf_walk"] = "riekf_walk"
    motion: Literal["held_stepping", "walking"] = "held_stepping"
    duration: float = pydantic.Field(47.0, gt=1.0)  # s, thesis: 47 s
    speed: float = pydantic.Field(0.45, ge=0)  # m/s, thesis: 0.45 m/s
    step_time: float = pydantic.Field(0.4, gt=0.1)  # s per step
    contact_force: float = pydantic.Field(30.0, gt=0)  # N, normal force that counts as contact
    # s, contact solref time constant of every geom in the rollout (menagerie: 0.005). MuJoCo's
    # soft contact lets a loaded foot creep ~8 mm per stance at 5 ms, 3 mm at 2 ms.
    contact_timeconst: float = pydantic.Field(0.002, ge=0.001)
    contact_point: Literal["heel", "center", "toe"] = "heel"  # FK point on the foot capsule
    imu: ImuSection = ImuSection()
    filter: FilterSection = FilterSection()


# --- held-stepping rollout (C MuJoCo) ---------------------------------------------------------


def _contact_forces(m, d, foot_geoms):
    f = np.zeros(2)
    wrench = np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        for leg, ids in enumerate(foot_geoms):
            if c.geom1 in ids or c.geom2 in ids:
                mujoco.mj_contactForce(m, d, i, wrench)
                f[leg] += wrench[0]
    return f


def _leg_targets(q_home, t, cfg: Config):
    """Joint PD targets: alternate swing (lift, reach +th) and stance (sweep back to -th)."""
    q = q_home.copy()
    if t < 1.0:
        return q
    th = cfg.speed * cfg.step_time / 1.2  # rad of hip pitch per half stride (leg ~0.9 m)
    ph = ((t - 1.0) % (2 * cfg.step_time)) / (2 * cfg.step_time)
    for leg in range(2):
        u = (ph + 0.5 * leg) % 1.0
        if u < 0.5:  # swing
            s, c = np.sin(2 * np.pi * u), -np.cos(2 * np.pi * u)
            q[5 * leg + 2] += 0.25 * s + th * c  # hip pitch
            q[5 * leg + 3] += -0.5 * s  # knee
            q[5 * leg + 4] += 0.25 * s - th * c  # foot, kept about level
        else:  # stance
            c = np.cos(2 * np.pi * (u - 0.5))
            q[5 * leg + 2] += th * c
            q[5 * leg + 4] += -th * c
    return q


_HOLD_KP = np.array([2000.0, 2000.0, 1500.0])  # N/m; z is soft so the legs carry most weight
_HOLD_KD = np.array([200.0, 200.0, 150.0])  # N s/m


def _holder_target(t, x0, cfg: Config):
    """Pelvis pose the holder pulls towards: path, sway, and small roll/pitch/yaw motion."""
    tw = max(t - 1.0, 0.0)
    f = 1.0 / (2 * cfg.step_time)
    ramp = min(tw, 1.0)
    pos = x0 + np.array([cfg.speed * tw, 0.03 * ramp * np.sin(2 * np.pi * f * tw), -0.01])
    rpy = ramp * np.array(
        [
            0.03 * np.sin(2 * np.pi * f * tw),
            0.03 * np.sin(2 * np.pi * 0.3 * tw),
            0.1 * np.sin(0.5 * tw),
        ]
    )
    return pos, rpy


def held_stepping(cfg: Config, rng: np.random.Generator) -> ProprioLog:
    """Simulates the held-stepping motion and samples a log at the IMU rate (see module doc)."""
    from bttamp.sim import cassie_constants as names
    from bttamp.sim.cassie_model import build_model, foot_geom_ids

    m = build_model()
    m.geom_solref[:, 0] = cfg.contact_timeconst
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key(names.HOME_KEY).id)
    mujoco.mj_forward(m, d)
    chain = cassie_leg_chain(m)
    pelvis, site = m.body(names.PELVIS_BODY).id, m.site(names.IMU_SITE).id
    gyro_adr = m.sensor_adr[m.sensor(names.GYRO_SENSOR).id]
    acc_adr = m.sensor_adr[m.sensor(names.ACCEL_SENSOR).id]
    act_q = m.jnt_qposadr[m.actuator_trnid[:, 0]]
    act_v = m.jnt_dofadr[m.actuator_trnid[:, 0]]
    gear, lim = m.actuator_gear[:, 0], m.actuator_ctrlrange[:, 1]
    kp = np.array([400, 400, 500, 500, 100] * 2, float)
    kd = np.array([4, 4, 10, 10, 1] * 2, float)
    q_home, x0 = d.qpos[act_q].copy(), d.xpos[pelvis].copy()
    feet = foot_geom_ids(m)
    h = m.opt.timestep
    n_phys = int(round(cfg.duration / h))
    n_imu = int(np.floor(cfg.duration * cfg.imu.rate_hz))
    ends = np.round(np.arange(1, n_imu + 1) * (1.0 / cfg.imu.rate_hz) / h).astype(int)
    rows = {k: [] for k in ("gyro", "accel", "enc", "force", "R", "v", "p", "t")}
    acc_g, acc_a, count, k_imu = np.zeros(3), np.zeros(3), 0, 0
    vel6 = np.zeros(6)
    for step in range(1, n_phys + 1):
        t = d.time
        tau = kp * (_leg_targets(q_home, t, cfg) - d.qpos[act_q]) - kd * d.qvel[act_v]
        d.ctrl[:] = np.clip(tau / gear, -lim, lim)
        pos_des, rpy = _holder_target(t, x0, cfg)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, pelvis, vel6, 0)
        E = d.xmat[pelvis].reshape(3, 3) @ Rotation.from_euler("xyz", rpy).as_matrix().T
        err = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
        v_des = np.array([cfg.speed * min(max(t - 1.0, 0.0), 1.0), 0.0, 0.0])
        d.xfrc_applied[pelvis, :3] = _HOLD_KP * (pos_des - d.xpos[pelvis]) + _HOLD_KD * (
            v_des - vel6[3:]
        )
        d.xfrc_applied[pelvis, 3:] = -300.0 * err - 30.0 * vel6[:3]
        mujoco.mj_step(m, d)  # sensors hold the values at the start of the step (ZOH)
        acc_g += d.sensordata[gyro_adr : gyro_adr + 3]
        acc_a += d.sensordata[acc_adr : acc_adr + 3]
        count += 1
        if k_imu < n_imu and step == ends[k_imu]:
            mujoco.mj_kinematics(m, d)
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, site, vel6, 0)
            rows["gyro"].append(acc_g / count)
            rows["accel"].append(acc_a / count)
            rows["enc"].append(d.qpos[chain.qpos_adr].copy())
            rows["force"].append(_contact_forces(m, d, feet))
            rows["R"].append(d.site_xmat[site].reshape(3, 3).copy())
            rows["v"].append(vel6[3:].copy())
            rows["p"].append(d.site_xpos[site].copy())
            rows["t"].append(d.time)
            acc_g, acc_a, count, k_imu = np.zeros(3), np.zeros(3), 0, k_imu + 1
    st = {k: np.asarray(v) for k, v in rows.items()}
    return _add_sensor_noise(cfg, rng, st)


def _add_sensor_noise(cfg: Config, rng, st) -> ProprioLog:
    """White noise, turn-on bias and Brownian bias on the IMU; white noise on the encoders."""
    imu = cfg.imu.vn100()
    t = st["t"]
    dt = np.diff(t, prepend=0.0)
    T = len(t)

    def biased(density, bias0, walk):
        b = bias0 * rng.normal(size=3) + np.cumsum(
            walk * np.sqrt(dt)[:, None] * rng.normal(size=(T, 3)), 0
        )
        return b + density / np.sqrt(dt)[:, None] * rng.normal(size=(T, 3))

    gyro = st["gyro"] + biased(imu.gyro_density, imu.gyro_bias, imu.gyro_bias_walk)
    accel = st["accel"] + biased(imu.accel_density, imu.accel_bias, imu.accel_bias_walk)
    enc = st["enc"] + cfg.imu.encoder_std * rng.normal(size=st["enc"].shape)
    contact = st["force"] > cfg.contact_force
    return ProprioLog(t, dt, gyro, accel, enc, contact, st["R"], st["v"], st["p"])


def rollout(cfg: Config, rng) -> ProprioLog:
    if cfg.motion == "held_stepping":
        return held_stepping(cfg, rng)
    raise NotImplementedError(
        "riekf_walk: motion 'walking' needs the walking controller of issue 7, which does not "
        "exist yet; use motion=held_stepping"
    )


# --- estimators -------------------------------------------------------------------------------


def _prior(cfg: Config, rot_std):
    imu = cfg.imu.vn100()
    std = np.r_[
        np.full(3, rot_std),
        np.full(3, 0.01),  # m/s: starts standing still
        np.full(3, 1e-3),  # m
        np.full(3, 3 * max(imu.gyro_bias, 1e-6)),
        np.full(3, 3 * max(imu.accel_bias, 1e-5)),
    ]
    return np.diag(std**2)


def _tilt_rotation(deg):
    """Rotation by ``deg`` about the horizontal axis (1, 1, 0)/sqrt(2): roll and pitch error."""
    return Rotation.from_rotvec(
        np.deg2rad(deg) * np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    ).as_matrix()


@jax.jit
def _baselines(inputs, jac, dq, R0, v0, p0, tau):
    """IMU dead reckoning; kinematic velocity (rotated by the dead-reckoned R), raw and low-passed,
    each dead-reckoned to a position. One compile for all of them."""
    dr = dead_reckoning(R0, v0, p0, inputs.dt, inputs.gyro, inputs.accel)
    v_raw = kinematic_velocity(dr.R, inputs.gyro, inputs.contact, inputs.foot_pos, jac, dq)
    kin = []
    for t in (jnp.zeros_like(tau), tau):
        v = low_pass(v_raw, inputs.dt, t)
        kin.append((v, integrate_position(p0, v, inputs.dt)))
    return dr, kin


def estimate(cfg: Config, log: ProprioLog) -> dict:
    """Runs every estimator on the log from the true state at its first sample.

    Returns:
      name -> (R (T, 3, 3), v (T, 3), p (T, 3)) over samples 1..T-1 of the log, NumPy.
    """
    from bttamp.sim.cassie_model import build_model

    chain = cassie_leg_chain(build_model(), contact=cfg.contact_point)
    fc = cfg.filter
    noise = filter_noise(cfg.imu.vn100(), fc.contact_noise, fc.imu_scale, fc.bias_scale)
    inputs, jac = log_inputs(chain, log, fc.encoder_std)
    inputs = jax.tree.map(lambda x: x[1:], inputs)
    jac = jac[1:]
    R0, v0, p0 = (np.asarray(x[0], np.float32) for x in (log.R, log.v, log.p))
    f32 = lambda x: jnp.asarray(x, jnp.float32)
    run = jax.jit(riekf_run)
    out = {}
    rot_std = np.deg2rad(fc.init_rot_std_deg)
    for name, R_init, std in (
        ("riekf", R0, rot_std),
        (
            "riekf_tilt",
            _tilt_rotation(fc.init_tilt_error_deg) @ R0,
            np.deg2rad(fc.init_tilt_error_deg),
        ),
    ):
        s0 = riekf_init(f32(R_init), f32(v0), f32(p0), jnp.zeros(6), f32(_prior(cfg, std)))
        _, tr = run(noise, s0, inputs)
        out[name] = (np.asarray(tr.R), np.asarray(tr.C[:, 0]), np.asarray(tr.C[:, 1]))
    dq = finite_difference(f32(log.encoders), f32(log.dt))[1:]
    dr, kin = _baselines(inputs, jac, dq, f32(R0), f32(v0), f32(p0), f32(fc.lowpass_tau))
    out["imu_dead_reckoning"] = tuple(np.asarray(x) for x in dr)
    for name, (v, p) in zip(("kinematic_raw", "kinematic_lowpass"), kin, strict=True):
        out[name] = (np.asarray(dr.R), np.asarray(v), np.asarray(p))
    if fc.qekf:
        for name, R_init, std in (
            ("qekf", R0, rot_std),
            (
                "qekf_tilt",
                _tilt_rotation(fc.init_tilt_error_deg) @ R0,
                np.deg2rad(fc.init_tilt_error_deg),
            ),
        ):
            quat = Rotation.from_matrix(R_init).as_quat(scalar_first=True)
            out[name] = Qekf(noise, quat, v0, p0, np.zeros(6), _prior(cfg, std)).run(inputs)
    return out


# --- metrics and figures ----------------------------------------------------------------------


def euler_error_deg(R_est, R_true):
    """(T, 3) yaw, pitch, roll of R_true^T R_est (ZYX), deg."""
    E = np.swapaxes(R_true, -1, -2) @ R_est
    return np.rad2deg(Rotation.from_matrix(E).as_euler("ZYX"))


def tilt_error_deg(R_est, R_true):
    """(T,) angle between the estimated and true gravity directions in the body, deg."""
    z_est, z_true = R_est[:, 2, :], R_true[:, 2, :]  # world z in the body frame
    c = np.clip(np.sum(z_est * z_true, -1), -1.0, 1.0)
    return np.rad2deg(np.arccos(c))


def metrics(log: ProprioLog, est: dict) -> dict:
    t = log.t[1:] - log.t[0]
    R, v, p = log.R[1:], log.v[1:], log.p[1:]
    out = {"duration_s": float(t[-1]), "samples": int(len(t))}
    out["contact_switches"] = int(np.abs(np.diff(log.contact.astype(int), axis=0)).sum())
    out["distance_m"] = float(np.linalg.norm(p[-1, :2] - p[0, :2]))
    for name, (Re, ve, pe) in est.items():
        e = euler_error_deg(Re, R)
        drift = np.linalg.norm(pe[:, :2] - p[:, :2], axis=-1)
        m = {
            "xy_drift_final_m": float(drift[-1]),
            "xy_drift_max_m": float(drift.max()),
            "velocity_rms_mps": float(np.sqrt(np.mean(np.sum((ve - v) ** 2, -1)))),
            "velocity_x_rms_mps": float(np.sqrt(np.mean((ve[:, 0] - v[:, 0]) ** 2))),
        }
        if not name.startswith("kinematic"):
            m["roll_rms_deg"] = float(np.sqrt(np.mean(e[:, 2] ** 2)))
            m["pitch_rms_deg"] = float(np.sqrt(np.mean(e[:, 1] ** 2)))
            m["yaw_final_deg"] = float(e[-1, 0])
            tilt = tilt_error_deg(Re, R)
            bad = np.flatnonzero(tilt > 1.0)
            m["tilt_converged_s"] = (
                float(t[bad[-1] + 1])
                if bad.size and bad[-1] + 1 < len(t)
                else (0.0 if not bad.size else float("nan"))
            )
        out[name] = m
    return out


_STYLE = {
    "truth": dict(color="k", lw=1.2, label="ground truth"),
    "riekf": dict(color="C3", lw=1.0, label="RIEKF"),
    "qekf": dict(color="C2", lw=0.8, label="QEKF (filterpy)"),
    "imu_dead_reckoning": dict(color="C0", lw=0.8, label="IMU dead reckoning"),
    "kinematic_raw": dict(color="C7", lw=0.5, label="kinematic velocity (raw)"),
    "kinematic_lowpass": dict(color="C1", lw=0.9, label="kinematic velocity, 1st-order LPF"),
}


def figures(cfg: Config, log: ProprioLog, est: dict):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    motion = MOTIONS[cfg.motion].format(speed=cfg.speed)
    t = log.t[1:] - log.t[0]
    R, v, p = log.R[1:], log.v[1:], log.p[1:]
    figs = {}
    # Fig. 4.2: orientation error.
    fig, ax = plt.subplots(3, 2, figsize=(12, 7), sharex="col")
    k_tilt = t < min(5.0, t[-1])
    for name in ("imu_dead_reckoning", "qekf", "riekf"):
        if name in est:
            e = euler_error_deg(est[name][0], R)
            for i in range(3):
                ax[i, 0].plot(t, e[:, i], **_STYLE[name])
        if name + "_tilt" in est:
            e = euler_error_deg(est[name + "_tilt"][0], R)
            for i in range(3):
                ax[i, 1].plot(t[k_tilt], e[k_tilt, i], **_STYLE[name])
    for i, lab in enumerate(("yaw", "pitch", "roll")):
        ax[i, 0].set_ylabel(f"{lab} error, deg")
    ax[0, 0].set_title("from the true initial state")
    ax[0, 1].set_title(f"from a {cfg.filter.init_tilt_error_deg:g} deg tilt error")
    ax[2, 0].set_xlabel("t, s")
    ax[2, 1].set_xlabel("t, s")
    ax[0, 0].legend(fontsize=8)
    fig.suptitle(f"Orientation error (thesis Fig. 4.2) - {motion}")
    figs["fig4_2_orientation_error"] = fig
    # Fig. 4.3: velocity profiles (a 4 s window, and x over the whole run).
    fig, ax = plt.subplots(4, 1, figsize=(12, 9))
    t0 = min(10.0, max(t[-1] - 4.0, 0.0))
    win = (t >= t0) & (t <= t0 + 4.0)
    for name in ("kinematic_raw", "kinematic_lowpass", "qekf", "riekf"):
        if name in est:
            for i in range(3):
                ax[i].plot(t[win], est[name][1][win, i], **_STYLE[name])
            ax[3].plot(t, est[name][1][:, 0], **_STYLE[name])
    for i in range(3):
        ax[i].plot(t[win], v[win, i], **_STYLE["truth"])
        ax[i].set_ylabel(f"v_{'xyz'[i]}, m/s")
    ax[3].plot(t, v[:, 0], **_STYLE["truth"])
    ax[3].set(ylabel="v_x, m/s (whole run)", xlabel="t, s")
    ax[0].legend(fontsize=8, ncol=3)
    fig.suptitle(f"IMU velocity, world frame (thesis Fig. 4.3) - {motion}")
    figs["fig4_3_velocity"] = fig
    # Fig. 4.4: xy position and drift.
    fig, ax = plt.subplots(1, 2, figsize=(13, 5))
    ax[0].plot(p[:, 0], p[:, 1], **_STYLE["truth"])
    for name in ("imu_dead_reckoning", "kinematic_raw", "kinematic_lowpass", "qekf", "riekf"):
        if name in est:
            pe = est[name][2]
            ax[0].plot(pe[:, 0], pe[:, 1], **_STYLE[name])
            ax[1].plot(t, np.linalg.norm(pe[:, :2] - p[:, :2], axis=-1), **_STYLE[name])
    ax[0].set(xlabel="x, m", ylabel="y, m", title="xy position")
    ax[1].set(xlabel="t, s", ylabel="|xy error|, m", title="xy drift", yscale="log")
    ax[1].set_ylim(1e-3, None)
    ax[0].legend(fontsize=8)
    fig.suptitle(f"World position (thesis Fig. 4.4) - {motion}")
    figs["fig4_4_position"] = fig
    return figs


def _table(log: ProprioLog, est: dict, every: int = 16):
    R, v, p = log.R[1:], log.v[1:], log.p[1:]
    cols = {"t": log.t[1:][::every], "contact_left": log.contact[1:, 0][::every]}
    cols["contact_right"] = log.contact[1:, 1][::every]
    for i, a in enumerate("xyz"):
        cols[f"true_p{a}"], cols[f"true_v{a}"] = p[::every, i], v[::every, i]
    for name, (Re, ve, pe) in est.items():
        e = euler_error_deg(Re[::every], R[::every])
        for i, a in enumerate("xyz"):
            cols[f"{name}_p{a}"], cols[f"{name}_v{a}"] = pe[::every, i], ve[::every, i]
        for i, a in enumerate(("yaw", "pitch", "roll")):
            cols[f"{name}_{a}_err_deg"] = e[:, i]
    return cols


def run(cfg: Config, out: RunDir) -> dict:
    log = rollout(cfg, np.random.default_rng(cfg.seed))
    est = estimate(cfg, log)
    result = metrics(log, est)
    result["motion"] = MOTIONS[cfg.motion].format(speed=cfg.speed)
    for name, fig in figures(cfg, log, est).items():
        out.save_figure(name, fig)
    out.save_table("trajectories", _table(log, est))
    return result
