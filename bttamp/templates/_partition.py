"""Riemannian partitions of one CoM phase-space axis (thesis definition 3.3.1, §3.3.5).

R = R_position x R_velocity, default {n, z, p} x {zero, slow, medium, fast} = 12 cells per axis,
at any resolution. Cells are rectangles in the Riemannian coordinates (position, velocity) of
_manifold: bounded by tangent manifolds (PIPM trajectories) on one side and cotangent manifolds on
the other, so in phase space they are curvilinear. Coordinates:

- sagittal: position = offset (m) where the state's cotangent manifold crosses the nominal
  trajectory, relative to the foot; velocity = signed apex speed sign(E) sqrt|E| (m/s);
- lateral: position = distance of closest approach to the foot sign(-E) sqrt|E| / omega (m);
  velocity = velocity (m/s) where the state's cotangent crosses the nominal lateral trajectory,
  positive away from the stance foot.

Both are expressed in the frame of the nominal direction (sagittal: walking direction; lateral: the
side of the foot the CoM is on, see keyframe.stance_sign). Lookup is a partition by construction:
the outermost cells extend to infinity, so every state falls in exactly one cell. The finite outer
edges only define the outer cells' centres. The robustness margin is the cell size (§3.3.5).
Cell index = position_index * n_velocity + velocity_index.
"""

import jax.numpy as jnp
import numpy as np
from flax import struct

from bttamp.templates._manifold import (
    LATERAL,
    SAGITTAL,
    labels,
    scaled_state,
    state_from_labels,
    unscaled_state,
)

POSITION_NAMES = ("n", "z", "p")  # default 3 position classes: negative, zero, positive
VELOCITY_NAMES = ("zero", "slow", "medium", "fast")  # default 4 velocity classes


@struct.dataclass
class PartitionSpec:
    """A Riemannian partition of one axis. Build with sagittal_partition / lateral_partition."""

    omega: jnp.ndarray  # () omega_asym, 1/s
    nominal_delta: jnp.ndarray  # () nominal apex CoM minus foot, m (lateral: > 0)
    nominal_v: jnp.ndarray  # () nominal apex velocity, m/s (sagittal: > 0)
    pos_edges: jnp.ndarray  # (n_pos + 1,) increasing position-coordinate edges, m
    vel_edges: jnp.ndarray  # (n_vel + 1,) increasing velocity-coordinate edges, m/s
    axis: int = struct.field(pytree_node=False, default=SAGITTAL)

    @property
    def n_pos(self) -> int:
        return self.pos_edges.shape[0] - 1

    @property
    def n_vel(self) -> int:
        return self.vel_edges.shape[0] - 1

    @property
    def n_cells(self) -> int:
        return self.n_pos * self.n_vel


def _check_edges(name, edges):
    e = np.asarray(edges, dtype=float)
    if e.ndim != 1 or e.size < 2 or not np.all(np.isfinite(e)) or np.any(np.diff(e) <= 0.0):
        raise ValueError(f"{name}: expected >= 2 finite, strictly increasing edges, got {e}")
    return e


def make_partition(omega, nominal_delta, nominal_v, pos_edges, vel_edges, axis):
    """Validate and build a PartitionSpec (host side). Raises ValueError naming the bad argument."""
    if axis not in (SAGITTAL, LATERAL):
        raise ValueError(f"axis: expected SAGITTAL (0) or LATERAL (1), got {axis!r}")
    if not float(omega) > 0.0:
        raise ValueError(f"omega: expected > 0, got {omega}")
    if axis == SAGITTAL and not float(nominal_v) > 0.0:
        raise ValueError(
            f"nominal_v: the sagittal nominal apex velocity must be > 0, got {nominal_v}"
        )
    if axis == LATERAL and not float(nominal_delta) > 0.0:
        raise ValueError(
            f"nominal_delta: the lateral nominal offset must be > 0, got {nominal_delta}"
        )
    pe, ve = _check_edges("pos_edges", pos_edges), _check_edges("vel_edges", vel_edges)
    f = jnp.asarray
    return PartitionSpec(f(omega), f(nominal_delta), f(nominal_v), f(pe), f(ve), axis=axis)


def _band(centre, width, n, mid):
    return centre + (np.arange(n + 1) - mid - 0.5) * width


def sagittal_partition(omega, v_apex, pos_margin, vel_margin, n_pos=3, n_vel=4):
    """Sagittal partition centred on the nominal apex (delta = 0, v = v_apex) (§3.3.5).

    Position: n_pos cells of width pos_margin (m), the middle one (index n_pos // 2) centred on the
    foot. Velocity: one 'zero' cell symmetric about 0, then n_vel - 1 cells of width vel_margin
    (m/s), the one at index n_vel // 2 centred on v_apex ('medium' for the default 4).
    """
    if n_pos < 1 or n_vel < 2:
        raise ValueError(f"n_pos >= 1 and n_vel >= 2 expected, got n_pos={n_pos}, n_vel={n_vel}")
    pos = _band(0.0, pos_margin, n_pos, n_pos // 2)
    moving = _band(v_apex, vel_margin, n_vel - 1, n_vel // 2 - 1)
    if moving[0] <= 0.0:
        raise ValueError(
            f"vel_margin={vel_margin}: {n_vel - 1} moving cells around v_apex={v_apex} reach "
            f"below zero velocity (lowest edge {moving[0]:.3f}); use a smaller margin"
        )
    vel = np.concatenate([[-moving[0]], moving])
    return make_partition(omega, 0.0, v_apex, pos, vel, SAGITTAL)


def lateral_partition(omega, offset, pos_margin, vel_margin, n_pos=3, n_vel=4, symmetric=False):
    """Lateral partition centred on the nominal lateral apex (delta = offset > 0, v = 0).

    Position: n_pos cells of width pos_margin (m), the middle one centred on `offset`.
    Velocity: a 'zero' cell [-vel_margin/2, vel_margin/2), then n_vel - 1 cells of width
    vel_margin moving away from the stance foot; the lowest cell also holds every velocity toward
    the foot. symmetric=True adds n_vel - 1 mirrored cells toward the foot (2 n_vel - 1 in all);
    use it where pushes toward the stance leg matter (crossed-leg recovery): with the default,
    such velocities fall in the 'zero' class. For steady walking to be a fixed point of T_SE,
    take offset = periodic_gait(omega, v_apex, step_length, step_width).lateral_offset.
    """
    if n_pos < 1 or n_vel < 1:
        raise ValueError(f"n_pos >= 1 and n_vel >= 1 expected, got n_pos={n_pos}, n_vel={n_vel}")
    pos = _band(offset, pos_margin, n_pos, n_pos // 2)
    if symmetric:
        vel = _band(0.0, vel_margin, 2 * n_vel - 1, n_vel - 1)
    else:
        vel = _band(0.0, vel_margin, n_vel, 0)
    return make_partition(omega, offset, 0.0, pos, vel, LATERAL)


def _scaled(spec, delta, v):
    a, b = scaled_state(delta, v, spec.omega, spec.axis, 1.0)
    a_n, _ = scaled_state(spec.nominal_delta, spec.nominal_v, spec.omega, spec.axis, 1.0)
    return a, b, a_n


def coordinates(spec, delta, v):
    """Riemannian coordinates (position m, velocity m/s) of a state (delta m, v m/s)."""
    a, b, a_n = _scaled(spec, delta, v)
    m, n = labels(a, b, a_n)
    if spec.axis == SAGITTAL:
        return n / spec.omega, m
    return m / spec.omega, n


def state_from_coordinates(spec, pos, vel):
    """Phase-space state (delta, v) with the given Riemannian coordinates (inverse of coordinates)."""
    _, _, a_n = _scaled(spec, 0.0, 0.0)
    if spec.axis == SAGITTAL:
        m, n = vel, pos * spec.omega
    else:
        m, n = pos * spec.omega, vel
    a, b = state_from_labels(m, n, a_n)
    return unscaled_state(a, b, spec.omega, spec.axis, 1.0)


def _index(edges, x):
    inner = jnp.reshape(edges[1:-1], (1,) * x.ndim + (-1,))
    return jnp.sum(x[..., None] >= inner, axis=-1).astype(jnp.int32)


def cell_indices(spec, delta, v):
    """(position_index, velocity_index) of the cell holding each state, int32."""
    pos, vel = coordinates(spec, jnp.asarray(delta), jnp.asarray(v))
    return _index(spec.pos_edges, pos), _index(spec.vel_edges, vel)


def cell_of(spec, delta, v):
    """Flat cell index (position_index * n_vel + velocity_index) of each state, int32."""
    i, j = cell_indices(spec, delta, v)
    return i * spec.n_vel + j


def cell_bounds(spec, cell):
    """(pos_lo, pos_hi, vel_lo, vel_hi) coordinate edges of a flat cell (outer cells: -inf/+inf)."""
    i, j = jnp.asarray(cell) // spec.n_vel, jnp.asarray(cell) % spec.n_vel
    inf = jnp.asarray(jnp.inf, spec.pos_edges.dtype)

    def lo_hi(edges, k, n):
        lo = jnp.where(k == 0, -inf, edges[k])
        hi = jnp.where(k == n - 1, inf, edges[k + 1])
        return lo, hi

    return (*lo_hi(spec.pos_edges, i, spec.n_pos), *lo_hi(spec.vel_edges, j, spec.n_vel))


def cell_centre(spec, cell):
    """Phase-space state (delta, v) at the centre of a flat cell (midpoint of its finite edges)."""
    i, j = jnp.asarray(cell) // spec.n_vel, jnp.asarray(cell) % spec.n_vel
    pos = 0.5 * (spec.pos_edges[i] + spec.pos_edges[i + 1])
    vel = 0.5 * (spec.vel_edges[j] + spec.vel_edges[j + 1])
    return state_from_coordinates(spec, pos, vel)


def cell_margin(spec, delta, v):
    """Robustness margin left in the state's cell: coordinate distance to the nearest cell edge.

    Returns (position margin m, velocity margin m/s); inf toward an unbounded outer side.
    """
    pos, vel = coordinates(spec, jnp.asarray(delta), jnp.asarray(v))
    p_lo, p_hi, v_lo, v_hi = cell_bounds(spec, cell_of(spec, delta, v))
    return jnp.minimum(pos - p_lo, p_hi - pos), jnp.minimum(vel - v_lo, v_hi - vel)


def nominal_cell(spec):
    """(position_index, velocity_index) of the nominal apex state's cell."""
    return cell_indices(spec, spec.nominal_delta, spec.nominal_v)
