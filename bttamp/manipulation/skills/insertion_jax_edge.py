"""The edge search of ``insertion_edge.EdgeSearch`` as a JAX leaf body (thesis §5.5, Fig. 5.5).

A transcription, stage by stage and in the host's order, of the contact-state edge location for
rectangular ports (module docstring of ``insertion_edge``: ``check`` -> ``slide`` along y, then
x (edge law: plug's trailing edge = port top's leading edge at the loss of contact) -> ``lift``
-> ``move`` -> ``down`` -> ``probe`` (lead-in probes, rest-gated yaw, restarts when the tip
sinks, the yaw sweep when centred but not in) -> ``centre`` -> ``fine`` (the spiral of eq.
5.12-5.14 out to ``edge_fine``, the host's inner ``Search``, with the same miss skipping), and the
relocating passes). The host's ``self.step(obs)`` recursions and its stage fall-throughs within
one call (slide -> lift -> move) are a ``lax.while_loop`` that re-dispatches on the new stage
(at most ``_MAX_PASSES`` per tick) with ``lax.switch`` over the stages.

State (``ES``, float32, in the leaf's scratch): the host ``EdgeSearch`` attributes of the same
names; ``has_lost`` stands for ``lost is not None``, ``inner`` for ``inner is not None``, the
``f*`` entries are the inner spiral Search's (x0, clock, t_last, dip flag, t_dip, x_dip, t0).

Units: m, N, s; poses (6,) in the hole frame.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from bttamp.bt import FAILURE, RUNNING, SUCCESS

__all__ = ["ES", "STAGES", "edge_start", "edge_step"]

STAGES = ("probe", "entered", "check", "fine", "slide", "lift", "move", "down", "centre")
_PROBE, _ENTERED, _CHECK, _FINE, _SLIDE, _LIFT, _MOVE, _DOWN, _CENTRE = range(len(STAGES))
_MAX_PASSES = (
    8  # re-dispatches per tick (the host's deepest chain is check -> slide -> lift -> move)
)
_A = (1, 1, 0, 0)  # probe j -> axis (+y, -y, +x, -x)
_SGN = (1.0, -1.0, 1.0, -1.0)


def _layout():
    from bttamp.manipulation.skills.insertion_jax import _Layout

    return _Layout(stage=1, t_stage=1, x_stage=6, axis=1, lost=2, has_lost=1, x_sup=2,
                   n_stuck=1, x_prev=2, t_prev=1, target=2, ref=1, passes=1, probes=1,
                   initial=1, inner=1, n_rest=1, j=1, ctr=2, ext=4, t_probe=1, yaw_ref=1,
                   d_probe=1, restarts=1, yaw_prev=1, t_yaw=1, t0=1, fsc=12, ft0=1)  # fmt: skip


ES = _layout()


class _Ctx:
    """What every stage reads: the leaves (gains, spiral), the observation, the connector."""

    def __init__(self, L, ob, c):
        from bttamp.manipulation.skills import insertion_jax as ij

        self.L, self.k, self.ob, self.c, self.ij = L, L.k, ob, c, ij
        g = lambda n: ij.CONN.get(c, n)  # noqa: E731
        self.mf, self.ft = g("meet_force"), g("found_travel")
        self.plug_lo, self.plug_hi = g("plug_lo"), g("plug_hi")
        self.top_lo, self.top_hi, self.lead = g("top_lo"), g("top_hi"), g("lead")
        self.radius = g("search_radius")
        self.dip = jnp.minimum(self.k.dip, 0.5 * self.lead)  # EdgeSearch._dip
        self.press = -ob.lam[2]

    def hold(self, mem):
        return self.ij._hold(self.ob.x, self.ij.MEM.get(mem, "pressing"), self.k)


def _w(when, a, b):
    return jax.tree.map(lambda x, y: jnp.where(when, x, y), a, b)


def _set(E, ob, stage, when=True):
    """``EdgeSearch._set``: stage, t_stage, x_stage."""
    E = ES.set(E, "stage", stage, when)
    E = ES.set(E, "t_stage", ob.t, when)
    return ES.set(E, "x_stage", ob.x, when)


def _slide(E, ob, axis, when):
    """``EdgeSearch._slide``."""
    E = _set(E, ob, _SLIDE, when)
    E = ES.set(E, "axis", axis, when)
    E = ES.set(E, "has_lost", 0.0, when)
    E = ES.set(E, "x_sup", ob.x[:2], when)
    E = ES.set(E, "n_stuck", 0.0, when)
    E = ES.set(E, "x_prev", ob.x[:2], when)
    return ES.set(E, "t_prev", ob.t, when)


def _fine(E, mem, ob, when):
    """``EdgeSearch._fine``: the inner spiral ``Search`` (radius ``edge_fine``) starts here
    (``Search.start``: x0, clock 0, t_last; the memory's search origin)."""
    from bttamp.manipulation.skills.insertion_jax import MEM

    E = _set(E, ob, _FINE, when)
    E = ES.set(E, "inner", 1.0, when)
    fsc = jnp.zeros(12).at[:6].set(ob.x).at[7].set(ob.t)
    E = ES.set(E, "fsc", fsc, when)
    E = ES.set(E, "ft0", ob.t, when)
    mem = MEM.set(mem, "resume", 0.0, when)
    mem = MEM.set(mem, "search_x0", ob.x, when)
    mem = MEM.set(mem, "has_search", 1.0, when)
    return E, mem


def _next_axis(E, mem, ob, when):
    """``EdgeSearch._next_axis``: slide along y, then x, then the fine spiral."""
    from bttamp.manipulation.skills.insertion_jax import MEM

    pxy = MEM.get(mem, "port_xy")
    ny, nx = jnp.isnan(pxy[1]), jnp.isnan(pxy[0])
    E = _slide(E, ob, 1.0, when & ny)
    E = _slide(E, ob, 0.0, when & ~ny & nx)
    return _fine(E, mem, ob, when & ~ny & ~nx)


def _start_pass(C, E, mem, when):
    """``EdgeSearch.start_pass``."""
    MEM, ob = C.ij.MEM, C.ob
    E = ES.set(E, "inner", 0.0, when)
    E = ES.set(E, "probes", 0.0, when)
    E = ES.set(E, "initial", 0.0, when)
    pxy = MEM.get(mem, "port_xy")
    on_top = (C.press >= 0.5 * C.mf) & (jnp.abs(ob.depth) < C.ft)
    a = when & on_top & jnp.all(jnp.isnan(pxy))
    E = ES.set(E, "ref", ob.depth - C.dip, a)
    E = ES.set(E, "initial", 1.0, a)
    E = _set(E, ob, _CHECK, a)
    E = ES.set(E, "x_prev", ob.x[:2], a)
    E = ES.set(E, "t_prev", ob.t, a)
    E = ES.set(E, "n_rest", 0.0, a)
    b = when & on_top & ~a
    E = ES.set(E, "ref", ob.depth, b)
    E, mem = _next_axis(E, mem, ob, b)
    d = when & ~on_top
    E = ES.set(E, "ref", MEM.get(mem, "depth_meet"), d)
    base = MEM.get(mem, "x_meet")[:2]  # the Meet precedes every Search
    E = ES.set(E, "target", jnp.where(jnp.isnan(pxy), base, pxy), d)
    E = _set(E, ob, _LIFT, d)
    return E, mem


def _start_probe(E, ob, when):
    """``EdgeSearch._start_probe`` (its ``_probe_step`` is the next dispatch, same tick)."""
    E = _set(E, ob, _PROBE, when)
    for name, v in (("j", 0.0), ("ctr", ob.x[:2]), ("ext", jnp.zeros(4)), ("t_probe", ob.t),
                    ("yaw_ref", ob.x[5]), ("x_prev", ob.x[:2]), ("t_prev", ob.t),
                    ("d_probe", ob.depth), ("restarts", 0.0), ("yaw_prev", ob.x[5]),
                    ("t_yaw", ob.t)):  # fmt: skip
        E = ES.set(E, name, v, when)
    return E


def _blocked(C, E, axis, when):
    """``EdgeSearch._blocked``: at rest along ``axis`` (slower than ``edge_rest``); updates the
    previous sample (only where ``when``, as the host's short-circuit)."""
    ob = C.ob
    dt = jnp.maximum(ob.t - ES.get(E, "t_prev"), 1e-9)
    xp = ES.get(E, "x_prev")
    v = jnp.abs(ob.x[:2][axis] - xp[axis]) / dt
    E = ES.set(E, "x_prev", ob.x[:2], when)
    E = ES.set(E, "t_prev", ob.t, when)
    return v < C.k.edge_rest, E


def _resume_fine(C, E, mem, when):
    """``EdgeSearch._resume_fine`` (returns a hold, RUNNING)."""
    MEM, ob, k = C.ij.MEM, C.ob, C.k
    init = when & (ES.get(E, "initial") > 0)
    E = ES.set(E, "initial", 0.0, init)
    E = ES.set(E, "ref", ob.depth, init)
    E, mem = _next_axis(E, mem, ob, init)
    rest = when & ~init
    E = ES.set(E, "ref", jnp.maximum(ES.get(E, "ref"), ob.depth), rest)
    probes = ES.get(E, "probes") + 1.0
    E = ES.set(E, "probes", probes, rest)
    relocate = rest & (probes > 3) & (ES.get(E, "passes") < k.edge_passes)
    E = ES.set(E, "passes", ES.get(E, "passes") + 1.0, relocate)
    mem = MEM.set(mem, "port_xy", jnp.full(2, jnp.nan), relocate)
    E, mem = _start_pass(C, E, mem, relocate)
    rest = rest & ~relocate
    new = rest & (ES.get(E, "inner") == 0)
    E, mem = _fine(E, mem, ob, new)
    back = rest & ~new
    E = ES.set(E, "stage", float(_FINE), back)
    fsc = ES.get(E, "fsc")
    bump = 2 * C.lead / max(C.L.cfg.speed, 1e-6)
    E = ES.set(E, "fsc", fsc.at[7].set(ob.t).at[6].add(bump), back)
    return E, mem


def _done(C, E, mem, when):
    """``EdgeSearch._done``: the entry point and a zero pattern clock in the memory."""
    MEM = C.ij.MEM
    mem = MEM.set(mem, "entry_xy", C.ob.x[:2], when)
    mem = MEM.set(mem, "has_entry", 1.0, when)
    return MEM.set(mem, "search_clock", 0.0, when)


# ------------------------------------------------------------------------------ stages
# each: (C, E, mem) -> (E, mem, cmd, status, again); again: dispatch the new stage this tick


def _probe(C, E, mem):
    """``EdgeSearch._probe_step``."""
    k, ob, ij = C.k, C.ob, C.ij
    rel = ob.depth - ES.get(E, "ref")
    j = ES.get(E, "j")
    d_probe = ES.get(E, "d_probe")
    entered = (rel >= C.ft) & ((j >= 4) | (ob.depth - d_probe >= C.ft))
    popped = ~entered & (rel < 0.5 * C.dip)
    go = ~entered & ~popped
    dt = ob.t - ES.get(E, "t_probe")
    ji = jnp.clip(j, 0, 3).astype(jnp.int32)
    a = jnp.where(j < 4, jnp.array(_A)[ji], 1)
    rest, E = _blocked(C, E, a, go)
    restart = go & (j < 4) & (ob.depth - d_probe > C.dip) & (ES.get(E, "restarts") < 2)
    E = ES.set(E, "restarts", ES.get(E, "restarts") + 1.0, restart)
    E = ES.set(E, "j", 0.0, restart)
    E = ES.set(E, "t_probe", ob.t, restart)
    E = ES.set(E, "d_probe", ob.depth, restart)
    E = ES.set(E, "ctr", ob.x[:2], restart)
    j = jnp.where(restart, 0.0, j)
    dt = jnp.where(restart, 0.0, dt)
    yaw_rate = (ob.x[5] - ES.get(E, "yaw_prev")) / jnp.maximum(ob.t - ES.get(E, "t_yaw"), 1e-9)
    E = ES.set(E, "yaw_prev", ob.x[5], go)
    E = ES.set(E, "t_yaw", ob.t, go)
    turning = (j < 2) & (jnp.abs(yaw_rate) > k.edge_yaw_rest) & (dt < 4 * k.edge_probe)
    adv = go & (j < 4) & (dt >= k.edge_probe - ij.EPS_T) & ~turning
    ji = jnp.clip(j, 0, 3).astype(jnp.int32)
    a2 = jnp.array(_A)[ji]
    neg = jnp.array(_SGN)[ji] < 0
    ext = ES.get(E, "ext")
    ext = jnp.where(adv, ext.at[ji].set(ob.x[:2][a2]), ext)
    E = ES.set(E, "ext", ext, adv)
    span = ext[jnp.clip(ji - 1, 0, 3)] - ext[ji]
    wide = adv & neg & (span > 2 * C.lead + 5e-4)
    ctr = ES.get(E, "ctr")
    mid = 0.5 * (ext[jnp.clip(ji - 1, 0, 3)] + ext[ji])
    E = ES.set(E, "ctr", ctr.at[a2].set(mid), adv & neg & ~wide)
    adv = adv & ~wide
    E = ES.set(E, "j", j + 1.0, adv)
    E = ES.set(E, "t_probe", ob.t, adv)
    j = jnp.where(adv, j + 1.0, j)
    dt = jnp.where(adv, 0.0, dt)
    t_sweep = 4 * k.edge_sweep / k.edge_sweep_rate
    not_in = go & ~wide & (j >= 4) & (dt > k.edge_settle + t_sweep + ij.EPS_T)
    E, mem = _resume_fine(C, E, mem, popped | wide | not_in)
    run = go & ~wide & ~not_in
    # the command
    kp, w = k.kp_pos, k.kp_weak
    yaw_ref = ES.get(E, "yaw_ref")
    yield_ = run & (j < 2) & rest & (dt > 0.25 * k.edge_probe)
    yaw_ref = jnp.where(yield_, ob.x[5], yaw_ref)
    E = ES.set(E, "yaw_ref", yaw_ref, yield_)
    x_d = ES.get(E, "x_stage").at[:2].set(ES.get(E, "ctr")).at[5].set(yaw_ref)
    lam_d = jnp.array([0.0, 0, 0, 0, 0, 0]).at[2].set(-C.mf)
    kp_x = jnp.array([kp, kp, 0, kp, kp, kp])
    kp_f = jnp.array([0, 0, k.kf_lin, 0, 0, 0])
    v_ff = jnp.zeros(6)
    kp_x = kp_x.at[5].set(jnp.where(yield_, 0.0, kp_x[5]))
    kp_f = kp_f.at[5].set(jnp.where(yield_, k.edge_yaw_gain * k.kf_rot, kp_f[5]))
    ji = jnp.clip(j, 0, 3).astype(jnp.int32)
    a3 = jnp.array(_A)[ji]
    probing = j < 4
    lam_d = jnp.where(probing, lam_d.at[a3].set(jnp.array(_SGN)[ji] * k.probe_force), lam_d)
    kp_x = jnp.where(probing, kp_x.at[a3].set(0.0), kp_x)
    kp_f = jnp.where(probing, kp_f.at[a3].set(2 * k.kf_lin), kp_f)
    sweep = ~probing & (dt > k.edge_settle)
    s = (dt - k.edge_settle) * k.edge_sweep_rate / k.edge_sweep
    m4 = jnp.mod(s + 1.0, 4.0)
    x_d = jnp.where(sweep, x_d.at[5].set(yaw_ref + k.edge_sweep * (1.0 - jnp.abs(m4 - 2.0))), x_d)
    v_ff = jnp.where(sweep, v_ff.at[5].set(jnp.where(m4 < 2.0, 1.0, -1.0) * k.edge_sweep_rate),
                     v_ff)  # fmt: skip
    if k.edge_sweep_xy:
        kp_x = jnp.where(sweep, kp_x.at[:2].set(w), kp_x)
        kp_f = jnp.where(sweep, kp_f.at[:2].set(k.kf_lin), kp_f)
    cmd = jnp.where(run, ij._cmd(x_d, v_ff, lam_d, kp_x, kp_f), C.hold(mem))
    mem = _done(C, E, mem, entered)
    status = jnp.where(entered, SUCCESS, RUNNING)
    return E, mem, cmd, status, jnp.zeros((), bool)


def _entered(C, E, mem):
    mem = _done(C, E, mem, True)
    return E, mem, C.hold(mem), jnp.asarray(SUCCESS), jnp.zeros((), bool)


def _check(C, E, mem):
    """``check``: press +y; free beyond the lead-in's box = on the top (slides next); at rest
    3 ticks after 3 edge_probe (or 10 edge_probe): the lead-in is in the hole (probes)."""
    k, ob, ij = C.k, C.ob, C.ij
    xs = ES.get(E, "x_stage")
    free = ob.x[1] - xs[1] > 2 * C.lead + 3e-4
    E = ES.set(E, "initial", 0.0, free)
    E = ES.set(E, "ref", ob.depth, free)
    E, mem = _next_axis(E, mem, ob, free)
    rest, E2 = _blocked(C, E, 1, True)
    E = _w(free, E, E2)
    go = ~free
    n_rest = jnp.where(rest, ES.get(E, "n_rest") + 1.0, 0.0)
    E = ES.set(E, "n_rest", n_rest, go)
    el = ob.t - ES.get(E, "t_stage")
    probe = (
        go
        & (el > 3 * k.edge_probe + ij.EPS_T)
        & ((n_rest >= 3) | (el > 10 * k.edge_probe + ij.EPS_T))
    )
    E = _start_probe(E, ob, probe)
    run = go & ~probe
    kp = k.kp_pos
    yaw = run & rest
    xs = jnp.where(yaw, xs.at[5].set(ob.x[5]), xs)
    E = ES.set(E, "x_stage", xs, yaw)
    lam_d = jnp.array([0.0, k.probe_force, 0, 0, 0, 0]).at[2].set(-C.mf)
    kp_x = jnp.array([kp, 0, 0, kp, kp, kp]).at[5].set(jnp.where(yaw, 0.0, kp))
    kp_f = jnp.array([0, 2 * k.kf_lin, k.kf_lin, 0, 0, 0]).at[5].set(jnp.where(yaw, k.kf_rot, 0))
    cmd = ij._cmd(xs, jnp.zeros(6), lam_d, kp_x, kp_f)
    return E, mem, cmd, jnp.asarray(RUNNING), free | probe


def _fine_stage(C, E, mem):
    """``fine``: the lead-in dropped in -> probes; else the inner spiral Search on the depth
    below the top; exhausted -> a relocating pass (at most ``edge_passes``)."""
    k, ob, ij = C.k, C.ob, C.ij
    MEM = ij.MEM
    ref = ES.get(E, "ref")
    drop = ob.depth - ref >= C.dip
    E = _start_probe(E, ob, drop)
    obi = ob._replace(depth=ob.depth - ref)
    n = ij.CONN.get(C.c, "n_fine").astype(jnp.int32)
    fail, done, exhausted, mem2, fsc, cmd = C.L._spiral(obi, C.c, mem, ES.get(E, "fsc"), n,
                                                        ob.t - ES.get(E, "ft0"))  # fmt: skip
    go = ~drop
    mem = _w(go, mem2, mem)
    E = ES.set(E, "fsc", fsc, go)
    relocate = go & fail & exhausted & (ES.get(E, "passes") < k.edge_passes)
    E = ES.set(E, "passes", ES.get(E, "passes") + 1.0, relocate)
    mem = MEM.set(mem, "port_xy", jnp.full(2, jnp.nan), relocate)
    mem = MEM.set(mem, "has_search", 0.0, relocate)
    mem = MEM.set(mem, "search_clock", 0.0, relocate)
    mem = MEM.set(mem, "resume", 0.0, relocate)
    E, mem = _start_pass(C, E, mem, relocate)
    status = jnp.where(fail, FAILURE, jnp.where(done, SUCCESS, RUNNING))
    return E, mem, cmd, status, drop | relocate


def _timeout(C, E):
    return C.ob.t - ES.get(E, "t0") > C.k.search_timeout + C.ij.EPS_T


def _slide_stage(C, E, mem):
    """``slide``: along +u pressing f_meet; the loss of contact locates the port's edge (edge
    law), the hole's far wall means centring, a wall while on the top (y) means caught."""
    k, ob, ij = C.k, C.ob, C.ij
    MEM = ij.MEM
    tout = _timeout(C, E)
    go = ~tout
    axis = ES.get(E, "axis")
    ai = axis.astype(jnp.int32)
    u = jnp.zeros(2).at[ai].set(1.0)
    sup = C.press >= 0.5 * C.mf
    has_lost = ES.get(E, "has_lost") > 0
    a = go & ~has_lost & sup
    E = ES.set(E, "x_sup", ob.x[:2], a)
    E = ES.set(E, "ref", ob.depth, a)
    b = go & ~has_lost & ~sup & (ob.depth > ES.get(E, "ref") + k.dip)
    E = ES.set(E, "lost", ES.get(E, "x_sup") + u * k.edge_speed * k.edge_lag, b)
    E = ES.set(E, "has_lost", 1.0, b)
    has_lost = ES.get(E, "has_lost") > 0
    f_u = ob.lam[:2] @ u
    blk = f_u >= k.edge_block
    tr = go & has_lost & sup & ~blk
    E = ES.set(E, "has_lost", 0.0, tr)
    E = ES.set(E, "x_sup", ob.x[:2], tr)
    E = ES.set(E, "ref", ob.depth, tr)
    has_lost = ES.get(E, "has_lost") > 0
    pre = go & (ai == 1) & ~has_lost & blk
    rest, E = _blocked(C, E, ai, pre)
    stuck = pre & rest
    n_stuck = jnp.where(stuck, ES.get(E, "n_stuck") + 1.0, 0.0)
    E = ES.set(E, "n_stuck", n_stuck, go)
    caught = go & (n_stuck >= 3)
    tgt = ob.x[:2] - u * C.lead
    pxy = MEM.get(mem, "port_xy")
    cy = caught & jnp.isnan(pxy[0])
    mem = MEM.set(mem, "port_xy", pxy.at[1].set(tgt[1]), cy)
    E = ES.set(E, "target", tgt.at[1].add(C.top_hi[1] - C.plug_hi[1] - k.edge_inset), cy)
    E = _set(E, ob, _LIFT, cy)
    cc = caught & ~cy
    E = ES.set(E, "target", tgt, cc)
    E = _set(E, ob, _CENTRE, cc)
    sliding = go & ~caught & has_lost
    lost = ES.get(E, "lost")
    along = (ob.x[:2] - lost) @ u
    wall = sliding & blk & (along < 2 * C.lead + 5e-4)
    E = ES.set(E, "target", tgt, wall)
    E = _set(E, ob, _CENTRE, wall)
    edge = sliding & ~wall & (along >= k.edge_travel) & (ob.depth >= ES.get(E, "ref") + k.edge_drop)
    cpos = lost[ai] + C.plug_lo[ai] - C.top_hi[ai]
    pxy = MEM.get(mem, "port_xy")
    nx = jnp.isnan(pxy[0])
    pxy = pxy.at[ai].set(cpos)
    mem = MEM.set(mem, "port_xy", pxy, edge)
    t2 = ob.x[:2].at[ai].set(cpos)
    t2 = jnp.where((ai == 1) & nx, t2.at[1].set(cpos + C.top_hi[1] - C.plug_hi[1] - k.edge_inset),
                   jnp.where(ai == 0, t2.at[1].set(pxy[1]), t2))  # fmt: skip
    E = ES.set(E, "target", t2, edge)
    E = _set(E, ob, _LIFT, edge)
    still = go & (ES.get(E, "stage") == _SLIDE)
    xs = ES.get(E, "x_stage")
    travel = (ob.x[:2] - xs[:2]) @ u
    span = C.top_hi[ai] - C.top_lo[ai] + C.plug_hi[ai] - C.plug_lo[ai]
    noedge = still & (travel > span + 2 * C.radius)
    run = still & ~noedge
    kp = k.kp_pos
    x_d = xs.at[:2].add(u * k.edge_speed * (ob.t - ES.get(E, "t_stage")))
    v_ff = jnp.concatenate([k.edge_speed * u, jnp.zeros(4)])
    lam_d = jnp.zeros(6).at[2].set(-C.mf)
    cmd = ij._cmd(x_d, v_ff, lam_d, jnp.array([kp, kp, 0, kp, kp, kp]),
                  jnp.array([0, 0, 2 * k.kf_lin, 0, 0, 0]))  # fmt: skip
    cmd = jnp.where(run, cmd, C.hold(mem))
    fail = tout | noedge
    status = jnp.where(fail, FAILURE, RUNNING)
    return E, mem, cmd, status, go & ~still


def _rot0(C, mem):
    """(3,) ``EdgeSearch._rot0``: the meet's orientation."""
    return C.ij.MEM.get(mem, "x_meet")[3:]


def _lift_stage(C, E, mem):
    """``lift``: up to ``recover_lift`` above the top (``insertion_phases.lift``), then move."""
    k, ob, ij = C.k, C.ob, C.ij
    tout = _timeout(C, E)
    up = ~tout & (ob.depth <= ES.get(E, "ref") - k.recover_lift)
    E = _set(E, ob, _MOVE, up)
    z0, t0 = ES.get(E, "x_stage")[2], ES.get(E, "t_stage")
    x_d = ob.x.at[2].set(z0 + k.recover_speed * (ob.t - t0)).at[3:].set(_rot0(C, mem))
    kw, kp = k.kp_weak, k.kp_pos
    cmd = ij._cmd(x_d, jnp.zeros(6).at[2].set(k.recover_speed), jnp.zeros(6),
                  jnp.array([kw, kw, kp, kp, kp, kp]),
                  jnp.array([k.kf_lin, k.kf_lin, 0, 0, 0, 0]))  # fmt: skip
    cmd = jnp.where(tout, C.hold(mem), cmd)
    return E, mem, cmd, jnp.where(tout, FAILURE, RUNNING), up


def _move_stage(C, E, mem):
    """``move``: a straight line at ``edge_move_speed`` to the target, then down."""
    k, ob, ij = C.k, C.ob, C.ij
    tout = _timeout(C, E)
    xs, tgt = ES.get(E, "x_stage"), ES.get(E, "target")
    d = tgt - xs[:2]
    dist = jnp.linalg.norm(d)
    u = jnp.where(dist > 1e-12, d / jnp.where(dist > 1e-12, dist, 1.0), 0.0)
    s = jnp.minimum(k.edge_move_speed * (ob.t - ES.get(E, "t_stage")), dist)
    x_d = xs.at[:2].set(xs[:2] + s * u).at[3:].set(_rot0(C, mem))
    v = jnp.where(s < dist, k.edge_move_speed, 0.0)
    there = ~tout & (s >= dist) & (jnp.linalg.norm(ob.x[:2] - tgt) < 1e-4)
    E = _set(E, ob, _DOWN, there)
    kp = np.full(6, k.kp_pos, np.float32)
    cmd = ij._cmd(x_d, jnp.concatenate([v * u, jnp.zeros(4)]), jnp.zeros(6), kp, jnp.zeros(6))
    cmd = jnp.where(tout, C.hold(mem), cmd)
    return E, mem, cmd, jnp.where(tout, FAILURE, RUNNING), jnp.zeros((), bool)


def _down_stage(C, E, mem):
    """``down``: descend at ``edge_speed``; through the mouth -> probes; on the top -> the next
    axis (same tick)."""
    k, ob, ij = C.k, C.ob, C.ij
    tout = _timeout(C, E)
    go = ~tout
    through = go & (ob.depth >= ES.get(E, "ref") + C.ft)
    E = _start_probe(E, ob, through)
    top = go & ~through & (C.press >= C.mf)
    E = ES.set(E, "ref", ob.depth, top)
    E, mem = _next_axis(E, mem, ob, top)
    xs = ES.get(E, "x_stage")
    x_d = xs.at[2].add(-k.edge_speed * (ob.t - ES.get(E, "t_stage")))
    kp = np.full(6, k.kp_pos, np.float32)
    cmd = ij._cmd(x_d, jnp.zeros(6).at[2].set(-k.edge_speed), jnp.zeros(6), kp, jnp.zeros(6))
    cmd = jnp.where(tout, C.hold(mem), cmd)
    return E, mem, cmd, jnp.where(tout, FAILURE, RUNNING), through | top


def _centre_stage(C, E, mem):
    """``centre``: back by the lead against the far wall; through -> probes; after
    ``dip_time`` the located coordinate and the fine spiral (same tick)."""
    k, ob, ij = C.k, C.ob, C.ij
    MEM = ij.MEM
    tout = _timeout(C, E)
    go = ~tout
    through = go & (ob.depth >= ES.get(E, "ref") + C.ft)
    E = _start_probe(E, ob, through)
    late = go & ~through & (ob.t - ES.get(E, "t_stage") > k.dip_time + ij.EPS_T)
    ai = ES.get(E, "axis").astype(jnp.int32)
    tgt = ES.get(E, "target")
    pxy = MEM.get(mem, "port_xy")
    mem = MEM.set(mem, "port_xy", pxy.at[ai].set(tgt[ai]), late)
    xs = ES.get(E, "x_stage")
    E, mem = _fine(E, mem, ob, late)
    kp = k.kp_pos
    cmd = ij._cmd(xs.at[:2].set(tgt), jnp.zeros(6), jnp.zeros(6).at[2].set(-C.mf),
                  jnp.array([kp, kp, 0, kp, kp, kp]), jnp.array([0, 0, k.kf_lin, 0, 0, 0]))  # fmt: skip
    cmd = jnp.where(tout, C.hold(mem), cmd)
    return E, mem, cmd, jnp.where(tout, FAILURE, RUNNING), through | late


_BRANCHES = (_probe, _entered, _check, _fine_stage, _slide_stage, _lift_stage, _move_stage,
             _down_stage, _centre_stage)  # fmt: skip


def edge_start(L, ob, c, mem, E):
    """``EdgeSearch.start`` (first tick): t0, ref from the meet, passes 0; the port estimate
    cleared; ``entered`` when the meet already went in, else ``start_pass``."""
    from bttamp.manipulation.skills.insertion_jax import CONN, MEM

    C = _Ctx(L, ob, c)
    E = jnp.zeros_like(E)
    E = ES.set(E, "t0", ob.t)
    E = ES.set(E, "ref", MEM.get(mem, "depth_meet"))
    mem = MEM.set(mem, "port_xy", jnp.full(2, jnp.nan), MEM.get(mem, "edge_on") == 0)
    mem = MEM.set(mem, "edge_on", 1.0)
    d = ob.depth
    inside = (d >= C.ft) & (d <= CONN.get(c, "embed_depth") + CONN.get(c, "miss_margin"))
    E = _set(E, ob, _ENTERED, inside)
    E, mem = _start_pass(C, E, mem, ~inside)
    return E, mem


def edge_step(L, ob, c, mem, E):
    """One ``EdgeSearch.step``: (E, mem, cmd (31,), status)."""
    C = _Ctx(L, ob, c)

    def norm(E, mem, cmd, status, again):  # one output type for every branch
        f32 = lambda a: jnp.asarray(a, jnp.float32)  # noqa: E731
        return f32(E), f32(mem), f32(cmd), jnp.asarray(status, jnp.int32), jnp.asarray(again, bool)

    branches = [lambda E, mem, f=f: norm(*f(C, E, mem)) for f in _BRANCHES]

    def body(carry):
        E, mem, _, _, _, n = carry
        st = jnp.clip(ES.get(E, "stage"), 0, len(STAGES) - 1).astype(jnp.int32)
        E, mem, cmd, status, again = jax.lax.switch(st, branches, E, mem)
        again = jnp.asarray(again, bool)
        return E, mem, cmd, jnp.asarray(status, jnp.int32), again, n + 1

    def cond(carry):
        return carry[4] & (carry[5] < _MAX_PASSES)

    init = (E, mem, C.hold(mem), jnp.asarray(RUNNING, jnp.int32), jnp.ones((), bool),
            jnp.zeros((), jnp.int32))  # fmt: skip
    E, mem, cmd, status, _, _ = jax.lax.while_loop(cond, body, init)
    return E, mem, cmd, status
