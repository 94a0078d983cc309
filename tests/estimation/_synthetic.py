"""A synthetic biped-like trajectory with known IMU, contact and kinematic signals (NumPy, float64).

The truth is integrated with the exact zero-order-hold solution for piecewise-constant body rate
and specific force, written here with truncated series (|w dt| < 1e-3 rad, so the series error
is below 1e-13) instead of the library's Rodrigues forms. The truth and the noises follow the
filter's model exactly: white IMU noise, Brownian biases, Brownian contact points while in
contact, white kinematic noise. Arrays are batched over trials.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation

from bttamp.estimation import FilterNoise

G = np.array([0.0, 0.0, -9.81])
H_NOMINAL = np.array([[0.0, 0.12, -0.85], [0.0, -0.12, -0.85]])  # m, feet under the hips


class Synthetic(NamedTuple):
    inputs: dict  # RiekfInputs fields, (trials, T, ...)
    R: np.ndarray  # (trials, T, 3, 3) truth after each step
    v: np.ndarray  # (trials, T, 3)
    p: np.ndarray  # (trials, T, 3)
    d: np.ndarray  # (trials, T, 2, 3)
    bias: np.ndarray  # (trials, T, 6)
    R0: np.ndarray  # (trials, 3, 3) initial estimate
    v0: np.ndarray
    p0: np.ndarray
    P0: np.ndarray  # (15, 15) prior covariance of [phi, v, p, bw, ba]


def hat(w):
    o = np.zeros_like(w[..., 0])
    return np.stack(
        [
            np.stack([o, -w[..., 2], w[..., 1]], -1),
            np.stack([w[..., 2], o, -w[..., 0]], -1),
            np.stack([-w[..., 1], w[..., 0], o], -1),
        ],
        -2,
    )


def contact_schedule(t, period=1.0, overlap=0.1):
    """Left foot on for the first half of each period, right for the second, with overlaps."""
    ph = (t % period) / period
    left = (ph < 0.5 + overlap / 2) | (ph > 1 - overlap / 2)
    right = ph > 0.5 - overlap / 2
    return np.stack([left, right], -1)


def nominal_imu(t):
    """Body rate (rad/s) and world acceleration (m/s^2) of the reference motion."""
    w = np.stack([0.3 * np.sin(1.1 * t + 0.3), 0.25 * np.cos(0.7 * t), 0.4 * np.sin(0.5 * t)], -1)
    acc = np.stack([0.3 * np.cos(1.3 * t), 0.2 * np.sin(2.0 * t), 0.5 * np.sin(3.0 * t)], -1)
    return w, acc


def prior(std_rot=0.05, std_v=0.1, std_p=0.01, std_bw=2e-3, std_ba=2e-2):
    return np.diag(np.repeat([std_rot, std_v, std_p, std_bw, std_ba], 3) ** 2)


def generate(
    rng, trials, steps, dt, noise: FilterNoise, kin_std, P0=None, schedule=contact_schedule
) -> Synthetic:
    P0 = prior() if P0 is None else P0
    t = np.arange(steps) * dt
    w_nom, acc_nom = nominal_imu(t)
    contact = schedule(t + dt)  # contact state at the end of each step
    R = np.broadcast_to(Rotation.from_euler("zyx", [0.3, 0.05, -0.04]).as_matrix(), (trials, 3, 3))
    v = np.broadcast_to(np.array([0.4, 0.0, 0.0]), (trials, 3)).copy()
    p = np.broadcast_to(np.array([0.0, 0.0, 0.9]), (trials, 3)).copy()
    # Initial estimate: X_bar = exp(xi) X with xi ~ N(0, P0); estimated bias 0, true bias ~ P0.
    e = rng.multivariate_normal(np.zeros(15), P0, size=trials)
    Rt = Rotation.from_rotvec(e[:, :3]).as_matrix()
    R0 = Rt @ R
    v0 = np.einsum("tij,tj->ti", Rt, v) + e[:, 3:6]  # rho = e without J_l(phi): a second-
    p0 = np.einsum("tij,tj->ti", Rt, p) + e[:, 6:9]  # order change; the NEES uses the exact log
    b = -e[:, 9:15]
    d = p[:, None, :] + np.einsum("tij,kj->tki", R, H_NOMINAL)
    was = np.zeros(2, bool)
    out = {k: [] for k in ("R", "v", "p", "d", "b", "gyro", "accel", "foot_pos")}
    for k in range(steps):
        wk = np.broadcast_to(w_nom[k], (trials, 3))
        fk = np.einsum("tji,j->ti", R, acc_nom[k] - G)  # specific force in the body
        gyro = wk + b[:, :3] + rng.normal(size=(trials, 3)) * noise.gyro / np.sqrt(dt)
        accel = fk + b[:, 3:] + rng.normal(size=(trials, 3)) * noise.accel / np.sqrt(dt)
        # Exact ZOH step (series for Exp, Gamma_1, Gamma_2).
        W = hat(wk * dt)
        W2 = W @ W
        E = np.eye(3) + W + W2 / 2 + W2 @ W / 6 + W2 @ W2 / 24
        G1 = np.eye(3) + W / 2 + W2 / 6 + W2 @ W / 24
        G2 = np.eye(3) / 2 + W / 6 + W2 / 24 + W2 @ W / 120
        p = p + v * dt + np.einsum("tij,tj->ti", R @ G2, fk) * dt**2 + 0.5 * G * dt**2
        v = v + np.einsum("tij,tj->ti", R @ G1, fk) * dt + G * dt
        R = R @ E
        b = b + rng.normal(size=(trials, 6)) * np.repeat(
            [noise.gyro_bias, noise.accel_bias], 3
        ) * np.sqrt(dt)
        # Contact points: Brownian while in contact (eq. 4.19, h_R = I), placed at touch-down.
        walk = rng.normal(size=(trials, 2, 3)) * noise.contact * np.sqrt(dt)
        d = d + walk * (was & contact[k])[None, :, None]
        new = contact[k] & ~was
        d = np.where(new[None, :, None], p[:, None] + np.einsum("tij,kj->tki", R, H_NOMINAL), d)
        was = contact[k]
        h = np.einsum("tji,tkj->tki", R, d - p[:, None])
        h = h + rng.normal(size=h.shape) * kin_std
        for key, val in (("R", R), ("v", v), ("p", p), ("d", d), ("b", b), ("gyro", gyro)):
            out[key].append(val)
        out["accel"].append(accel)
        out["foot_pos"].append(h)
    st = {k: np.stack(val, 1) for k, val in out.items()}
    inputs = dict(
        dt=np.full((trials, steps), dt),
        gyro=st["gyro"],
        accel=st["accel"],
        contact=np.broadcast_to(contact, (trials, steps, 2)),
        foot_pos=st["foot_pos"],
        foot_rot=np.broadcast_to(np.eye(3), (trials, steps, 2, 3, 3)),
        foot_cov=np.broadcast_to(np.eye(3) * kin_std**2, (trials, steps, 2, 3, 3)),
    )
    return Synthetic(inputs, st["R"], st["v"], st["p"], st["d"], st["b"], R0, v0, p0, P0)


def left_jacobian_inv(phi):
    th = np.linalg.norm(phi, axis=-1)[..., None, None]
    W = hat(phi)
    J = np.eye(3) + (1 - np.cos(th)) / th**2 * W + (th - np.sin(th)) / th**3 * (W @ W)
    return np.linalg.inv(J)


def invariant_error(R_hat, C_hat, R, C):
    """log(X_hat X^-1) for (..., 3, 3) rotations and (..., m, 3) columns (NumPy, exact)."""
    eta = R_hat @ np.swapaxes(R, -1, -2)
    phi = Rotation.from_matrix(eta.reshape(-1, 3, 3)).as_rotvec().reshape(*eta.shape[:-2], 3)
    c = C_hat - np.einsum("...ij,...kj->...ki", eta, C)
    rho = np.einsum("...ij,...kj->...ki", left_jacobian_inv(phi), c)
    return phi, rho
