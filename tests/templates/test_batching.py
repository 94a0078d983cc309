"""jit(vmap(.)) in float32 agrees with the unbatched float64 reference, without recompiling."""

import jax
import jax.numpy as jnp
import numpy as np

import bttamp.templates as T

OMEGA = float(np.sqrt(9.81 / 0.9))  # Cassie-like apex height 0.9 m

M, H = 32.0, 0.9


def _online(d, v, L, t_rem):
    """What the 2 kHz loop evaluates per robot: eq. 3.4 recalculation and an ALIP footstep."""
    r = T.recalculate_apex(d, v, 0.15, 0.3, OMEGA)
    _, L_end = T.alip_propagate(d, L, t_rem, M, H)
    foot = T.foot_placement(L_end, 15.0, 0.35, M, H)
    sag = T.sagittal_partition(OMEGA, 0.5, 0.05, 0.15)
    return r.v_apex, r.code, foot, T.cell_of(sag, d, v)


def test_jit_vmap_float32_matches_float64_reference(rng):
    n = 64
    d, v = rng.uniform(-0.08, 0.08, n), rng.uniform(0.2, 0.9, n)
    L, t_rem = rng.uniform(5.0, 20.0, n), rng.uniform(0.0, 0.3, n)
    one = jax.jit(_online)  # unbatched float64 reference
    ref = [one(*(x[i] for x in (d, v, L, t_rem))) for i in range(3)]
    ref = [np.array(c) for c in zip(*ref, strict=True)]
    with jax.enable_x64(False):
        f = jax.jit(jax.vmap(_online))
        args = [jnp.asarray(x, jnp.float32) for x in (d, v, L, t_rem)]
        out = f(*args)
        assert out[0].dtype == jnp.float32 and out[2].dtype == jnp.float32
        f(*[a + 0.01 for a in args])
        assert f._cache_size() == 1  # a second call does not recompile
    np.testing.assert_allclose(out[0][:3], ref[0], rtol=1e-4)
    np.testing.assert_array_equal(out[1][:3], ref[1])
    np.testing.assert_allclose(out[2][:3], ref[2], rtol=1e-4, atol=1e-5)
    np.testing.assert_array_equal(out[3][:3], ref[3])
