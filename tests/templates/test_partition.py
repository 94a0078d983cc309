"""Riemannian partitions (definition 3.3.1): a partition at any resolution, walls on manifolds."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import bttamp.templates as T

OMEGA = float(np.sqrt(9.81 / 0.9))  # Cassie-like apex height 0.9 m


def _specs():
    return [
        T.sagittal_partition(OMEGA, 0.5, 0.05, 0.15),
        T.sagittal_partition(OMEGA, 0.6, 0.03, 0.1, n_pos=5, n_vel=7),
        T.lateral_partition(OMEGA, 0.09, 0.02, 0.06, n_pos=8, n_vel=5, symmetric=True),
        T.lateral_partition(OMEGA, 0.09, 0.03, 0.1),
    ]


@jax.jit
def _check(spec, d, v):
    cells = jnp.arange(spec.n_cells)
    cd, cv = T.cell_centre(spec, cells)
    own = T.cell_of(spec, cd, cv)
    pos, vel = T.coordinates(spec, d, v)
    p_lo, p_hi, v_lo, v_hi = T.cell_bounds(spec, cells)
    lo_hi = [x[None, :] for x in (p_lo, p_hi, v_lo, v_hi)]
    p_lo, p_hi, v_lo, v_hi = lo_hi
    inside = (
        (pos[:, None] >= p_lo)
        & (pos[:, None] < p_hi)
        & (vel[:, None] >= v_lo)
        & (vel[:, None] < v_hi)
    )
    return own, inside, T.cell_of(spec, d, v)


def test_partition_property_and_centres_map_to_themselves(rng):
    # states near the apex and far away, including reversed velocities and crossed sides
    d = np.concatenate([rng.uniform(-0.2, 0.3, 400), rng.uniform(-3, 3, 100)])
    v = np.concatenate([rng.uniform(-0.3, 1.2, 400), rng.uniform(-5, 5, 100)])
    for spec in _specs()[:3]:  # the default lateral 3 x 4 is covered by test_keyframe
        own, inside, cell = _check(spec, d, v)
        np.testing.assert_array_equal(own, np.arange(spec.n_cells))
        np.testing.assert_array_equal(inside.sum(axis=1), 1)  # exactly one cell per state
        np.testing.assert_array_equal(np.argmax(inside, axis=1), cell)
        assert len(np.unique(cell)) > spec.n_cells // 2  # the sample spreads over the cells


@jax.jit
def _walls(sag, lat, ys, yl, p, q):
    _, vel = T.coordinates(sag, ys[0], ys[1])
    pos, _ = T.coordinates(lat, yl[0], yl[1])
    back = T.coordinates(sag, *T.state_from_coordinates(sag, p, q))
    cd, cv = T.cell_centre(sag, 6)  # (z, medium): the nominal apex
    return vel, pos, back, (cd, cv), T.cell_margin(sag, cd, cv), T.nominal_cell(sag)


def test_cell_walls_follow_the_pipm_manifolds():
    # along an integrated PIPM trajectory the tangent coordinate is constant: sagittal velocity
    # coordinate (apex speed), lateral position coordinate (closest approach)
    f = lambda _, s: [s[1], OMEGA**2 * s[0]]
    sag, lat = _specs()[0], _specs()[3]
    tol = dict(method="DOP853", rtol=1e-12, atol=1e-13, t_eval=np.linspace(0, 0.4, 9))
    ys = solve_ivp(f, (0, 0.4), [-0.08, 0.52], **tol).y
    yl = solve_ivp(f, (0, 0.4), [0.12, -0.2], **tol).y
    p, q = np.meshgrid(np.linspace(-0.1, 0.1, 3), np.linspace(-0.2, 0.9, 3))
    vel, pos, back, centre, margin, nominal = _walls(sag, lat, ys, yl, p, q)
    np.testing.assert_allclose(vel, vel[0], rtol=1e-9)
    np.testing.assert_allclose(pos, pos[0], rtol=1e-9)
    # the inverse map: coordinates -> state -> coordinates
    np.testing.assert_allclose(back, [p, q], atol=1e-12)
    # margins: half the cell size at the centre of an inner cell
    np.testing.assert_allclose(centre, [0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(margin, [0.025, 0.075], atol=1e-12)
    assert tuple(int(i) for i in nominal) == (1, 2)


def test_validation_names_the_argument():
    with pytest.raises(ValueError, match="vel_margin"):
        T.sagittal_partition(OMEGA, 0.3, 0.05, 0.2)
    with pytest.raises(ValueError, match="pos_edges"):
        T.make_partition(OMEGA, 0.0, 0.5, [0.0, 0.0], [0.0, 1.0], T.SAGITTAL)
    with pytest.raises(ValueError, match="nominal_delta"):
        T.lateral_partition(OMEGA, -0.1, 0.03, 0.1)
