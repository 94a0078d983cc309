"""SO(3) and SE_K(3) maps for the invariant filter (thesis eq. 4.18; Hartley et al. 2019, §III).

An element of SE_K(3) is kept as a pair ``(R, C)``: ``R`` (3, 3) a rotation and ``C`` (K+2, 3)
the columns ``v, p, d_1 .. d_K`` of eq. 4.18 stacked as rows. Its tangent vector is
``xi = [phi, rho_1, ..., rho_{K+2}]`` of size 3(K+3). With ``J_l`` the left Jacobian of SO(3),

    exp(xi) = (Exp(phi), [J_l(phi) rho_i]_i),    log(R, C) = (Log R, [J_l(Log R)^-1 c_i]_i).

Every trigonometric ratio switches to its Taylor series below ``_SMALL`` rad, and ``Log`` goes
through a unit quaternion, so the maps are accurate (in float32 too) near zero and near pi and
their gradients stay finite at zero.
"""

from __future__ import annotations

import jax.numpy as jnp

_SMALL = 0.3  # rad: below this, Taylor series (first neglected term < 1e-11 relative)


def skew(w):
    """(..., 3) vector -> (..., 3, 3) matrix ``w_x`` with ``w_x u = w x u``."""
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    o = jnp.zeros_like(x)
    return jnp.stack(
        [jnp.stack([o, -z, y], -1), jnp.stack([z, o, -x], -1), jnp.stack([-y, x, o], -1)], -2
    )


def _coeffs(phi):
    """Returns theta and the ratios a=sin/t, b=(1-cos)/t^2, c=(t-sin)/t^3, e=(t^2+2cos-2)/(2t^4)."""
    t2 = jnp.sum(phi * phi, axis=-1)
    small = t2 < _SMALL**2
    t2s = jnp.where(small, 1.0, t2)  # safe branch: no 0/0 in values or gradients
    t = jnp.sqrt(t2s)
    s, c = jnp.sin(t), jnp.cos(t)
    a = jnp.where(small, 1 - t2 / 6 * (1 - t2 / 20 * (1 - t2 / 42)), s / t)
    b = jnp.where(small, 0.5 * (1 - t2 / 12 * (1 - t2 / 30 * (1 - t2 / 56))), (1 - c) / t2s)
    cc = jnp.where(small, (1 - t2 / 20 * (1 - t2 / 42 * (1 - t2 / 72))) / 6, (t - s) / (t2s * t))
    e = jnp.where(
        small, (1 - t2 / 30 * (1 - t2 / 56 * (1 - t2 / 90))) / 24, (t2s + 2 * c - 2) / (2 * t2s**2)
    )
    return a, b, cc, e


def so3_exp(phi):
    """Exp of SO(3): (..., 3) rotation vector, rad -> (..., 3, 3) rotation (Rodrigues)."""
    a, b, _, _ = _coeffs(phi)
    W = skew(phi)
    eye = jnp.eye(3, dtype=phi.dtype)
    return eye + a[..., None, None] * W + b[..., None, None] * (W @ W)


def left_jacobian(phi):
    """J_l(phi) = sum_n phi_x^n / (n+1)!: (..., 3) -> (..., 3, 3). Also Gamma_1 of the IMU model."""
    _, b, c, _ = _coeffs(phi)
    W = skew(phi)
    eye = jnp.eye(3, dtype=phi.dtype)
    return eye + b[..., None, None] * W + c[..., None, None] * (W @ W)


def gamma2(phi):
    """Gamma_2(phi) = sum_n phi_x^n / (n+2)!: (..., 3) -> (..., 3, 3) (double integral of Exp)."""
    _, _, c, e = _coeffs(phi)
    W = skew(phi)
    eye = jnp.eye(3, dtype=phi.dtype)
    return 0.5 * eye + c[..., None, None] * W + e[..., None, None] * (W @ W)


def left_jacobian_inv(phi):
    """J_l(phi)^-1 = I - phi_x/2 + (1/t^2 - cot(t/2)/(2t)) phi_x^2, valid for |phi| < 2 pi."""
    t2 = jnp.sum(phi * phi, axis=-1)
    small = t2 < _SMALL**2
    t2s = jnp.where(small, 1.0, t2)
    t = jnp.sqrt(t2s)
    k = jnp.where(
        small,
        (1 + t2 / 60 * (1 + t2 / 42)) / 12,
        1 / t2s - 0.5 * jnp.cos(t / 2) / (t * jnp.sin(t / 2)),
    )
    W = skew(phi)
    eye = jnp.eye(3, dtype=phi.dtype)
    return eye - 0.5 * W + k[..., None, None] * (W @ W)


def rot_to_quat(R):
    """(..., 3, 3) rotation -> (..., 4) unit quaternion (w, x, y, z), w >= 0 (Shepperd's method)."""
    tr = R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2]
    d = jnp.stack([tr, R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]], -1)
    i = jnp.argmax(d, axis=-1)
    r2 = 1 + 2 * jnp.take_along_axis(d, i[..., None], -1)[..., 0] - tr  # 4 q_i^2 of the pivot
    # Four candidate quaternions (times 4 q_i), one per pivot; pick the best-conditioned one.
    qw = jnp.stack(
        [
            r2,
            R[..., 2, 1] - R[..., 1, 2],
            R[..., 0, 2] - R[..., 2, 0],
            R[..., 1, 0] - R[..., 0, 1],
        ],
        -1,
    )
    qx = jnp.stack(
        [
            R[..., 2, 1] - R[..., 1, 2],
            r2,
            R[..., 0, 1] + R[..., 1, 0],
            R[..., 0, 2] + R[..., 2, 0],
        ],
        -1,
    )
    qy = jnp.stack(
        [
            R[..., 0, 2] - R[..., 2, 0],
            R[..., 0, 1] + R[..., 1, 0],
            r2,
            R[..., 1, 2] + R[..., 2, 1],
        ],
        -1,
    )
    qz = jnp.stack(
        [
            R[..., 1, 0] - R[..., 0, 1],
            R[..., 0, 2] + R[..., 2, 0],
            R[..., 1, 2] + R[..., 2, 1],
            r2,
        ],
        -1,
    )
    cand = jnp.stack([qw, qx, qy, qz], -1)  # (..., pivot, 4)
    q = jnp.take_along_axis(cand, i[..., None, None], -2)[..., 0, :]
    q = q / jnp.linalg.norm(q, axis=-1, keepdims=True)
    return q * jnp.where(q[..., :1] < 0, -1.0, 1.0)


def so3_log(R):
    """Log of SO(3): (..., 3, 3) -> (..., 3) rotation vector with norm in [0, pi], rad."""
    q = rot_to_quat(R)
    w, u = q[..., 0], q[..., 1:]
    s2 = jnp.sum(u * u, axis=-1)
    small = s2 < 1e-8
    s = jnp.sqrt(jnp.where(small, 1.0, s2))
    # phi = 2 atan2(|u|, w) u/|u|; near zero 2/w (1 - s^2/(3 w^2)) is its series.
    k = jnp.where(small, 2 / w * (1 - s2 / (3 * w * w)), 2 * jnp.arctan2(s, w) / s)
    return k[..., None] * u


def sek3_exp(xi):
    """exp of SE_K(3): (..., 3(K+3)) tangent -> (R (..., 3, 3), C (..., K+2, 3))."""
    phi = xi[..., :3]
    rho = xi[..., 3:].reshape(*xi.shape[:-1], -1, 3)
    J = left_jacobian(phi)
    return so3_exp(phi), jnp.einsum("...ij,...kj->...ki", J, rho)


def sek3_log(R, C):
    """log of SE_K(3): (R (..., 3, 3), C (..., K+2, 3)) -> (..., 3(K+3)) tangent."""
    phi = so3_log(R)
    rho = jnp.einsum("...ij,...kj->...ki", left_jacobian_inv(phi), C)
    return jnp.concatenate([phi, rho.reshape(*rho.shape[:-2], -1)], -1)


def sek3_matrix(R, C):
    """The (K+5, K+5) matrix of eq. 4.18 from (R, C)."""
    n = C.shape[-2]
    top = jnp.concatenate([R, jnp.swapaxes(C, -1, -2)], -1)
    bottom = jnp.concatenate(
        [
            jnp.zeros((*R.shape[:-2], n, 3), R.dtype),
            jnp.broadcast_to(jnp.eye(n, dtype=R.dtype), (*R.shape[:-2], n, n)),
        ],
        -1,
    )
    return jnp.concatenate([top, bottom], -2)


def sek3_compose(R1, C1, R2, C2):
    """X1 X2 for (R, C) pairs: (R1 R2, R1 c2_i + c1_i)."""
    return R1 @ R2, jnp.einsum("...ij,...kj->...ki", R1, C2) + C1


def sek3_inverse(R, C):
    """X^-1 = (R^T, -R^T c_i)."""
    Rt = jnp.swapaxes(R, -1, -2)
    return Rt, -jnp.einsum("...ij,...kj->...ki", Rt, C)


def sek3_adjoint(R, C):
    """Adjoint of SE_K(3): (3(K+3), 3(K+3)), rows [R 0; (c_i)_x R ... R] (Hartley 2019, eq. 7)."""
    n = C.shape[-2]
    dim = 3 * (n + 1)
    Ad = jnp.zeros((*R.shape[:-2], dim, dim), R.dtype)
    Ad = Ad.at[..., :3, :3].set(R)
    for i in range(n):
        s = slice(3 + 3 * i, 6 + 3 * i)
        Ad = Ad.at[..., s, :3].set(skew(C[..., i, :]) @ R)
        Ad = Ad.at[..., s, s].set(R)
    return Ad
