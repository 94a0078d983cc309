"""Left-right mirroring (bttamp.trajopt._mirror): the coordinate map against MuJoCo forward
kinematics, and the right-stance OWS NLP against the mirrored left-stance solution - the
symmetry behind ``feasibility_table(mirror=True)``."""

import mujoco
import numpy as np
import pytest

from bttamp.trajopt import mirror_coordinates, mirror_transition, mirror_vector
from bttamp.trajopt._cassie_model import FOOT_TOE
from bttamp.trajopt._mirror import S, partner_name


def _random_q(model, rng):
    tree = model.tree
    q = np.zeros(tree.nq)
    q[:3] = rng.normal(size=3) * [0.3, 0.3, 0.1] + [0, 0, 0.9]
    q[3:6] = rng.uniform(-0.3, 0.3, size=3)
    for j in range(6, len(tree.joint_names)):
        lo, hi = tree.jnt_range[j] if tree.jnt_limited[j] else (-1.0, 1.0)
        q[tree.jnt_qposadr[j]] = rng.uniform(lo, hi)
    return q


def test_mirror_map_reflects_forward_kinematics(ows_problem):
    """Every body (and each toe point) of the mirrored configuration is the reflection of its
    partner's, at random configurations; the map is an involution."""
    model = ows_problem.model
    m = model.mj_model
    perm, sign = mirror_coordinates(model)
    np.testing.assert_array_equal(sign[perm] * sign, np.ones_like(sign))  # M M = I
    assert set(np.flatnonzero(sign < 0)) >= {1, 3, 5}  # base y, yaw, roll
    d1, d2, rng = mujoco.MjData(m), mujoco.MjData(m), np.random.default_rng(0)
    for _ in range(3):
        q = _random_q(model, rng)
        d1.qpos[:], d2.qpos[:] = q, sign * q[perm]
        np.testing.assert_allclose(sign * d2.qpos[perm], q, atol=0)
        mujoco.mj_kinematics(m, d1)
        mujoco.mj_kinematics(m, d2)
        for b in range(1, m.nbody):
            pb = m.body(partner_name(m.body(b).name)).id
            np.testing.assert_allclose(d2.xpos[pb], S @ d1.xpos[b], atol=1e-9)
        for leg, other in (("left", "right"), ("right", "left")):
            b, pb = m.body(f"{leg}-foot").id, m.body(f"{other}-foot").id
            toe = d1.xpos[b] + d1.xmat[b].reshape(3, 3) @ FOOT_TOE
            toe_m = d2.xpos[pb] + d2.xmat[pb].reshape(3, 3) @ FOOT_TOE
            np.testing.assert_allclose(toe_m, S @ toe, atol=1e-9)


def _p(tr):
    return np.r_[tr.start.com_pos, tr.start.com_vel, tr.end.com_pos, tr.end.com_vel, tr.step]


# constraint groups that depend on the mass distribution, and how far the mirrored solution may
# violate them: the menagerie model is not exactly mirror-symmetric in its inertias (e.g. the
# pelvis and both hip-roll bodies have their CoM at y = +0.3 mm / +0.1 mm, not mirrored), which
# measured 0.08 N m (dynamics), 2.3e-3 (reset map) and 0.24 mm (CoM keyframes); the dynamics
# rows' share scales with the solution's accelerations: 0.204 N m on the session-4 nominal solve
# (swing-apex rows on, block Hessian), against peak torques near 90 N m
INERTIAL = {"dynamics0": 0.5, "dynamics1": 0.5, "reset_map": 1e-2, "keyframe_start_pos": 1e-3,
            "keyframe_end_pos": 1e-3, "keyframe_start_vel": 1e-3, "keyframe_end_vel": 1e-3}  # fmt: skip


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_right_stance_nlp_is_the_mirror_of_left(ows_problem, nominal_solved, nominal):
    """The mirrored left-stance solution, in the right-stance NLP of the mirrored transition,
    has the same cost and the same violation in every geometric constraint group (contacts,
    loops, collocation, friction, self-collision, bounds); the mass-dependent groups differ
    only by the model's inertial asymmetry (INERTIAL). The unmirrored vector is far off."""
    sol, _ = nominal_solved
    assert sol.feasible, sol.reason
    mt = mirror_transition(nominal)
    assert mt.stance == "right" and mt.step == (nominal.step[0], -nominal.step[1])
    nl, bl, Fl = ows_problem._graph("left")
    nr, br, Fr = ows_problem._graph("right")
    xr = mirror_vector(ows_problem, "left", sol.x)
    fl, gl = (np.array(v).ravel() for v in Fl(sol.x, _p(nominal)))
    fr, gr = (np.array(v).ravel() for v in Fr(xr, _p(mt)))
    np.testing.assert_allclose(fr, fl, rtol=1e-10)
    vl, vr = dict(nl.violations(gl, sol.x)), dict(nr.violations(gr, xr))
    assert vl.keys() == vr.keys() and set(INERTIAL) <= vl.keys()
    for k in vl:
        assert abs(vr[k] - vl[k]) < INERTIAL.get(k, 1e-9), (k, vl[k], vr[k])
    _, g_bad = (np.array(v).ravel() for v in Fr(sol.x, _p(mt)))
    assert max(dict(nr.violations(g_bad, sol.x)).values()) > 1e-2
    np.testing.assert_allclose(mirror_vector(ows_problem, "right", xr), sol.x, atol=0)
