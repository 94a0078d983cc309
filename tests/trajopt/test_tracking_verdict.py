"""The tracking verdict's end-apex reference: the primitive's own end CoM state on the full
model (``tracking_inputs``' ``end_com`` / ``end_com_vel``) when present, else the keyframe
parameters (pure numpy, by the definition in ``_tracking.track_verdict``)."""

import numpy as np
import pytest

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


def test_cell_end_test_is_table_cell_membership():
    """``end_test="cell"``: the end apex passes iff it lies in the transition's table cells
    (ns, nl). Three transitions (left, right, right stance) whose robots end exactly at the
    centres of their (ns, nl) (``cell_centre``, turned into the world frame as the
    candidates' end keyframes are: world lateral = -stance_sign(f) x table lateral) relative
    to where they landed; then one moves a full sagittal position cell width forward (the
    neighbouring cell by the partition's construction) and one a full lateral velocity width."""
    from bttamp.templates import cell_centre
    from bttamp.trajopt._candidates import CandidateSpec
    from bttamp.trajopt._tracking import end_cells

    spec = CandidateSpec()
    sag, lat = parts = spec.partitions()
    index = np.array([[6, 4, 0, 6, 4, 1, 0], [5, 1, 1, 6, 5, 1, 0], [6, 4, 1, 2, 5, 1, 0]])
    k = len(index)
    si = np.where(index[:, 2] == 1, 1.0, -1.0)
    dx, vx = (np.asarray(a) for a in cell_centre(sag, index[:, 3]))
    dl, vl = (np.asarray(a) for a in cell_centre(lat, index[:, 4]))
    pos, vel = np.c_[dx, -si * dl], np.c_[vx, -si * vl]
    land = np.tile([0.3, 0.05, 0.02], (k, 1))
    inputs = {"stance": index[:, 2], "target": land, "end_pos": pos, "end_vel": vel,
              "index": index}  # fmt: skip
    end = {"fallen": np.zeros(k, bool), "ok": np.ones(k, bool), "step_count": np.ones(k, int),
           "stance": 1 - index[:, 2], "td_pos": land, "stance_foot": land,
           "com": land + np.c_[pos, np.full(k, 0.86)],
           "com_vel": np.c_[vel, np.zeros(k)]}  # fmt: skip
    cs, cl = end_cells(end, inputs, parts)
    assert cs.tolist() == index[:, 3].tolist() and cl.tolist() == index[:, 4].tolist()
    end["com"][1, 0] += spec.sag_pos_margin
    end["com_vel"][2, 1] -= si[2] * spec.lat_vel_margin  # table lateral v = -si * world vy
    v = track_verdict(end, inputs, TrackConfig(end_test="cell"), parts)
    assert v["end_cell"][1, 0] == index[1, 3] + spec.n_vel  # next position band, same speed
    assert v["end_cell"][2, 1] != index[2, 4]  # (phase-space coordinates: v moves both)
    assert v["tracked"].tolist() == [True, False, False]
    assert v["reason"].tolist() == [
        "",
        "end apex off its table cell",
        "end apex off its table cell",
    ]
    with pytest.raises(ValueError, match="end_test='cell' needs partitions"):
        track_verdict(end, inputs, TrackConfig(end_test="cell"))
