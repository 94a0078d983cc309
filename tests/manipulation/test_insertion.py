"""Connector insertion (thesis §5.5): contact model, search trajectories, phases, trees, physics.

References: the closed forms of the search curves (Archimedean spiral, per-axis sines), scipy's
rotation vectors for Rodrigues' formula, the classification table of ``insertion_contact`` (its
definition), scripted contact states for the phase transitions and the BT semantics, and C
MuJoCo contact physics for the lock (the BNC lugs behind the sleeve hold a pull; without the
twist they do not).
"""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bttamp import bt
from bttamp.bt import FAILURE, RUNNING, SUCCESS
from bttamp.manipulation.knowledge import KnowledgeValidationError, load_knowledge
from bttamp.manipulation.knowledge import _generated as gen
from bttamp.manipulation.skills import insertion_phases as P
from bttamp.manipulation.skills import insertion_search as S
from bttamp.manipulation.skills import insertion_tree as T
from bttamp.manipulation.skills.insertion_contact import (
    BOTTOMED,
    CONTACT_STATES,
    ENTERED,
    FREE,
    JAMMED,
    MISSED,
    SURFACE,
    classify,
    connector_entry,
    connector_entry_xml,
    contact_model,
    params_from_entry,
    phase_params,
    pull_travel,
)
from bttamp.manipulation.skills.insertion_control import InsertionPlant
from bttamp.manipulation.skills.insertion_trial import run_trial
from bttamp.manipulation.skills.insertion_world import make_bench
from bttamp.sim import arm_connectors as ac

pytestmark = pytest.mark.timeout(60)


def _params(cat="bnc"):
    return params_from_entry(connector_entry(ac.connector_variants(cat)[0]))


# ------------------------------------------------------------------ search trajectories
def test_spiral_matches_eq_5_12_to_5_14_closed_form():
    db, dr = np.full(50, 0.3), np.full(50, 1e-4)
    p = S.spiral(db, dr)
    i = np.arange(1, 51)
    beta, r = 0.3 * i, 1e-4 * i  # eq. 5.14 summed
    # r Q(beta) (1, 1, 0) about z: radius sqrt(2) r at angle beta + pi/4, in the plane
    np.testing.assert_allclose(np.hypot(p[:, 0], p[:, 1]), math.sqrt(2) * r, rtol=1e-12)
    ang = np.unwrap(np.arctan2(p[:, 1], p[:, 0]))
    np.testing.assert_allclose(ang, beta + math.pi / 4, atol=1e-12)
    np.testing.assert_allclose(p[:, 2], 0.0, atol=1e-15)


def test_spiral_about_another_axis_stays_normal_to_it():
    v = np.array([1.0, 2.0, 2.0]) / 3.0
    p = S.spiral(np.full(20, 0.4), np.full(20, 1e-4), v_search=v)
    i12 = np.array([1.0, 1.0, 0.0])
    # Rodrigues rotations keep the component along v and the distance to the axis
    np.testing.assert_allclose(p @ v, (1e-4 * np.arange(1, 21)) * (i12 @ v), rtol=1e-12)


def test_rodrigues_equals_the_rotation_vector_rotation():
    v, b = np.array([0.0, 0.6, 0.8]), np.array([0.1, 1.0, 2.5])
    np.testing.assert_allclose(S.rodrigues(v, b), Rotation.from_rotvec(b[:, None] * v).as_matrix(),
                               atol=1e-12)  # fmt: skip


def test_archimedes_steps_give_the_pitch_and_the_arc_step():
    pitch, ds = 0.6e-3, 3e-4
    db, dr = S.archimedes_steps(pitch, ds, 5e-3)
    p = S.spiral(db, dr)
    rho, beta = np.hypot(p[:, 0], p[:, 1]), np.cumsum(db)
    np.testing.assert_allclose(rho, pitch * beta / (2 * math.pi), rtol=1e-12)  # Archimedes
    steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
    far = rho[1:] > 5 * pitch
    np.testing.assert_allclose(steps[far], ds, rtol=0.02)
    assert rho[-1] >= 5e-3


def test_lissajous_matches_eq_5_15_per_axis():
    t = np.linspace(0.0, 3.0, 31)
    eta, sig, om, de = np.r_[1e-3, 2e-3], np.r_[1.0, 0.5], np.r_[9.0, 7.0], np.r_[0.3, 1.1]
    p = S.lissajous(t, eta, sig, om, de)
    for k in range(2):
        ref = [eta[k] * tk ** sig[k] * math.sin(om[k] * tk + de[k]) for tk in t]
        np.testing.assert_allclose(p[:, k], ref, rtol=1e-12, atol=1e-18)


def test_tilt_keeps_its_angle_and_turns_at_omega():
    t = np.linspace(0, 1, 11)
    r = S.tilt(t, 0.05, 4.0)
    np.testing.assert_allclose(np.linalg.norm(r, axis=1), 0.05, rtol=1e-12)
    np.testing.assert_allclose(np.unwrap(np.arctan2(r[:, 1], r[:, 0])), 4.0 * t, atol=1e-12)


# ------------------------------------------------------------------ schema and contact model
def test_bad_or_missing_schema_entry_names_the_connector_and_field():
    e = connector_entry(ac.connector_variants("bnc")[0], name="bnc_a")
    with pytest.raises(ValueError, match=r"connector 'bnc_a'.*'insertion'"):
        params_from_entry(gen.ElectricalConnector(name="bnc_a", connector_type=e.connector_type,
                                                  lock_type=e.lock_type))  # fmt: skip
    bad = e.insertion.__class__(**{**e.insertion.__dict__, "meet_force": 0.0})
    with pytest.raises(ValueError, match=r"connector 'bnc_a'.*'meet_force'"):
        params_from_entry(gen.ElectricalConnector(**{**e.__dict__, "insertion": bad}))
    twist = e.insertion.__class__(**{**e.insertion.__dict__, "twist_angle": 4.0})
    with pytest.raises(ValueError, match=r"connector 'bnc_a'.*'twist_angle'.*\(0, pi\)"):
        params_from_entry(gen.ElectricalConnector(**{**e.__dict__, "insertion": twist}))
    with pytest.raises(TypeError, match="ElectricalConnector"):
        params_from_entry("bnc_a")


def test_schema_entry_round_trips_through_the_knowledge_document():
    e = connector_entry(ac.connector_variants("rj45")[0], name="eth0")
    cell = (
        f'<knowledge_cell name="c"><instances>{connector_entry_xml(e)}</instances></knowledge_cell>'
    )
    got = load_knowledge(cell).instances["eth0"]
    assert params_from_entry(got) == params_from_entry(e)
    # a missing field is caught by the schema, with the line and element
    broken = cell.replace(f"<embed_depth>{e.insertion.embed_depth!r}</embed_depth>", "")
    with pytest.raises(KnowledgeValidationError, match=r"<string>:1: <insertion>"):
        load_knowledge(broken)


@pytest.mark.parametrize(
    ("wrench_z", "lateral", "depth_frac", "state"),
    [  # depth as a fraction of d_kappa; press = -wrench_z (module table of insertion_contact)
        (0.0, 0.0, 0.0, FREE),
        (-5.0, 0.0, 0.0, SURFACE),  # >= f_meet = 4 N on the face
        (-1.0, 0.0, 0.5, ENTERED),  # half way in
        (-16.0, 0.0, 0.5, JAMMED),  # >= jam_force = 15 N short of the bottom
        (-1.0, 10.0, 0.5, JAMMED),  # lateral >= jam_lateral = 9 N
        (-7.0, 0.0, 1.0, BOTTOMED),  # >= f_embed = 6 N at d_kappa
        (-1.0, 0.0, 1.0, ENTERED),  # at depth without the force: not bottomed
        (0.0, 0.0, 1.3, MISSED),  # past d_kappa + 2 mm
    ],
)
def test_classification_follows_the_contact_model(wrench_z, lateral, depth_frac, state):
    p = _params("bnc")
    w = np.r_[lateral, 0.0, wrench_z, 0, 0, 0]
    got = classify(p, w, depth_frac * p.embed_depth)
    assert got == state, (CONTACT_STATES[got], CONTACT_STATES[state])
    kappa = contact_model(p)
    assert kappa.e[BOTTOMED].tolist() == [1, 1, 1, 1, 1, 0]  # yaw free until locked
    assert kappa.d[BOTTOMED] == p.embed_depth and kappa.f[SURFACE] == p.meet_force


# ------------------------------------------------------------------ phases on scripted states
def _obs(t, depth, fz=0.0, lateral=0.0, x=None):
    x = np.r_[0, 0, -depth, 0, 0, 0] if x is None else x
    return P.Obs(t, x, np.r_[lateral, 0, fz, 0, 0, 0], depth)


def test_meet_trips_on_eq_5_11_and_records_the_contact():
    p, mem = _params("dsub"), P.InsertionMemory()
    m = P.Meet(p, mem, v=0.01)
    m.start(_obs(0.0, -0.005))
    cmd, s = m.step(_obs(0.1, -0.004, fz=-0.5 * p.meet_force))
    assert s == RUNNING and cmd.v_ff[2] == pytest.approx(-0.01)
    assert cmd.x_d[2] == pytest.approx(0.005 - 0.001)  # the line moved 1 mm down
    _, s = m.step(_obs(0.2, 0.0, fz=-p.meet_force))
    assert s == SUCCESS and mem.depth_meet == 0.0 and mem.state == SURFACE


def test_search_runs_until_entered_and_fails_when_missed():
    p, mem = _params("dsub"), P.InsertionMemory()
    s = P.Search(p, mem)
    s.start(_obs(0.0, 0.0, fz=-4.0))
    for k in range(1, 20):
        cmd, st = s.step(_obs(0.01 * k, 0.0, fz=-4.0))
        assert st == RUNNING
    assert cmd.lam_d[2] == -p.meet_force and cmd.kp_x[2] == 0  # force-controlled z
    assert np.linalg.norm(cmd.x_d[:2]) > 0  # the pattern moved the reference
    _, st = s.step(_obs(0.3, p.found_travel, fz=-1.0))
    assert st == SUCCESS and mem.state == ENTERED
    s.start(_obs(0.0, 0.0))
    _, st = s.step(_obs(0.01, p.embed_depth + 0.0025))
    assert st == FAILURE and "slid past" in s.reason


def test_embed_bottoms_out_and_reports_jams():
    p, mem = _params("hdmi"), P.InsertionMemory()
    e = P.Embed(p, mem)
    e.start(_obs(0.0, 0.5 * p.embed_depth))
    cmd0, _ = e.step(_obs(0.0, 0.5 * p.embed_depth))
    cmd1, st = e.step(_obs(0.5, 0.6 * p.embed_depth))
    assert st == RUNNING and cmd1.lam_d[2] < cmd0.lam_d[2] < 0  # the force ramps up
    # at the bottom the lateral probe (+-x, +-y, probe_time each) must find x, y constrained
    k = p.phase
    cmd, st = e.step(_obs(0.6, p.embed_depth, fz=-p.embed_force))
    assert st == RUNNING and cmd.lam_d[0] == k.probe_force and cmd.kp_x[0] == 0
    t = 0.6
    while st == RUNNING and t < 0.6 + 4 * k.probe_time + 0.05:
        t += 0.01
        cmd, st = e.step(_obs(t, p.embed_depth, fz=-p.meet_force))
    assert st == SUCCESS and mem.state == BOTTOMED
    assert t == pytest.approx(0.6 + 4 * k.probe_time, abs=0.015)
    # a tip that slides sideways at the bottom is beside the port: MISSED, recorded as a miss
    mem.entry_xy = np.r_[1e-3, 2e-3]
    e.start(_obs(0.0, 0.5 * p.embed_depth))
    e.step(_obs(0.1, p.embed_depth, fz=-p.embed_force))
    x_side = np.r_[1.5 * k.probe_travel, 0, -p.embed_depth, 0, 0, 0]
    _, st = e.step(_obs(0.15, p.embed_depth, fz=-p.meet_force, x=x_side))
    assert st == FAILURE and "beside the port" in e.reason and mem.state == MISSED
    assert mem.missed and np.allclose(mem.misses[-1], [1e-3, 2e-3])
    mem.missed = False
    e.start(_obs(0.0, 0.5 * p.embed_depth))
    for t in (0.0, 0.05, 0.1):
        _, st = e.step(_obs(t, 0.5 * p.embed_depth, fz=-p.jam_force))
    assert st == FAILURE and e.reason.startswith("jammed")


class _ScriptedPlant:
    """A plant whose observations come from a script of (depth, fz) per tick."""

    def __init__(self, script):
        self.script, self.k, self.t, self.command = list(script), 0, 0.0, None

    @property
    def time(self):
        return self.t

    def obs(self):
        depth, fz = self.script[min(self.k, len(self.script) - 1)]
        return _obs(self.t, depth, fz)

    def step(self, n=1):
        self.k, self.t = self.k + 1, self.t + 0.01


def test_jamming_triggers_deconflict_then_embed_again():
    p, mem = _params("dsub"), P.InsertionMemory()
    d, jam = 0.5 * p.embed_depth, -p.jam_force - 1
    script = (
        [(d, -5.0)] * 3
        + [(d, jam)] * 12
        + [(d, 0.0)] * 12
        + [(p.embed_depth, -p.embed_force - 1)] * 3
    )
    plant = _ScriptedPlant(script)
    embed = T.embed_tree()  # RetryUntilSuccessful(Fallback(Embed, ForceFailure(Deconflict)))
    tree = T.make_tree(embed, plant, p, mem, record=True)
    assert T.run_tree(tree, plant, timeout=5.0, control_steps=1) == SUCCESS
    events = [(ph, ev.split(":")[0].split()[0]) for _, ph, ev in mem.log]
    assert events == [("Embed", "FAILURE"), ("Deconflict", "SUCCESS"), ("Embed", "SUCCESS")]
    assert mem.jams == 1
    names = [n.type for n in tree.tree.nodes]
    i_dec = names.index("Deconflict")
    ran = [h.statuses[i_dec] for h in tree.history]
    assert RUNNING in ran and SUCCESS in ran  # Deconflict ran to completion in between


def test_insert_tree_renders_and_round_trips_through_xml():
    doc = bt.parse_xml(bt.to_xml(T.insert_tree()))
    built = bt.build(doc, T.insertion_registry())
    types = [n.type for n in built.nodes]
    assert types[:2] == ["Sequence", "Meet"] and "Deconflict" in types
    i = types.index("Recover")
    assert types[i - 2 : i + 2] == ["RetryUntilSuccessful", "Sequence", "Recover", "Search"]


# ------------------------------------------------------------------ physics (C MuJoCo bench)
def _insert_bnc(lock: bool):
    g = ac.connector_variants("bnc")[0]
    p = params_from_entry(connector_entry(g))
    plant, mem = InsertionPlant(make_bench(g)), P.InsertionMemory()
    leaves = [bt.Leaf("Meet"), bt.Leaf("Search"), bt.Leaf("Embed")]
    leaves += [bt.Leaf("Lock")] if lock else []
    tree = T.make_tree(bt.Sequence(*leaves, bt.Leaf("PullTest")), plant, p, mem)
    return T.run_tree(tree, plant, timeout=20.0), plant, mem


def test_locked_bnc_holds_a_pull_and_an_unlocked_one_pulls_out():
    s, plant, mem = _insert_bnc(lock=False)
    assert s == FAILURE and "pulled out" in mem.log[-1][2] and not mem.locked
    s, plant, mem = _insert_bnc(lock=True)
    assert s == SUCCESS and mem.locked, mem.log
    assert abs(plant.bench.pose()[5] - ac.TWIST_ANGLE) < math.radians(3)
    # held by the lugs: the pull loads them (contacts of the port lugs with the sleeve)
    m, d = plant.bench.model, plant.bench.data
    lugs = {m.geom(f"port_lug{k}").id for k in range(2)}
    assert any(c.geom1 in lugs or c.geom2 in lugs for c in d.contact[: d.ncon])


@pytest.mark.parametrize("cat", ac.CATEGORIES)
def test_insert_and_unplug_every_category(cat):
    r = run_trial(ac.connector_variants(cat)[0], np.r_[-0.004, 0.003, 0, 0, 0, 0])
    assert r.inserted and r.removed, r.log
    assert r.ok["Search"] and r.time["Meet"] < r.time["Search"] <= r.time["Embed"]


# ------------------------------------------------------------------ lock geometry, parameters
def test_bnc_pull_limit_is_the_bayonet_band_width_of_the_compiled_sleeve():
    g = ac.connector_variants("bnc")[0]
    m = make_bench(g).model
    # a sleeve segment the lug passes while twisting is cut in two: the band between the pieces
    cut = [k for k in range(12) if f"plug_sl{k}_1" in {m.geom(i).name for i in range(m.ngeom)}]
    assert len(cut) == 6  # 3 segments of the 90 deg sweep per slot, two slots
    lo, hi = m.geom(f"plug_sl{cut[0]}_0"), m.geom(f"plug_sl{cut[0]}_1")
    band = (hi.pos[2] - hi.size[2]) - (lo.pos[2] + lo.size[2])
    assert pull_travel(g) == pytest.approx(band, abs=1e-9)
    lug = 2 * m.geom("port_lug0").size[0]
    assert band - lug == pytest.approx(2 * g.clearance + 4e-4)  # the axial play
    p = params_from_entry(connector_entry(g), travel=pull_travel(g))
    assert p.pull_travel == pytest.approx(band) and p.pull_travel > 1.1e-3  # measured play


def test_phase_params_override_by_name_and_bad_ones_are_named():
    p = params_from_entry(connector_entry(ac.connector_variants("dsub")[0]), {"pull_force": 12.0})
    assert p.phase.pull_force == 12.0 and p.phase.kp_pos == P.PhaseParams().kp_pos
    assert P.PullTest(p, P.InsertionMemory()).f_pull == 12.0
    with pytest.raises(ValueError, match=r"unknown phase parameter\(s\) \['pull_forc'\]"):
        phase_params({"pull_forc": 1.0})
    with pytest.raises(ValueError, match=r"PhaseParams.embed_timeout = -1.0"):
        phase_params({"embed_timeout": -1.0})
    tree = T.insert_tree(attempts=2, search_attempts=5)
    assert tree.children[1].type == "RetryUntilSuccessful"


def test_wilson_interval_solves_its_defining_equation():
    from scipy.optimize import brentq

    from bttamp.sweep import wilson_interval as wilson

    z = 1.959963984540054
    for k, n in ((0, 5), (3, 5), (5, 5), (24, 25), (48, 50)):
        lo, hi = wilson(k, n)
        ph_ = k / n

        def f(p, ph_=ph_, n=n):  # the bounds: |p_hat - p| = z sqrt(p (1 - p) / n)
            return (ph_ - p) ** 2 - z * z * p * (1 - p) / n

        ref_lo = 0.0 if k == 0 else brentq(f, 1e-12, ph_ - 1e-12)
        ref_hi = 1.0 if k == n else brentq(f, ph_ + 1e-12, 1 - 1e-12)
        assert lo == pytest.approx(ref_lo, abs=1e-9) and hi == pytest.approx(ref_hi, abs=1e-9)
    assert wilson(0, 0) == (0.0, 1.0)


def test_a_sleeve_slid_off_the_post_is_caught_and_recovered():
    # 7 mm off: the sleeve slides off the BNC post onto the base at the bottom-out depth; the
    # lateral probe finds it beside the post, Recover lifts and re-centres, the search resumes
    r = run_trial(ac.connector_variants("bnc")[0], np.r_[0.0, 0.007, 0, 0, 0, 0])
    events = [ev for _, _, ev in r.log]
    assert any("beside the port" in ev for ev in events), r.log
    assert any(ev.startswith("SUCCESS re-centred") for ev in events), r.log
    assert r.misses >= 1 and r.inserted and r.ok["Lock"] and r.removed, r.log


def test_a_plug_wholly_beside_the_port_finds_its_wall_and_meets_the_top():
    # 14 mm off along the D-Sub's short axis: the plug passes the mouth without contact; the
    # wall search touches the port's side, steps over the wall and meets the top face
    g = ac.connector_variants("dsub")[4]
    r = run_trial(g, np.r_[-0.0035, -0.01406, 0, 0, 0, 0])
    events = [(ph, ev) for _, ph, ev in r.log]
    assert ("Meet", "beside the port: wall search") in events, r.log
    meet = [ev for ph, ev in events if ph == "Meet" and ev.startswith("SUCCESS")]
    assert meet and abs(float(meet[0].split()[3])) < 0.5, r.log  # "SUCCESS at depth X mm"
    assert r.inserted and r.removed, r.log


# ------------------------------------------------------------------ edge search
@pytest.mark.parametrize("cat", ["dsub", "iec", "rj45", "hdmi"])
def test_edge_bounds_are_the_compiled_plug_face_and_port_top(cat):
    from bttamp.manipulation.skills.insertion_edge import edge_bounds

    g = ac.connector_variants(cat)[2]
    b, m = edge_bounds(g), make_bench(g).model
    d = make_bench(g).data

    def extent(prefix, keep):  # x, y bounding box of the colliders of ``prefix`` kept
        lo, hi = np.full(2, np.inf), np.full(2, -np.inf)
        for i in range(m.ngeom):
            if not m.geom(i).name.startswith(prefix) or m.geom_contype[i] == 0:
                continue
            c, h = d.geom_xpos[i], m.geom_size[i]
            R = d.geom_xmat[i].reshape(3, 3)
            half = np.abs(R) @ h
            if keep(c, half):
                lo, hi = np.minimum(lo, (c - half)[:2]), np.maximum(hi, (c + half)[:2])
        return lo, hi

    top = extent("port_", lambda c, h: abs(c[2] + h[2]) < 1e-9)  # geoms whose top is the face
    np.testing.assert_allclose(top[0], b.top_lo, atol=1e-9)
    np.testing.assert_allclose(top[1], b.top_hi, atol=1e-9)
    z_tip = d.site_xpos[m.site("plug_tip").id][2]
    # the face: colliders starting at the tip (lead-in and shell; not the RJ45 lever above it)
    face = extent("plug_", lambda c, h: c[2] - h[2] < z_tip + g.chamfer + 1e-9)
    np.testing.assert_allclose(face[0], b.plug_lo, atol=1e-9)
    np.testing.assert_allclose(face[1], b.plug_hi, atol=1e-9)
    assert b.lead == pytest.approx(g.clearance + g.chamfer)


def test_edge_search_locates_the_port_by_the_edge_law_on_a_scripted_top():
    from bttamp.manipulation.skills.insertion_edge import EdgeSearch, edge_bounds

    g = ac.connector_variants("dsub")[0]
    b = edge_bounds(g)
    p = params_from_entry(connector_entry(g), bounds=b)
    mem, y_port, dt = P.InsertionMemory(), 2.3e-3, 0.01
    mem.depth_meet = 0.0
    es = EdgeSearch(p, mem, P.SearchConfig("edge"))
    x, z, t = np.zeros(6), 0.0, 0.0
    edge = y_port + b.top_hi[1] - b.plug_lo[1]  # plug centre y where the top ends (edge law)
    press = np.r_[0, 0, -p.meet_force, 0, 0, 0]
    es.start(P.Obs(t, x, press, 0.0))
    assert es.stage == "check"  # first: is the lead-in in the hole? pushed +y it moves freely
    es.step(P.Obs(t, x + np.r_[0, 2 * b.lead + 4e-4, 0, 0, 0, 0], press, 0.0))
    assert es.stage == "slide"
    y_last = 0.0
    while es.stage == "slide" and t < 2.0:
        on = x[1] < edge
        z = 0.0 if on else z + 0.016 * dt  # off the top the force loop sinks it at 16 mm/s
        if on:
            y_last = x[1]
        lam = np.r_[0, 0, -p.meet_force if on else 0.0, 0, 0, 0]
        cmd, st = es.step(P.Obs(t, x, lam, z))
        assert st == RUNNING
        x, t = np.r_[cmd.x_d[:2], -z, 0, 0, 0], t + dt
    assert es.stage == "lift" and mem.port_xy[1] == pytest.approx(
        y_last + p.phase.edge_speed * p.phase.edge_lag + b.plug_lo[1] - b.top_hi[1]
    )
    assert abs(mem.port_xy[1] - y_port) <= p.phase.edge_speed * dt + 1e-9  # one tick's slide
    assert np.isnan(mem.port_xy[0])  # x next: the slide rides on the +y wall
    assert es.target[1] == pytest.approx(mem.port_xy[1] + b.top_hi[1] - b.plug_hi[1] - 5e-4)


def test_edge_search_inserts_a_dsub_and_locates_the_port():
    from bttamp.manipulation.skills.insertion_phases import SearchConfig

    err = np.r_[3.0e-3, -2.5e-3, 0, 0, 0, 0]
    r = run_trial(ac.connector_variants("dsub")[0], err, SearchConfig("edge"))
    found = {ev.split()[3]: float(ev.split()[5]) * 1e-3 for _, ph, ev in r.log
             if ph == "Search" and "port" in ev and "=" in ev}  # fmt: skip
    assert set(found) == {"x", "y"}, r.log
    assert abs(found["x"] - err[0]) < 0.5e-3 and abs(found["y"] - err[1]) < 0.5e-3, found
    assert r.inserted and r.removed and r.time["Search"] < 6.2, r.log


def test_edge_probe_sweeps_the_yaw_when_centred_but_not_in():
    from bttamp.manipulation.skills.insertion_edge import EdgeSearch, edge_bounds

    g = ac.connector_variants("dsub")[8]  # DB-50: fits within 2 c / W ~ 0.43 deg of the yaw
    p = params_from_entry(connector_entry(g), bounds=edge_bounds(g))
    k, mem, dt = p.phase, P.InsertionMemory(), 0.01
    mem.depth_meet = 0.0
    es = EdgeSearch(p, mem, P.SearchConfig("edge"))
    x, press = np.zeros(6), np.r_[0, 0, -p.meet_force, 0, 0, 0]
    es.start(P.Obs(0.0, x, press, 0.0))
    t, yaws = 0.0, []
    while t < 5.0:  # a tip that never moves: the lead-in in the hole, held by its walls
        cmd, st = es.step(P.Obs(t, x, press, 0.0))
        assert st == RUNNING
        if es.stage == "probe" and es.j >= 4 and t - es.t_probe > k.edge_settle:
            s = (t - es.t_probe - k.edge_settle) * k.edge_sweep_rate  # triangle from yaw_ref
            tri = k.edge_sweep * (1 - abs((s / k.edge_sweep + 1) % 4 - 2))
            assert cmd.x_d[5] == pytest.approx(es.yaw_ref + tri, abs=1e-12)
            assert abs(cmd.v_ff[5]) == pytest.approx(k.edge_sweep_rate)
            assert cmd.kp_x[5] == k.kp_pos and cmd.lam_d[2] == -p.meet_force
            yaws.append(cmd.x_d[5])
        if es.stage not in ("check", "probe"):
            break
        t += dt
    assert max(yaws) == pytest.approx(k.edge_sweep, abs=k.edge_sweep_rate * dt)
    assert min(yaws) == pytest.approx(-k.edge_sweep, abs=k.edge_sweep_rate * dt)
    assert any("centred but not entered" in ev for _, _, ev in mem.log)
    assert es.stage == "slide"  # first probe, not in after the sweep: it was the top


def test_embed_wiggles_the_yaw_without_progress_and_bounds_the_tilt():
    p, mem = _params("dsub"), P.InsertionMemory()
    k = p.phase
    e = P.Embed(p, mem)
    d0, x = 0.5e-3, np.zeros(6)
    e.start(_obs(0.0, d0, x=x))
    for t in np.arange(0.0, 1.0, 0.01):  # no progress
        cmd, st = e.step(_obs(t, d0, x=x))
        assert st == RUNNING
        if t > k.wiggle_after + 0.011:
            w = 2 * math.pi * k.wiggle_freq
            assert cmd.x_d[5] == pytest.approx(k.embed_wiggle * math.sin(w * (t - e.t_wig)))
            assert cmd.kp_x[5] == k.kp_pos and cmd.kp_f[5] == 0
    assert any("yaw wiggle" in ev for _, _, ev in mem.log)
    yaw = 0.3 * k.embed_wiggle
    cmd, _ = e.step(_obs(1.0, d0 + 5e-4, x=np.r_[0, 0, 0, 0, 0, yaw]))  # progress: keep it
    assert e.t_wig is None and cmd.x_d[5] == pytest.approx(yaw)
    assert cmd.kp_x[5] == k.kp_weak and cmd.kp_f[5] == k.kf_rot  # yaw compliant again
    tilted = np.r_[0, 0, 0, 2 * k.embed_tilt, 0.5 * k.embed_tilt, yaw]
    cmd, _ = e.step(_obs(1.01, d0 + 6e-4, x=tilted))  # roll past the bound: held there
    assert cmd.x_d[3] == pytest.approx(k.embed_tilt) and cmd.kp_x[3] == k.kp_pos
    assert cmd.kp_f[3] == 0 and cmd.kp_f[4] == k.kf_rot  # pitch inside: still compliant
