"""Per-law walking defaults, the experiments' per-law section fields, and the pelvis yaw rate.

Cheap (no MJX compile): the config semantics are checked against their definitions, the yaw
rate against a finite difference of the ZYX yaw along the body-frame angular velocity.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bttamp.config import _parse_override, parse_override
from bttamp.control import LAW_DEFAULTS, WalkingConfig, pelvis_yaw_rate
from bttamp.experiments.walk_common import WalkingSection


def test_for_law_applies_law_defaults_then_overrides():
    pas = WalkingConfig.for_law("passivity")
    for key, value in LAW_DEFAULTS["passivity"].items():
        assert getattr(pas, key) == value
    assert WalkingConfig.for_law("pd") == WalkingConfig(law="pd")
    assert WalkingConfig.for_law("passivity", max_step=0.7).max_step == 0.7
    with pytest.raises(ValueError, match="for_law"):
        WalkingConfig.for_law("mpc")


def test_walking_section_per_law_fields():
    """Shared fields reach every law; passivity_* fields only the passivity law, and win."""
    section = WalkingSection(step_width=0.22, passivity_step_period=0.33, passivity_max_step=0.9)
    pd, pas = section.walking_config(law="pd"), section.walking_config(law="passivity")
    assert pd.step_width == pas.step_width == 0.22
    assert pd.step_period == WalkingConfig().step_period and pd.max_step == WalkingConfig().max_step
    assert (pas.step_period, pas.max_step) == (0.33, 0.9)
    # Unset passivity fields fall back to LAW_DEFAULTS, not to the PD values.
    assert WalkingSection().walking_config(law="passivity") == WalkingConfig.for_law("passivity")
    assert WalkingSection(law="passivity").walking_config().law == "passivity"


def test_parse_override_public_and_old_name():
    assert parse_override("walking.step_period=0.3") == (["walking", "step_period"], 0.3)
    assert parse_override("speeds=[0.5, 1.0]") == (["speeds"], [0.5, 1.0])
    assert _parse_override is parse_override


def test_pelvis_yaw_rate_matches_finite_difference():
    rng = np.random.default_rng(0)
    h = 1e-6
    rots = Rotation.from_euler("ZYX", rng.uniform(-0.6, 0.6, (5, 3)))
    omegas = rng.normal(size=(5, 3))
    ahead = rots * Rotation.from_rotvec(omegas * h)  # body-frame rate: R exp([w] h)
    fd = (ahead.as_euler("ZYX")[:, 0] - rots.as_euler("ZYX")[:, 0]) / h
    got = jax.vmap(pelvis_yaw_rate)(jnp.asarray(rots.as_matrix()), jnp.asarray(omegas))
    np.testing.assert_allclose(np.asarray(got), fd, rtol=1e-4, atol=1e-5)


def test_walking_section_step_timing_fields_and_push_demo_old_keys():
    """The section carries WalkingConfig's step-timing / lateral-gain fields; push_demo's old
    top-level spellings move into it (and contradict it only with an error)."""
    from bttamp.experiments.push_demo import Config as PushConfig
    from bttamp.experiments.push_demo import walking_config

    wc = WalkingSection(step_timing=True, step_timing_tol=0.02,
                        speed_integral_lateral_gain=0.1).walking_config()  # fmt: skip
    assert (wc.step_timing, wc.step_timing_tol, wc.speed_integral_lateral_gain) == (True, 0.02, 0.1)
    assert wc.step_timing_min_left == WalkingConfig().step_timing_min_left
    old = PushConfig(step_timing=True, step_timing_min_left=0.1, speed_integral_lateral_gain=0.0)
    new = PushConfig(walking=dict(step_timing=True, step_timing_min_left=0.1,
                                  speed_integral_lateral_gain=0.0))  # fmt: skip
    assert old.walking == new.walking and walking_config(old) == walking_config(new)
    assert old.step_timing is None and walking_config(old).step_timing is True
    assert PushConfig(step_timing=True, walking=dict(step_timing=True)).walking.step_timing
    with pytest.raises(ValueError, match="walking.step_timing only"):
        PushConfig(step_timing=True, walking=dict(step_timing=False))


def test_speed_integral_update_holds_during_a_ramp():
    """Closed forms: the clipped Euler step of the integral; held while the command moves
    faster than the hold rate (1 m/s^2 ramp at dt 0.5 ms: 5e-4 m/s per tick)."""
    from bttamp.control import speed_integral_update

    v_int, err, dt = jnp.array([0.1, -0.2]), jnp.array([0.4, 1.0]), 5e-4
    gain = jnp.array([0.5, 0.0])
    flat = jnp.array([1.0, 0.0])
    free = speed_integral_update(v_int, err, gain, dt, 0.5, flat, flat)
    np.testing.assert_allclose(free, [0.1 + 0.5 * dt * 0.4, -0.2], rtol=1e-6)
    np.testing.assert_allclose(
        speed_integral_update(jnp.array([0.5, 0.0]), err, 0.5, 1.0, 0.5, flat, flat), [0.5, 0.5]
    )  # clip at the limit
    ramp_prev = flat - 1.0 * dt  # the command grew at 1 m/s^2 since the last tick
    held = speed_integral_update(v_int, err, gain, dt, 0.5, flat, ramp_prev, hold_rate=0.1)
    np.testing.assert_array_equal(held, v_int)
    slow = speed_integral_update(v_int, err, gain, dt, 0.5, flat, ramp_prev, hold_rate=2.0)
    np.testing.assert_allclose(slow, free)  # slower than the hold rate: integrates
    np.testing.assert_allclose(speed_integral_update(v_int, err, gain, dt, 0.5, flat, ramp_prev),
                               free)  # fmt: skip
    assert WalkingConfig().speed_integral_hold_rate is None
