"""The apex swing-foot constraint (``OWSConfig.swing_apex``) that makes an OWS primitive start
and end where a walking controller's swing is mid-step: checked on the shared nominal solve
with the TO model's C MuJoCo kinematics (a second implementation of the casadi ``feet`` rows
the NLP uses), and the fingerprint-stable config repr."""

import dataclasses

import mujoco
import numpy as np
import pytest

from bttamp.trajopt import OWSConfig, _cassie_model, _ows


def _foot_points(to, q, leg):
    """(2, 3) toe and heel capsule points of ``leg``'s foot, world, m (C MuJoCo)."""
    d = mujoco.MjData(to.mj_model)
    d.qpos[:] = q
    mujoco.mj_kinematics(to.mj_model, d)
    b = to.mj_model.body(f"{leg}-foot").id
    R = d.xmat[b].reshape(3, 3)
    return np.array([d.xpos[b] + R @ np.asarray(p) for p in (_cassie_model.FOOT_TOE,
                                                             _cassie_model.FOOT_HEEL)])  # fmt: skip


def test_swing_foot_is_mid_swing_at_both_apexes(ows_problem, nominal, nominal_solved):
    """At the start apex (swing w, stance s at the origin) and the end apex (swing s, stance w
    at the foot placement) the swing toe and heel are swing_apex_height above the ground and
    the swing-foot centre is within swing_apex_box of the stance-foot centre (to 1e-3, the
    solver's tolerance); without the rows the same solve left the foot 0.38-0.5 m high and
    0.81 m to the side (module docstring of _ows)."""
    c, to = ows_problem.config, ows_problem.model
    assert c.swing_apex
    sol, _ = nominal_solved
    assert sol.feasible, sol.reason
    s = nominal.stance
    w = _cassie_model.LEGS[1 - _cassie_model.LEGS.index(s)]
    lo, hi = c.swing_apex_height
    for q, swing, stance, centre in (
        (sol.q[0][:, 0], w, s, np.zeros(2)),
        (sol.q[1][:, -1], s, w, np.asarray(nominal.step, float)),
    ):
        pts = _foot_points(to, q, swing)
        z = pts[:, 2] - _cassie_model.FOOT_RADIUS
        assert np.all(z >= lo - 1e-3) and np.all(z <= hi + 1e-3), (swing, z)
        off = pts[:, :2].mean(0) - centre
        assert np.all(np.abs(off) <= np.asarray(c.swing_apex_box) + 1e-3), (swing, off)
        st = _foot_points(to, q, stance)  # the stance foot is flat at its placement
        np.testing.assert_allclose(st[:, :2].mean(0), centre, atol=1e-3)
        np.testing.assert_allclose(st[:, 2], _cassie_model.FOOT_RADIUS, atol=1e-3)


def test_repr_without_swing_apex_is_the_old_fingerprint():
    """Gait-library sweeps are fingerprinted by repr(OWSConfig): off, the three swing-apex
    fields are left out (the repr the dataclass made before they existed), on, all are in;
    later fields at their pre-existing value (``_ows._OLD_DEFAULTS``) are left out too."""
    off = OWSConfig(swing_apex=False)
    old = {k for k, v in _ows._OLD_DEFAULTS.items() if getattr(off, k) == v}
    names = [f.name for f in dataclasses.fields(off)
             if not f.name.startswith("swing_apex") and f.name not in old]  # fmt: skip
    expected = "OWSConfig(" + ", ".join(f"{n}={getattr(off, n)!r}" for n in names) + ")"
    assert repr(off) == expected
    on = repr(OWSConfig())
    assert all(f"{n}=" in on for n in _ows._SWING_APEX_FIELDS)
    assert repr(OWSConfig(swing_apex_box=(0.1, 0.3))) != on
    with pytest.raises(ValueError, match="swing_apex_height"):
        OWSConfig(swing_apex_height=(0.2, 0.1))
