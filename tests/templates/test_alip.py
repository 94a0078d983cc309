"""ALIP (eq. 4.1-4.8) against a point-mass LIP integrated by solve_ivp, momentum by definition."""

import jax
import numpy as np
from scipy.integrate import solve_ivp

import bttamp.templates as T

M, H, G = 32.0, 0.9, 9.81
W2 = G / H
TOL = dict(method="DOP853", rtol=1e-12, atol=1e-13)


def _lip(foot, t, state):
    """Point-mass LIP at height H about a foot (x, y): integrate (x, y, vx, vy) for t."""
    f = lambda _, s: [s[2], s[3], W2 * (s[0] - foot[0]), W2 * (s[1] - foot[1])]
    return solve_ivp(f, (0, t), state, **TOL).y[:, -1]


def _L(p, v, foot):
    """Angular momentum about a contact point, L = (p - foot) x m v (definition)."""
    return np.cross(np.asarray(p) - np.asarray(foot), M * np.asarray(v))


def test_propagation_matches_integrated_lip(rng):
    s0 = np.concatenate([rng.uniform(-0.1, 0.1, 2), rng.uniform(-0.5, 0.5, 2)])
    dt = 0.27
    s1 = _lip([0.0, 0.0], dt, s0)
    L0 = _L([*s0[:2], H], [*s0[2:], 0.0], [0, 0, 0])
    L1 = _L([*s1[:2], H], [*s1[2:], 0.0], [0, 0, 0])
    lp0 = T.momentum_aligned(L0[:2])  # (L^y, -L^x) pairs with (x, y)
    x, lp = T.alip_propagate(s0[:2], lp0, dt, M, H, G)  # eq. 4.2
    np.testing.assert_allclose(x, s1[:2], rtol=1e-6)
    np.testing.assert_allclose(lp, T.momentum_aligned(L1[:2]), rtol=1e-6)


def _pipm_to(slope, t, s0):
    f = lambda _, s: [s[3], s[4], s[5], W2 * s[0], W2 * s[1], slope * W2 * s[0]]
    return solve_ivp(f, (0, t), s0, **TOL).y[:, -1]


def test_momentum_transfer_across_a_contact_switch():
    new_foot = np.array([0.35, -0.22, 0.0])
    for slope in (0.0, 0.25):  # flat (eq. 4.3) and sloped CoM surface, v_z != 0 (eq. 4.7)
        s = _pipm_to(slope, 0.3, [-0.05, 0.08, H - slope * 0.05, 0.5, -0.1, slope * 0.5])
        L_old = _L(s[:3], s[3:], [0, 0, 0])
        L_new = _L(s[:3], s[3:], new_foot)
        got = T.momentum_transfer(L_old[1], M, s[5], new_foot[0])  # eq. 4.7 sagittal
        np.testing.assert_allclose(got, L_new[1], rtol=1e-9)
        got_x = -T.momentum_transfer(-L_old[0], M, s[5], new_foot[1])  # lateral, Ltilde = -L^x
        np.testing.assert_allclose(got_x, L_new[0], rtol=1e-9)
        if slope == 0.0:
            np.testing.assert_allclose(L_new[:2], L_old[:2], rtol=1e-12)  # eq. 4.3


def test_turning_footstep_gives_the_desired_momentum(rng):
    T_step, t_rem = 0.35, 0.12
    for heading in (0.0, 0.6, -1.2):
        s0 = np.array([0.05, 0.09, 0.45, -0.12])
        L0 = _L([*s0[:2], H], [*s0[2:], 0.0], [0, 0, 0])
        L_des_h = np.array([-4.0, 15.0])  # (L^x, L^y) in the heading frame
        foot_rel = np.asarray(
            jax.jit(T.footstep_2d)(s0[:2], L0[:2], t_rem, T_step, L_des_h, heading, M, H, G)
        )
        s1 = _lip([0.0, 0.0], t_rem, s0)  # rest of the current step on the stance foot
        foot = s1[:2] + foot_rel  # touchdown
        s2 = _lip(foot, T_step, s1)  # the next step
        L_end = _L([*s2[:2], H], [*s2[2:], 0.0], [*foot, 0.0])[:2]
        c, s = np.cos(heading), np.sin(heading)
        L_end_h = np.array([[c, s], [-s, c]]) @ L_end  # world -> heading frame
        np.testing.assert_allclose(L_end_h, L_des_h, rtol=1e-6)


def test_vertical_velocity_correction_eq48():
    # CoM at the switch with a vertical velocity (e.g. from a sloped surface), eq. 4.7-4.8
    p, v, T_step, L_des = np.array([0.12, 0.0, H]), np.array([0.55, 0.0, 0.2]), 0.3, 14.0
    L_minus = _L(p, v, [0, 0, 0])[1]
    foot_rel = float(T.foot_placement_vz(L_minus, L_des, T_step, v[2], p[0], M, H, G))
    foot = np.array([p[0] + foot_rel, 0.0, 0.0])
    L_plus = _L(p, v, foot)[1]  # about the new foot, by definition
    f = lambda _, s: [s[1] / (M * H), M * G * s[0]]  # eq. 4.1 for the next step
    end = solve_ivp(f, (0, T_step), [p[0] - foot[0], L_plus], **TOL).y[:, -1]
    np.testing.assert_allclose(end[1], L_des, rtol=1e-6)
    # eq. 4.5 alone (v_z ignored) misses the target by the eq. 4.7 term
    naive = float(T.foot_placement(L_minus, L_des, T_step, M, H, G))
    assert abs(naive - foot_rel) > 1e-3


def test_eq46_step_width_and_sign_by_stance_leg():
    T_step, width = 0.35, 0.26
    y, vy, stance = 0.02, 0.3, T.RIGHT  # CoM relative to the right foot
    widths, signs = [], []
    for _ in range(10):
        swing = 1 - stance
        L_des = T.lateral_momentum_desired(width, T_step, swing, M, H, G)  # eq. 4.6
        Lt = -(-M * H * vy)  # Ltilde = -L^x, L^x = -m h v^y
        _, Lt_end = T.alip_propagate(y, Lt, T_step, M, H, G)
        foot_rel = float(T.foot_placement(Lt_end, -L_des, T_step, M, H, G))  # Ltilde_d = -L^x_d
        s = _lip([0.0, 0.0], T_step, [0.0, y, 0.0, vy])
        widths.append(abs(s[1] + foot_rel))  # new foot relative to the old one
        signs.append(np.sign(s[1] + foot_rel) * (1 if stance == T.RIGHT else -1))
        L_end_x = -M * H * s[3]  # L^x at the end of this step, by definition
        if len(widths) > 1:
            assert np.sign(L_end_x) == (1 if stance == T.LEFT else -1)  # eq. 4.6's sign
        y, vy, stance = -foot_rel, s[3], swing
    np.testing.assert_allclose(widths[-1], width, rtol=1e-6)  # converges to the period-one width
    assert all(sg > 0 for sg in signs)  # the swing foot lands on its own side
