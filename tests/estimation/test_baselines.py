"""Baselines against closed forms, and the filterpy QEKF against the truth on the synthetic walk."""

import jax
import jax.numpy as jnp
import numpy as np

from bttamp.estimation import (
    FilterNoise,
    Qekf,
    RiekfInputs,
    dead_reckoning,
    finite_difference,
    integrate_position,
    kinematic_velocity,
    low_pass,
)

from . import _synthetic as syn

NOISE = FilterNoise(gyro=2e-3, accel=2e-2, gyro_bias=1e-4, accel_bias=1e-3, contact=0.02)


def test_low_pass_step_response():
    """y_k = 1 - (tau / (tau + dt))^k for a unit step after y_0 = 0; tau = 0 passes through."""
    T, dt, tau = 50, 0.01, 0.05
    x = jnp.ones(T).at[0].set(0.0)
    lp = jax.jit(low_pass)  # tau traced: one compile for both
    y = np.asarray(lp(x, jnp.full(T, dt), tau))
    np.testing.assert_allclose(y, 1 - (tau / (tau + dt)) ** np.arange(T), rtol=1e-5)
    np.testing.assert_array_equal(np.asarray(lp(x, jnp.full(T, dt), 0.0)), np.asarray(x))


def test_dead_reckoning_tracks_noise_free_truth():
    """Noise-free IMU from the synthetic truth: strapdown reproduces it (same ZOH model)."""
    quiet = NOISE._replace(gyro=0.0, accel=0.0, gyro_bias=0.0, accel_bias=0.0, contact=0.0)
    s = syn.generate(np.random.default_rng(0), 1, 400, 2.5e-3, quiet, 0.0, P0=np.zeros((15, 15)))
    f = lambda x: jnp.asarray(x[0], jnp.float32)
    # Start from the truth after the first sample and integrate the rest.
    tr = jax.jit(dead_reckoning)(f(s.R[:, 0]), f(s.v[:, 0]), f(s.p[:, 0]),
                        *(f(s.inputs[k][:, 1:]) for k in ("dt", "gyro", "accel")))  # fmt: skip
    np.testing.assert_allclose(np.asarray(tr.R), s.R[0, 1:], atol=2e-5)
    np.testing.assert_allclose(np.asarray(tr.v), s.v[0, 1:], atol=2e-4)
    np.testing.assert_allclose(np.asarray(tr.p), s.p[0, 1:], atol=2e-4)


def test_kinematic_velocity_of_a_rigid_stance():
    """Foot fixed in the world at d: h = R^T (d - p) and v = -R (w x h + dh/dt) recovers v."""
    t = np.linspace(0.0, 1.0, 201)
    dt = np.diff(t, prepend=-0.005)
    w = np.array([0.2, -0.3, 0.5])  # rad/s, constant body rate
    R = syn.Rotation.from_rotvec(t[:, None] * w).as_matrix()
    p = np.stack([0.4 * t, 0.1 * np.sin(t), 0.9 + 0.0 * t], -1)
    v = np.stack([0.4 + 0.0 * t, 0.1 * np.cos(t), 0.0 * t], -1)
    d = np.array([0.1, 0.1, 0.0])
    h = np.einsum("tji,tj->ti", R, d - p)
    # dh/dt = -w x h - R^T v; feed it as J dq with J = [I 0] and dq = [dh/dt, 0].
    hdot = -np.cross(w, h) - np.einsum("tji,tj->ti", R, v)
    J = np.zeros((len(t), 2, 3, 7))
    J[:, :, :, :3] = np.eye(3)
    dq = np.zeros((len(t), 2, 7))
    dq[:, 0, :3] = hdot
    contact = np.zeros((len(t), 2), bool)
    contact[:, 0] = True
    f = lambda x: jnp.asarray(x, jnp.float32)

    @jax.jit
    def baseline(R, w, contact, h, J, dq, p0, v, dt):
        vel = kinematic_velocity(R, w, contact, jnp.stack([h, h], 1), J, dq)
        return vel, integrate_position(p0, v, dt), finite_difference(h, dt)

    out, pos, fd = baseline(f(R), f(np.broadcast_to(w, (len(t), 3))), jnp.asarray(contact), f(h),
                            f(J), f(dq), f(p[0]), f(v), f(dt))  # fmt: skip
    np.testing.assert_allclose(np.asarray(out), v, atol=1e-5)
    np.testing.assert_allclose(np.asarray(pos)[-1], p[-1] + v[0] * dt[0], atol=2e-3)
    np.testing.assert_allclose(
        np.asarray(fd)[1:], (h[1:] - h[:-1]) / dt[1:, None], atol=3e-5 / 5e-3
    )


def test_qekf_on_synthetic_walk():
    """From the prior the QEKF tracks the truth within 3 sigma of its own P; roll/pitch < 0.6 deg."""
    s = syn.generate(np.random.default_rng(5), 1, 600, 2.5e-3, NOISE, 0.005)
    inputs = RiekfInputs(**{k: np.asarray(v[0]) for k, v in s.inputs.items()})
    quat = syn.Rotation.from_matrix(s.R0[0]).as_quat(scalar_first=True)
    q = Qekf(NOISE, quat, s.v0[0], s.p0[0], np.zeros(6), s.P0)
    R, v, p = q.run(inputs)
    sd = np.sqrt(np.diag(q.ekf.P))
    np.testing.assert_array_less(np.abs(v[-1] - s.v[0, -1]), 3 * sd[3:6])
    np.testing.assert_array_less(np.abs(q.bias[3:] - s.bias[0, -1, 3:]), 3 * sd[18:21])
    tilt = np.rad2deg(np.arccos(np.clip(np.sum(R[-100:, 2] * s.R[0, -100:, 2], -1), -1, 1)))
    assert tilt.max() < 0.6, tilt.max()
    assert np.linalg.eigvalsh(q.ekf.P).min() > 0
