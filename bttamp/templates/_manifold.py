"""Phase-space tangent/cotangent manifolds, Riemannian coordinates and distance (thesis §3.3.5).

In the scaled phase plane z = a + i b (both in m/s) the PIPM trajectories (tangent manifolds) and
their orthogonal curves (cotangent manifolds) are the level sets of the real and imaginary parts of

    w = z^2 = (a^2 - b^2) + 2 i a b,

because z -> z^2 is conformal. For the sagittal axis a = v, b = omega delta, so Re w is the orbital
energy E = v^2 - omega^2 delta^2 (tangent manifold, constant along eq. 3.2) and Im w / 2 =
omega delta v (cotangent manifold). For the lateral axis the roles of position and velocity swap,
a = omega delta, b = v, because the lateral apex is v = 0 rather than delta = 0.

Riemannian coordinates of a state, relative to a nominal apex state z_n = a_n > 0:
- the tangent label m = sign(Re w) sqrt|Re w| (sagittal: signed apex speed; lateral: omega times
  the distance of closest approach to the foot), and m = -|z| for a < 0 (moving against the
  nominal direction), which is continuous at a = 0;
- the cotangent label n = Im sqrt(a_n^2 + i Im w): the b where the state's cotangent manifold
  crosses the nominal tangent manifold (sagittal: omega times the CoM offset there; lateral: the
  velocity there).
Both are exact inverses of each other on a >= 0 (state_from_labels).

Units: delta m, v m/s, omega 1/s, labels m/s.
"""

import jax.numpy as jnp
import numpy as np

SAGITTAL = 0  # apex where the CoM passes over the foot (delta = 0)
LATERAL = 1  # apex where the CoM velocity vanishes (v = 0)

_GL_X, _GL_W = np.polynomial.legendre.leggauss(32)


def tangent_manifold(delta, v, omega):
    """Tangent-manifold label sigma = v^2 - omega^2 delta^2, m^2/s^2 (§3.3.5; invariant of eq. 3.2)."""
    return v**2 - (omega * delta) ** 2  # §3.3.5 tangent manifold (orbital energy)


def cotangent_manifold(delta, v, omega):
    """Cotangent-manifold label zeta = omega delta v, m^2/s^2 (§3.3.5).

    Its level sets are orthogonal to the tangent manifolds in the (v, omega delta) plane.
    """
    return omega * delta * v  # §3.3.5 cotangent manifold


def scaled_state(delta, v, omega, axis, direction):
    """(a, b) of the scaled phase plane; direction = +-1 reflects the state (a symmetry of eq. 3.2)."""
    if axis == SAGITTAL:
        return direction * v, direction * omega * delta
    if axis == LATERAL:
        return direction * omega * delta, direction * v
    raise ValueError(f"axis must be SAGITTAL (0) or LATERAL (1), got {axis!r}")


def unscaled_state(a, b, omega, axis, direction):
    """Inverse of scaled_state: (delta, v)."""
    if axis == SAGITTAL:
        return direction * b / omega, direction * a
    if axis == LATERAL:
        return direction * a / omega, direction * b
    raise ValueError(f"axis must be SAGITTAL (0) or LATERAL (1), got {axis!r}")


def _sqrt_complex(x, y):
    """Principal square root of x + i y as (re, im), without cancellation."""
    r = jnp.hypot(x, y)
    big_re = jnp.sqrt(jnp.maximum(0.5 * (r + x), 0.0))
    big_im = jnp.sqrt(jnp.maximum(0.5 * (r - x), 0.0))
    pos = x >= 0.0
    safe_re = jnp.where(big_re > 0.0, big_re, 1.0)
    safe_im = jnp.where(big_im > 0.0, big_im, 1.0)
    sgn = jnp.where(y >= 0.0, 1.0, -1.0)
    re = jnp.where(pos, big_re, jnp.where(big_im > 0.0, jnp.abs(y) / (2.0 * safe_im), 0.0))
    im = jnp.where(pos, jnp.where(big_re > 0.0, y / (2.0 * safe_re), 0.0), sgn * big_im)
    return re, im


def labels(a, b, a_nominal):
    """Riemannian labels (m, n), m/s, of a scaled state relative to the nominal z_n = a_nominal > 0."""
    e = a**2 - b**2  # Re w: tangent manifold
    m = jnp.where(a >= 0.0, jnp.sign(e) * jnp.sqrt(jnp.abs(e)), -jnp.hypot(a, b))
    _, n = _sqrt_complex(a_nominal**2, 2.0 * a * b)  # cotangent crosses nominal tangent
    return m, n


def state_from_labels(m, n, a_nominal):
    """Scaled state (a >= 0, b) with Riemannian labels (m, n): inverse of labels on a >= 0."""
    x = m * jnp.abs(m)
    y = 2.0 * n * jnp.sqrt(a_nominal**2 + n**2)
    return _sqrt_complex(x, y)


def _arc(s0, s1, c2):
    """Integral of |s| / (s^4 + 4 C^2)^(1/4) ds from s0 to s1 (one sign of s on the interval)."""
    lead = (1,) * jnp.ndim(s0)
    x = jnp.asarray(_GL_X, dtype=jnp.result_type(s0, float)).reshape(lead + (-1,))
    w = jnp.asarray(_GL_W, dtype=x.dtype).reshape(lead + (-1,))
    half = 0.5 * (s1 - s0)
    s = 0.5 * (s1 + s0)[..., None] + half[..., None] * x
    den = jnp.power(s**4 + 4.0 * c2[..., None], 0.25)
    f = jnp.where(den > 0.0, jnp.abs(s) / jnp.where(den > 0.0, den, 1.0), 1.0)
    return half * jnp.sum(w * f, axis=-1)


def riemannian_distance(delta, v, omega, nominal_delta, nominal_v, axis):
    """Signed Riemannian distance of a CoM state from the nominal tangent manifold (§3.3.5), m/s.

    The length of the cotangent manifold through the state, measured in the scaled phase plane,
    from the state to where it crosses the nominal manifold. Along Im w = 2C the line element is
    |dz| = |s| ds / (s^4 + 4 C^2)^(1/4) with s the tangent label, integrated by 32-point
    Gauss-Legendre on each side of s = 0. Positive when the state's tangent label is above the
    nominal one (sagittal: faster than nominal; lateral: farther from the foot). Exact for states
    moving in the nominal direction (a >= 0).

    Args:
      delta, v: CoM minus foot (m) and CoM velocity (m/s) on this axis.
      omega: omega_asym, 1/s. nominal_delta, nominal_v: the nominal apex state.
      axis: SAGITTAL or LATERAL (static).
    """
    direction = _direction(nominal_delta, nominal_v, axis)
    a, b = scaled_state(delta, v, omega, axis, direction)
    a_n, _ = scaled_state(nominal_delta, nominal_v, omega, axis, direction)
    m, _ = labels(a, b, a_n)
    m, a_n = jnp.broadcast_arrays(m, a_n)
    c2 = jnp.broadcast_to((a * b) ** 2, m.shape)
    lo, hi = jnp.minimum(m, a_n), jnp.maximum(m, a_n)
    neg = _arc(jnp.minimum(lo, 0.0), jnp.minimum(hi, 0.0), c2)
    pos = _arc(jnp.maximum(lo, 0.0), jnp.maximum(hi, 0.0), c2)
    return jnp.sign(m - a_n) * (neg + pos)


def _direction(nominal_delta, nominal_v, axis):
    ref = nominal_v if axis == SAGITTAL else nominal_delta
    return jnp.where(jnp.asarray(ref) >= 0.0, 1.0, -1.0)
