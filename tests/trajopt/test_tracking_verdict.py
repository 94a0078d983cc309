"""The tracking verdict's end-apex reference: the primitive's own end CoM state on the full
model (``tracking_inputs``' ``end_com`` / ``end_com_vel``) when present, else the keyframe
parameters (pure numpy, by the definition in ``_tracking.track_verdict``)."""

import numpy as np

from bttamp.trajopt import TrackConfig, track_verdict


def test_end_reference_is_the_primitives_full_model_apex_when_given():
    k, c = 3, TrackConfig()
    target = np.tile([0.3, 0.05, 0.02], (k, 1))
    params = {"stance": np.zeros(k, int), "target": target, "end_pos": np.tile([0.0, -0.2], (k, 1)),
              "end_vel": np.tile([0.5, -0.5], (k, 1))}  # fmt: skip
    full = dict(params, end_com=target + [0.006, -0.21, 0.86],
                end_com_vel=np.tile([0.52, -0.48, 0.0], (k, 1)))  # fmt: skip
    land = target + [0.01, -0.01, 0.0]  # touch-down 1.4 cm off the target, inside foot_tol
    end = {"fallen": np.zeros(k, bool), "ok": np.ones(k, bool), "step_count": np.ones(k, int),
           "stance": np.ones(k, int), "td_pos": land, "stance_foot": land,
           "com": land + [0.006, -0.21, 0.86],
           "com_vel": np.tile([0.52, -0.48, 0.0], (k, 1))}  # fmt: skip
    end["com"][1, 1] += 1.5 * c.pos_tol[1]  # off the full-model apex by 1.5 lateral cells
    end["com_vel"][2, 0] += 1.5 * c.vel_tol[0]
    v = track_verdict(end, full, c)
    np.testing.assert_allclose(v["pos_err"][0], 0.0, atol=1e-12)  # relative to where it landed
    np.testing.assert_allclose(v["vel_err"][0], 0.0, atol=1e-12)
    assert v["tracked"].tolist() == [True, False, False]
    p = track_verdict(end, params, c)  # keyframe parameters: 6 mm / 0.02 m/s further off
    np.testing.assert_allclose(p["pos_err"][0], [0.006, -0.01], atol=1e-12)
    np.testing.assert_allclose(p["vel_err"][0], [0.02, 0.02], atol=1e-12)
    np.testing.assert_allclose(v["foot_err"], np.hypot(0.01, 0.01), atol=1e-12)
