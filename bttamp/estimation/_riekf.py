"""Contact-aided right-invariant EKF on SE_K(3) with IMU biases (thesis eq. 4.18-4.31).

After Hartley et al. 2019 ("Contact-aided invariant extended Kalman filtering for robot state
estimation", arXiv:1904.09251). The state is X = (R, v, p, d_1..d_K) of eq. 4.18 plus the biases
theta = (b^omega, b^a). Its error is right-invariant, eta = X_bar X^-1 = exp(xi), and the
covariance P is that of [xi; theta_bar - theta], ordered

    [phi (3), v (3), p (3), d_1 (3), ..., d_K (3), b^omega (3), b^a (3)]   size n = 3K + 15.

Contact points live in K fixed slots with a boolean ``active`` mask, so shapes never change under
``jit``/``lax.scan``. An inactive slot is kept independent of the rest with unit variance, which
is exactly marginalising it out: its rows/columns of P are zero off the diagonal.

Step order at each IMU sample (``riekf_step``): propagate over dt (eq. 4.19-4.24); marginalise
slots whose foot lifted off; correct with slots still in contact (eq. 4.25-4.31, Joseph form);
augment slots whose foot touched down.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from bttamp.estimation._lie import (
    gamma2,
    left_jacobian,
    sek3_adjoint,
    sek3_exp,
    skew,
    so3_exp,
)
from bttamp.estimation._noise import FilterNoise

GRAVITY = (0.0, 0.0, -9.81)  # m/s^2, world z up


class RiekfState(NamedTuple):
    """Filter state (K contact slots)."""

    R: jax.Array  # (3, 3) IMU orientation, body to world
    C: jax.Array  # (K+2, 3) rows v (m/s), p (m), d_1..d_K (m), world frame
    bias: jax.Array  # (6,) gyro bias rad/s, accel bias m/s^2
    P: jax.Array  # (3K+15, 3K+15) covariance of the right-invariant error and bias error
    active: jax.Array  # (K,) bool, slot holds a contact point


class RiekfInputs(NamedTuple):
    """One IMU sample with the leg kinematics at its end (K contact slots)."""

    dt: jax.Array  # () s, interval the IMU sample is held over
    gyro: jax.Array  # (3,) rad/s, measured angular velocity (omega tilde), IMU frame
    accel: jax.Array  # (3,) m/s^2, measured specific force (a tilde), IMU frame
    contact: jax.Array  # (K,) bool, foot in contact
    foot_pos: jax.Array  # (K, 3) m, contact point in the IMU frame from forward kinematics, h_p
    foot_rot: jax.Array  # (K, 3, 3) contact frame in the IMU frame, h_R
    foot_cov: jax.Array  # (K, 3, 3) m^2, J_c Cov(w^alpha) J_c^T, IMU frame


def _dims(state_or_k):
    k = state_or_k if isinstance(state_or_k, int) else state_or_k.C.shape[-2] - 2
    return k, 3 * k + 15


@functools.partial(jax.jit, static_argnames="num_contacts")
def riekf_init(R, v, p, bias, P_core, num_contacts: int = 2) -> RiekfState:
    """Initial state with no contact.

    Args:
      R: (3, 3) orientation; v: (3,) m/s; p: (3,) m; bias: (6,) gyro rad/s, accel m/s^2.
      P_core: (15, 15) covariance of [phi, v, p, b^omega, b^a] (right-invariant error).
      num_contacts: K, number of contact slots (2 for Cassie).
    """
    k, n = _dims(num_contacts)
    dtype = jnp.result_type(R)
    P = jnp.eye(n, dtype=dtype)
    core = jnp.r_[0:9, n - 6 : n]
    P = P.at[jnp.ix_(core, core)].set(jnp.asarray(P_core, dtype))
    C = jnp.concatenate([jnp.stack([v, p]), jnp.broadcast_to(p, (k, 3))]).astype(dtype)
    return RiekfState(
        jnp.asarray(R, dtype), C, jnp.asarray(bias, dtype), P, jnp.zeros(k, dtype=bool)
    )


def _slot_mask(active, n):
    """(n,) 1.0 on rows of P that are live (core states and active slots), 0.0 elsewhere."""
    live = jnp.concatenate([jnp.ones(9), jnp.repeat(active, 3).astype(jnp.float32), jnp.ones(6)])
    return live[:n]


def _clear_slots(P, active):
    """Marginalises inactive slots: zero their couplings, unit variance on their diagonal."""
    m = _slot_mask(active, P.shape[-1]).astype(P.dtype)
    return P * m[:, None] * m[None, :] + jnp.diag(1.0 - m)


def error_dynamics(state: RiekfState):
    """A_t of eq. 4.22, (n, n), at the current estimate."""
    k, n = _dims(state)
    R, C = state.R, state.C
    A = jnp.zeros((n, n), R.dtype)
    bw, ba = slice(n - 6, n - 3), slice(n - 3, n)
    A = A.at[0:3, bw].set(-R)
    A = A.at[3:6, 0:3].set(skew(jnp.asarray(GRAVITY, R.dtype)))
    A = A.at[6:9, 3:6].set(jnp.eye(3, dtype=R.dtype))
    for i in range(k + 2):  # rows v, p, d_i: -(c_i)_x R in the gyro-bias column
        s = slice(3 + 3 * i, 6 + 3 * i)
        A = A.at[s, bw].set(-skew(C[i]) @ R)
    A = A.at[3:6, ba].set(-R)
    return A


def transition(A, dt):
    """Phi = expm(A dt), exact: A of eq. 4.22 is nilpotent of order 4 (A^4 = 0)."""
    Adt = A * dt
    A2 = Adt @ Adt
    return jnp.eye(A.shape[-1], dtype=A.dtype) + Adt + A2 / 2 + A2 @ Adt / 6


def process_noise(noise: FilterNoise, state: RiekfState, foot_rot, dt):
    """G Cov(w_t) G^T dt with G = blkdiag(Adj_X, I_6) (eq. 4.23), before the transition."""
    k, n = _dims(state)
    dtype = state.R.dtype
    eye = jnp.eye(3, dtype=dtype)
    blocks = [noise.gyro**2 * eye, noise.accel**2 * eye, jnp.zeros((3, 3), dtype)]
    blocks += [noise.contact**2 * (foot_rot[i] @ foot_rot[i].T) for i in range(k)]  # h_R w^v
    blocks += [noise.gyro_bias**2 * eye, noise.accel_bias**2 * eye]
    Qc = jax.scipy.linalg.block_diag(*blocks).astype(dtype)
    G = jax.scipy.linalg.block_diag(sek3_adjoint(state.R, state.C), jnp.eye(6, dtype=dtype))
    return G @ Qc @ G.T * dt


def riekf_propagate(noise: FilterNoise, state: RiekfState, inp: RiekfInputs) -> RiekfState:
    """Prediction over dt with the bias-corrected IMU sample held constant (eq. 4.19-4.24).

    The mean is integrated exactly for a constant body rate and specific force (the solution of
    eq. 4.21): R+ = R Exp(w dt), v+ = v + R Gamma_1(w dt) a dt + g dt,
    p+ = p + v dt + R Gamma_2(w dt) a dt^2 + g dt^2 / 2, d+ = d.
    The covariance follows the Riccati equation 4.24 discretised as P+ = Phi (P + Q dt) Phi^T.
    """
    dt = jnp.asarray(inp.dt, state.R.dtype)
    g = jnp.asarray(GRAVITY, state.R.dtype)
    w = inp.gyro - state.bias[:3]  # omega bar
    a = inp.accel - state.bias[3:]  # a bar
    phi = w * dt
    R, v, p = state.R, state.C[0], state.C[1]
    R_new = R @ so3_exp(phi)
    v_new = v + R @ (left_jacobian(phi) @ a) * dt + g * dt
    p_new = p + v * dt + R @ (gamma2(phi) @ a) * dt**2 + 0.5 * g * dt**2
    Phi = transition(error_dynamics(state), dt)  # eq. 4.22
    Q = process_noise(noise, state, inp.foot_rot, dt)  # eq. 4.23
    P = Phi @ (state.P + Q) @ Phi.T  # eq. 4.24
    P = _clear_slots(0.5 * (P + P.T), state.active)
    C = state.C.at[0].set(v_new).at[1].set(p_new)
    return state._replace(R=R_new, C=C, P=P)


def riekf_correct(state: RiekfState, inp: RiekfInputs, use) -> RiekfState:
    """Correction from leg kinematics of the slots in ``use`` (K,) bool (eq. 4.25-4.31).

    Per slot j the innovation is Pi X_bar Y_j = R_bar h_p + p_bar - d_bar_j (eq. 4.25),
    H_j = [0 0 -I ... I_j ... 0 0] (eq. 4.26), N_j = R_bar J_c Cov J_c^T R_bar^T (eq. 4.27).
    Unused slots get zero rows of H, zero innovation and unit noise, which leaves state and P
    unchanged. P+ is the Joseph form (eq. 4.31), symmetrised.
    """
    k, n = _dims(state)
    R, C, dtype = state.R, state.C, state.R.dtype
    usef = use.astype(dtype)
    eye = jnp.eye(3, dtype=dtype)
    H = jnp.zeros((3 * k, n), dtype)
    for j in range(k):
        H = H.at[3 * j : 3 * j + 3, 6:9].set(-eye * usef[j])
        H = H.at[3 * j : 3 * j + 3, 9 + 3 * j : 12 + 3 * j].set(eye * usef[j])
    r = (jnp.einsum("ij,kj->ki", R, inp.foot_pos) + C[1] - C[2:]) * usef[:, None]  # eq. 4.25
    N = jax.vmap(lambda cov, u: jnp.where(u, R @ cov @ R.T, eye))(inp.foot_cov, use)  # eq. 4.27
    N = jax.scipy.linalg.block_diag(*[N[j] for j in range(k)])
    S = H @ state.P @ H.T + N  # eq. 4.28
    K = jnp.linalg.solve(S, H @ state.P).T  # eq. 4.29, P H^T S^-1 (S, P symmetric)
    delta = K @ r.reshape(-1)
    dR, dC = sek3_exp(delta[: n - 6])  # eq. 4.30
    R_new = dR @ R
    C_new = jnp.einsum("ij,kj->ki", dR, C) + dC
    bias = state.bias + delta[n - 6 :]
    IKH = jnp.eye(n, dtype=dtype) - K @ H
    P = IKH @ state.P @ IKH.T + K @ N @ K.T  # eq. 4.31
    return state._replace(R=R_new, C=C_new, bias=bias, P=0.5 * (P + P.T))


def riekf_augment(state: RiekfState, inp: RiekfInputs, new) -> RiekfState:
    """Adds contact points for the slots in ``new`` (K,) bool: d_j = p + R h_p.

    With the right-invariant error the new point's error is xi_dj = xi_p + R_bar n, n the
    kinematic noise: P+ = F P F^T + G N G^T with F copying the p rows into slot j.
    """
    k, n = _dims(state)
    R, C, P = state.R, state.C, state.P
    for j in range(k):
        s = jnp.arange(9 + 3 * j, 12 + 3 * j)
        F = jnp.eye(n, dtype=P.dtype).at[s].set(0.0).at[s, jnp.arange(6, 9)].set(1.0)
        P_aug = F @ P @ F.T
        P_aug = P_aug.at[jnp.ix_(s, s)].add(R @ inp.foot_cov[j] @ R.T)
        d = C[1] + R @ inp.foot_pos[j]
        P = jnp.where(new[j], P_aug, P)
        C = C.at[2 + j].set(jnp.where(new[j], d, C[2 + j]))
    return state._replace(C=C, P=0.5 * (P + P.T), active=state.active | new)


def riekf_marginalize(state: RiekfState, lifted) -> RiekfState:
    """Removes the contact points of the slots in ``lifted`` (K,) bool from the state."""
    active = state.active & ~lifted
    return state._replace(P=_clear_slots(state.P, active), active=active)


def riekf_step(noise: FilterNoise, state: RiekfState, inp: RiekfInputs) -> RiekfState:
    """One IMU-rate step: propagate, marginalise lift-offs, correct, augment touch-downs."""
    contact = inp.contact.astype(bool)
    state = riekf_propagate(noise, state, inp)
    state = riekf_marginalize(state, state.active & ~contact)
    state = riekf_correct(state, inp, state.active & contact)
    return riekf_augment(state, inp, contact & ~state.active)


def riekf_run(noise: FilterNoise, state: RiekfState, inputs: RiekfInputs):
    """Runs the filter over a log with ``lax.scan``; inputs carry a leading time axis (T, ...).

    Returns:
      (final state, RiekfState stacked over T: the estimate after each step).
    """

    def body(s, u):
        s = riekf_step(noise, s, u)
        return s, s

    return jax.lax.scan(body, state, inputs)
