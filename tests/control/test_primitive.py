"""Primitive-tracking controller (bttamp.control._primitive): the Hermite reference against
closed forms, and the motor commands against the actuator limits and the feed-forward's
definition. Eager JAX on one C-MuJoCo state (no MJX compile)."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from bttamp.control import (
    PrimitiveConfig,
    PrimitiveReference,
    com_clock,
    make_primitive_controller,
    reference_at,
    virtual_outputs,
)
from bttamp.control._kinematics import cassie_kinematics
from bttamp.sim.cassie_model import build_model


def _cubic_reference(rng, nu=10):
    """Knots of y(t) = sum_p c_p t^p (cubic) and u(t) linear, two domains of 7 stage points."""
    c = rng.standard_normal((2, 4, 9))
    a, b = rng.standard_normal((2, nu)), rng.standard_normal((2, nu))
    t = np.stack([np.linspace(0, 0.4, 7), np.linspace(0, 0.3, 7) ** 1.2 / 0.3**0.2])  # uneven
    y = np.einsum("jpk,jnp->jnk", c, t[..., None] ** np.arange(4))
    dy = np.einsum("jpk,jnp->jnk", c[:, 1:] * np.arange(1, 4)[None, :, None],
                   t[..., None] ** np.arange(3))  # fmt: skip
    u = a[:, None] + b[:, None] * t[..., None]
    ref = PrimitiveReference(t=jnp.asarray(t), y=jnp.asarray(y), dy=jnp.asarray(dy),
                             u=jnp.asarray(u), stance=jnp.asarray(0), x=jnp.asarray(-0.2 + 0.5 * t),
                             vx=jnp.full(t.shape, 0.5))  # fmt: skip
    return ref, c, a, b, t


def test_hermite_reference_reproduces_a_cubic_and_holds_its_ends():
    """Cubic Hermite interpolation through (y, dy) knots is exact for a cubic: y_d, dy_d,
    ddy_d equal the polynomial's at any time; u_ff is the linear interpolant; past the end
    the end knot is held at zero rate (hip-yaw slots 1, 5 included: no wrap inside +-pi)."""
    rng = np.random.default_rng(0)
    ref, c, a, b, t = _cubic_reference(rng)
    at = jax.jit(reference_at)
    for j in (0, 1):
        for tq in rng.uniform(0, t[j, -1], 5):
            y, dy, ddy, u = at(ref, j, jnp.asarray(tq))
            pw = tq ** np.arange(4)
            np.testing.assert_allclose(y, pw @ c[j], atol=1e-5)
            np.testing.assert_allclose(dy, (np.arange(1, 4) * pw[:3]) @ c[j, 1:], atol=1e-4)
            np.testing.assert_allclose(ddy, (np.array([2, 6]) * pw[:2]) @ c[j, 2:], atol=1e-3)
            np.testing.assert_allclose(u, a[j] + b[j] * tq, atol=1e-5)
        y, dy, ddy, _ = at(ref, j, jnp.asarray(t[j, -1] + 0.05))
        np.testing.assert_allclose(y, ref.y[j, -1], atol=1e-5)
        assert np.all(np.asarray(dy) == 0) and np.all(np.asarray(ddy) == 0)


def test_com_clock_inverts_the_primitives_com_path():
    """Knots of a CoM moving at 0.5 m/s from 0.2 m behind the stance foot: the CoM clock of a
    robot whose CoM is x past the foot is (x + 0.2) / 0.5 s, its rate vx / 0.5 (1 at the
    primitive's speed), clipped to the domain at its ends."""
    ref, *_ = _cubic_reference(np.random.default_rng(2))
    clock = jax.jit(com_clock)
    for j in (0, 1):
        for x, vx in ((-0.15, 0.5), (-0.06, 0.8), (-0.1, 0.25)):
            t, rate = clock(ref, j, jnp.asarray(x), jnp.asarray(vx))
            np.testing.assert_allclose(t, (x + 0.2) / 0.5, atol=1e-5)
            np.testing.assert_allclose(rate, vx / 0.5, rtol=1e-5)
        t, _ = clock(ref, j, jnp.asarray(1.0), jnp.asarray(0.5))
        np.testing.assert_allclose(t, ref.t[j, -1], atol=1e-5)


@pytest.fixture(scope="module")
def plant():
    model = build_model()
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, model.key("home").id)
    d.qpos[2] += 0.02
    d.qvel[:] = np.random.default_rng(1).standard_normal(model.nv) * 0.1
    mujoco.mj_forward(model, d)
    return model, mjx.put_model(model), mjx.put_data(model, d)


def _own_reference(idx, data, scale, nu):
    """A reference whose every knot is the state's own outputs plus ``scale`` (rad or m)."""
    out = virtual_outputs(idx, cassie_kinematics(idx, data), data.qpos, 0, jnp.zeros(()))
    y = jnp.broadcast_to(out.y + scale, (2, 7, 9))
    u = jnp.broadcast_to(jnp.linspace(-300.0, 300.0, nu), (2, 7, nu))  # N m, past the limits
    t = jnp.tile(jnp.linspace(0, 0.4, 7), (2, 1))
    return PrimitiveReference(t=t, y=y, dy=jnp.zeros((2, 7, 9)), u=u, stance=jnp.asarray(0),
                              x=-0.2 + 0.5 * t, vx=jnp.full((2, 7), 0.5))  # fmt: skip


def test_motor_commands_stay_within_the_actuator_limits(plant):
    """Desired outputs 0.3 rad / m off every output (motor side), and the primitive
    feed-forward at up to 300 N m, the stance foot's included: every motor command is inside
    its ctrlrange and the saturated ones are counted."""
    model, mx, data = plant
    lo, hi = model.actuator_ctrlrange.T
    cfg = PrimitiveConfig(feedforward="primitive", stance_foot_ff=True, springs="none")
    with jax.disable_jit():
        ctl = make_primitive_controller(model, mx, cfg, 5e-4)
        ref = _own_reference(ctl.indices, data, 0.3, model.nu)
        ctrl, st = ctl.step(ctl.init(ref), data, ref)
    ctrl, sat = np.asarray(ctrl), np.asarray(st.sat_count)
    assert np.all(ctrl >= lo - 1e-6) and np.all(ctrl <= hi + 1e-6)
    assert sat.sum() >= 1 and np.all(sat[(ctrl > lo + 1e-6) & (ctrl < hi - 1e-6)] == 0)


def test_zero_error_primitive_feedforward_is_the_primitives_torque(plant):
    """With the desired outputs equal to the state's own outputs and rates (e = de = 0 up to
    the motor-side rates: gains set to zero), the command is the primitive's joint torque
    divided by the gear on every controlled motor (definition of ``feedforward="primitive"``)."""
    model, mx, data = plant
    cfg = PrimitiveConfig(kp=(0.0,) * 9, kd=(0.0,) * 9, feedforward="primitive")
    with jax.disable_jit():
        ctl = make_primitive_controller(model, mx, cfg, 5e-4)
        ref = _own_reference(ctl.indices, data, 0.0, model.nu)
        ref = ref._replace(u=ref.u * 0.1)  # inside the limits
        ctrl, _ = ctl.step(ctl.init(ref), data, ref)
    want = np.asarray(ref.u[0, 0]) / model.actuator_gear[:, 0]
    want[ctl.indices.motor_act[0, 4]] = 0.0  # passive stance foot
    np.testing.assert_allclose(np.asarray(ctrl), want, atol=1e-5)
