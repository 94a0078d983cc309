"""N-step capturability (Koolen et al. 2012) against hand-derived values and a LIP simulation."""

import jax
import jax.numpy as jnp
import numpy as np
from scipy.integrate import solve_ivp

import bttamp.templates as T

# Hand case: omega = 2 1/s, dt_s = ln(2)/2 s so b = e^{-omega dt_s} = 1/2, r_max = 0.1 m,
# l_max = 0.4 m. The recursion d_N = (d_{N-1} - r + l) b + r gives
#   d_0 = 0.1, d_1 = 0.1 + 0.2 = 0.3, d_2 = 0.1 + 0.2 + 0.1 = 0.4, d_inf = 0.1 + 0.4 = 0.5 m.
# From rest over the ankle the ICP moves by dv / omega, so dv_max = omega d_N = 0.2, 0.6, 0.8, 1.0.
P = T.CaptureParams(omega=2.0, foot_radius=0.1, step_length_max=0.4, step_time=np.log(2) / 2)


radius = jax.jit(T.capture_radius)
push = jax.jit(T.max_push_dv)


def test_hand_derived_capture_regions():
    d = radius(jnp.array([0.0, 1.0, 2.0, jnp.inf]), P)
    np.testing.assert_allclose(d, [0.1, 0.3, 0.4, 0.5], rtol=1e-12)
    # rows: from rest (4 regions); ICP 0.2 m ahead with d_1 = 0.3 m pushed forward (0.1 m left)
    # and backward (0.5 m); ICP 0.35 m ahead: already outside d_1
    icp = jnp.array([[0.0, 0.0]] * 4 + [[0.2, 0.0]] * 2 + [[0.35, 0.0]])
    u = jnp.array([[1.0, 0.0]] * 5 + [[-1.0, 0.0], [1.0, 0.0]])
    r = jnp.concatenate([d, jnp.array([0.3, 0.3, 0.3])])
    dv, ok = push(icp, u, r, P.omega)
    np.testing.assert_allclose(dv, [0.2, 0.6, 0.8, 1.0, 0.2, 1.0, 0.0], rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(ok, [True] * 6 + [False])


def test_monotone_in_steps_and_envelope_shape():
    n = jnp.array([0.0, 1.0, 2.0, 3.0, 5.0, jnp.inf])
    phase = jnp.linspace(0.0, 1.0, 5)[:, None, None]
    angle = jnp.linspace(-np.pi, np.pi, 8, endpoint=False)[None, :, None]
    omega = float(np.sqrt(9.81 / 0.9))
    cp = T.CaptureParams(omega, 0.05, 0.6, 0.3)
    env = jax.jit(T.capture_envelope, static_argnums=(3,))
    dv, _ = env(phase, angle, n[None, None, :], cp, 0.35, 0.3, 0.25, T.RIGHT, 0.1)
    dv = np.asarray(dv)
    assert np.all(np.diff(dv, axis=-1) >= -1e-12)  # more steps never shrink the region
    assert np.all(dv[..., -1] > dv[..., 0])


def test_one_step_bound_against_a_lip_simulation():
    # push from rest over the ankle; the CoP sits at the foot edge for dt_s, then one step of
    # length l <= l_max; recovered iff some l puts the ICP within r_max of the new ankle
    def recovers(dv):
        f = lambda _, s: [s[1], P.omega**2 * (s[0] - P.foot_radius)]
        x, v = solve_ivp(f, (0, P.step_time), [0.0, dv], rtol=1e-12, atol=1e-13).y[:, -1]
        return x + v / P.omega <= P.step_length_max + P.foot_radius

    bound = float(radius(jnp.array([1.0, 1.0]), P)[0]) * P.omega
    assert recovers(0.999 * bound) and not recovers(1.001 * bound)
