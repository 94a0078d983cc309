"""ALIP footsteps (eq. 4.2-4.6) on the LIP they assume, and the Bezier swing curves."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from bttamp.control import alip_footstep, bezier, swing_reference

pytestmark = pytest.mark.timeout(120)
M, H, T, W = 33.0, 0.85, 0.35, 0.26


def _walk_lip(v_des, steps=10, mean_speed=True):
    """Point-mass LIP with instantaneous foot switches, feet from alip_footstep at T_k^+."""
    foot, com, vel, stance = np.array([0.0, -0.13]), np.array([0.0, 0.0]), np.zeros(2), 1
    feet, vels = [], []
    w = np.sqrt(9.81 / H)
    for _ in range(steps):
        rel = com - foot
        ang = np.array([-M * H * vel[1], M * H * vel[0]])  # (L^x, L^y) about the foot
        nxt = 1.0 if stance == 0 else -1.0
        step = alip_footstep(rel, ang, T, jnp.asarray(v_des), nxt, T, W, M, H, mean_speed)
        # Closed-form LIP flow over the step (independent of bttamp.templates).
        c, s = np.cosh(w * T), np.sinh(w * T)
        com, vel = foot + rel * c + vel / w * s, rel * w * s + vel * c
        foot, stance = foot + np.asarray(step), 1 - stance
        feet.append(foot.copy())
        vels.append(vel.copy())
    return np.array(feet), np.array(vels)


@pytest.mark.parametrize("v", [(0.0, 0.0), (0.5, 0.0), (1.0, 0.2)])
@pytest.mark.parametrize("mean_speed", [False, True])
def test_alip_footsteps_reach_commanded_velocity_and_width(v, mean_speed):
    feet, vels = _walk_lip(v, mean_speed=mean_speed)
    widths = np.abs(np.diff(feet[3:, 1]))
    drift = v[1] * T  # lateral feet advance by v_y T per step on average
    np.testing.assert_allclose(widths.mean(), W, atol=abs(drift) + 1e-4)
    lengths = np.diff(feet[3:, 0])
    assert np.ptp(lengths) < 1e-4  # a periodic gait after the first step
    w = np.sqrt(9.81 / H)
    if mean_speed:
        # The orbit's step-average speed (step length / T) is the command.
        np.testing.assert_allclose(lengths.mean() / T, v[0], atol=1e-4)
    else:
        # L^y_d = m h v sets the end-of-step speed; the step-average speed of the LIP orbit
        # is lower: (2/(wT)) tanh(wT/2) v, about 0.9 v here.
        np.testing.assert_allclose(vels[3:, 0], v[0], atol=1e-4)
        np.testing.assert_allclose(
            lengths.mean() / T, 2 / (w * T) * np.tanh(w * T / 2) * v[0], atol=1e-3
        )


def test_bezier_derivatives_match_finite_differences():
    coeffs = jnp.array([[0.0, 1.0], [0.3, -1.0], [1.0, 2.0], [0.2, 0.5], [1.5, 0.0]])
    s, eps = 0.37, 1e-3
    val, d1, d2 = bezier(coeffs, jnp.asarray(s))
    vp, d1p, _ = bezier(coeffs, jnp.asarray(s + eps))
    vm, d1m, _ = bezier(coeffs, jnp.asarray(s - eps))
    np.testing.assert_allclose(d1, (vp - vm) / (2 * eps), rtol=1e-3, atol=1e-4)
    np.testing.assert_allclose(d2, (d1p - d1m) / (2 * eps), rtol=1e-2, atol=1e-3)
    np.testing.assert_allclose(bezier(coeffs, jnp.asarray(0.0))[0], coeffs[0], atol=1e-6)
    np.testing.assert_allclose(bezier(coeffs, jnp.asarray(1.0))[0], coeffs[-1], atol=1e-6)


def test_swing_reference_lifts_and_lands_on_target():
    start, target = jnp.array([0.0, 0.1, 0.02]), jnp.array([0.3, -0.05, 0.02])
    ref = jax.vmap(lambda s: swing_reference(start, target, s, T, 0.09, 0.02))(
        jnp.linspace(0.0, 1.0, 101)
    )
    np.testing.assert_allclose(ref.pos[0], start, atol=1e-6)
    np.testing.assert_allclose(ref.pos[-1], target - jnp.array([0, 0, 0.02]), atol=1e-6)
    np.testing.assert_allclose(ref.vel[0], 0.0, atol=1e-6)
    np.testing.assert_allclose(ref.vel[-1], 0.0, atol=1e-6)
    # At mid-swing the foot is the clearance above the start-end line at its progress b.
    end = target - jnp.array([0, 0, 0.02])
    b = (ref.pos[50, 0] - start[0]) / (end[0] - start[0])
    np.testing.assert_allclose(ref.pos[50, 1], start[1] + b * (end[1] - start[1]), atol=1e-6)
    line_z = start[2] + b * (end[2] - start[2])
    np.testing.assert_allclose(ref.pos[50, 2] - line_z, 0.09, atol=1e-5)
    assert (
        float(
            jnp.max(
                ref.pos[:, 2]
                - (
                    start[2]
                    + (ref.pos[:, 0] - start[0]) / (end[0] - start[0]) * (end[2] - start[2])
                )
            )
        )
        < 0.09 + 1e-5
    )


@pytest.mark.parametrize("v_z", [-0.2, 0.15])
def test_alip_footstep_vz_lands_the_next_step_on_the_desired_momentum(v_z):
    """Eq. 4.7-4.8: with the vertical-velocity transfer of eq. 4.7 at the switch, the LIP
    flow of the next step (eq. 4.4) ends at the desired momentum; v_z = 0 is eq. 4.5."""
    from bttamp.control import alip_desired_momentum

    rel, ang = jnp.array([0.05, -0.08]), jnp.array([-3.0, 15.0])  # (L^x, L^y)
    t_left, nxt, v_des = 0.2, 1.0, jnp.array([0.8, 0.1])
    plain = alip_footstep(rel, ang, t_left, v_des, nxt, T, W, M, H)
    np.testing.assert_allclose(
        alip_footstep(rel, ang, t_left, v_des, nxt, T, W, M, H, v_z=0.0), plain, atol=1e-6
    )
    step = np.asarray(alip_footstep(rel, ang, t_left, v_des, nxt, T, W, M, H, v_z=v_z))
    # Independent closed forms: flow to the switch, transfer about the new foot, flow T.
    w = np.sqrt(9.81 / H)
    lt = np.array([ang[1], -ang[0]])  # per-axis momenta (L^y, -L^x)
    c, s = np.cosh(w * t_left), np.sinh(w * t_left)
    x_sw = c * np.asarray(rel) + s * lt / (M * H * w)
    l_sw = M * H * w * s * np.asarray(rel) + c * lt
    l_plus = l_sw + M * v_z * step  # eq. 4.7 (new foot minus old foot)
    x_plus = x_sw - step  # CoM about the new foot
    l_end = M * H * w * np.sinh(w * T) * x_plus + np.cosh(w * T) * l_plus  # eq. 4.4
    want = alip_desired_momentum(v_des, nxt, T, W, M, H)
    np.testing.assert_allclose(l_end, want, rtol=1e-4, atol=1e-3)
    assert np.abs(step - np.asarray(plain)).max() > 1e-3  # v_z moves the footstep


def _random_alip_states(n, seed=0):
    rng = np.random.default_rng(seed)
    rel = rng.uniform([-0.1, -0.15], [0.15, 0.15], (n, 2))
    vel = rng.uniform([-0.2, -0.6], [1.0, 0.6], (n, 2))  # CoM velocity, lateral pushes included
    ang = M * H * np.stack([-vel[:, 1], vel[:, 0]], axis=1)  # (L^x, L^y) of a point mass
    return jnp.asarray(rel, jnp.float32), jnp.asarray(ang, jnp.float32)


@pytest.mark.parametrize("v_z", [None, 0.12])
def test_alip_footstep_curve_is_the_footstep_law_in_exp_w_t(v_z):
    """p(z) = a z + b / z + c with z = exp(w t_left) is alip_footstep at every t_left."""
    from bttamp.control._footstep import alip_footstep_curve

    rel, ang = _random_alip_states(8)
    v_des, nxt = jnp.array([0.5, 0.05]), -1.0
    w = np.sqrt(9.81 / H)
    ts = jnp.array([0.0, 0.07, 0.2, 0.4])

    def one(r, a_):
        a, b, c = alip_footstep_curve(r, a_, v_des, nxt, T, W, M, H, True, v_z)
        z = jnp.exp(w * ts)[:, None]
        law = jax.vmap(lambda t: alip_footstep(r, a_, t, v_des, nxt, T, W, M, H, True, v_z))
        return a * z + b / z + c, law(ts)

    got, want = jax.jit(jax.vmap(one))(rel, ang)
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=2e-6)


def test_step_time_is_the_latest_touchdown_with_a_reachable_footstep():
    """alip_step_time against its definition on a dense grid of touch-down times: unchanged
    when the footstep at t_left is in range, else the largest t in [t_min, t_left] whose
    footstep (alip_footstep itself) is in range, where it lies on the bound; none in range:
    the least violation."""
    from bttamp.control._footstep import alip_footstep_curve, alip_step_time

    n, t_left, t_min = 200, 0.3, 0.1
    lo, hi = jnp.array([0.06]), jnp.array([0.45])  # lateral range of a left swing leg
    rel, ang = _random_alip_states(n, seed=1)
    v_des, nxt, v_z = jnp.array([0.5, 0.0]), -1.0, 0.05
    grid_t = jnp.linspace(t_min, t_left, 1001)

    def one(r, a_):
        curve = alip_footstep_curve(r, a_, v_des, nxt, T, W, M, H, True, v_z)
        t_new = alip_step_time(tuple(x[1:] for x in curve), t_left, t_min, lo, hi, H)[0]
        p = jax.vmap(lambda t: alip_footstep(r, a_, t, v_des, nxt, T, W, M, H, True, v_z)[1])
        return t_new, p(grid_t), p(t_new[None])[0]

    t_new, p_grid, p_new = (np.asarray(x) for x in jax.jit(jax.vmap(one))(rel, ang))
    ok = (p_grid >= lo[0] - 1e-6) & (p_grid <= hi[0] + 1e-6)
    viol = np.maximum(p_grid - hi[0], 0) + np.maximum(lo[0] - p_grid, 0)
    dt_grid = float(grid_t[1] - grid_t[0])
    kept = ok[:, -1]
    assert kept.any() and (~kept & ok.any(axis=1)).any() and (~ok.any(axis=1)).any()
    np.testing.assert_allclose(t_new[kept], t_left, rtol=1e-6)
    shorter = ~kept & ok.any(axis=1)
    latest = np.where(ok, np.asarray(grid_t)[None], -1).max(axis=1)
    np.testing.assert_allclose(t_new[shorter], latest[shorter], atol=dt_grid + 1e-5)
    on_bound = np.minimum(np.abs(p_new - lo[0]), np.abs(p_new - hi[0]))
    assert on_bound[shorter].max() < 1e-4
    never = ~ok.any(axis=1)
    least = np.asarray(grid_t)[np.argmin(viol, axis=1)]
    np.testing.assert_allclose(t_new[never], least[never], atol=dt_grid + 1e-5)
    assert np.all((t_new >= t_min - 1e-6) & (t_new <= t_left + 1e-6))
    # Below the tolerance the timing is kept; with t_left <= t_min too.
    curve = alip_footstep_curve(rel[0], ang[0], v_des, nxt, T, W, M, H, True, v_z)
    lat = tuple(x[1:] for x in curve)
    assert float(alip_step_time(lat, 0.08, t_min, lo, hi, H)[0]) == pytest.approx(0.08)
    assert float(alip_step_time(lat, t_left, t_min, lo, hi, H, tol=10.0)[0]) == pytest.approx(
        t_left
    )


@pytest.mark.parametrize("offset", [0.08, 0.144, 0.25])
def test_alip_first_step_time_ends_on_the_lateral_orbit(offset):
    """Second method: eq. 4.2 propagated from rest (templates.alip_propagate) for the returned
    time reaches the eq. 4.6 orbit momentum (templates.lateral_momentum_desired)."""
    from bttamp.control import alip_first_step_time
    from bttamp.templates import LEFT, alip_propagate, lateral_momentum_desired

    m, h, width, period = 31.0, 0.85, 0.2, 0.42
    t1 = alip_first_step_time(jnp.asarray(offset), width, period, h)
    _, lat = alip_propagate(jnp.asarray(offset), 0.0, t1, m, h)
    orbit = lateral_momentum_desired(width, period, LEFT, m, h)
    np.testing.assert_allclose(abs(float(lat)), abs(float(orbit)), rtol=1e-5)
    if offset == 0.144:  # Cassie's home stance: ~0.29 T (the docstring's number)
        np.testing.assert_allclose(float(t1) / period, 0.29, atol=0.01)
