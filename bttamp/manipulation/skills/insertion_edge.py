"""Coarse-to-fine *edge* search for rectangular ports (thesis §5.5, Fig. 5.5 contact states).

The blind spiral of eq. 5.12-5.14 covers the error disc at one pitch per turn: its time grows
with the disc's area (a 28 mm error on a DB-37 is ~4 m of spiral). The edge search uses the
contact state instead: sliding on the port's top face the plug is SURFACE (e_kappa = 001000:
only z constrained); the moment it loses the surface (the pressing force vanishes) is a
kappa transition whose position, with the connector model (plug face and port top extents from
the geometry, ``EdgeBounds``), locates the port along the slide axis:

    plug's trailing edge = port top's leading edge  at the loss of contact      (edge law)
    moving +u:  c_port = c_lost + plug_lo - top_hi;   moving -u: c_port = c_lost + plug_hi - top_lo

The plug loses the surface either off the port's outer edge (then it keeps sliding freely and
sinks beside the port) or into the hole (then the hole's far wall blocks the slide at once:
ENTERED constrains x, y, e_kappa = 110110). Stages:

| stage | motion | next |
| --- | --- | --- |
| ``check`` | first: press ``probe_force`` along +y (yaw yields only at rest) | moved past the lead-in's box: ``slide``; at rest 3 ticks: ``probe`` |
| ``slide`` | along +u (y; then x, riding on the top's +y wall) at ``edge_speed``, pressing f_meet in z | lost + free for ``edge_travel``: ``lift``; lost + blocked: ``centre``; on the top but stopped by a wall (y: the lead-in caught the far wall): y located, ``lift`` |
| ``lift`` | up to ``recover_lift`` above the mouth (compliant x, y), the meet's orientation | ``move`` |
| ``move`` | a straight line at ``edge_move_speed`` to the located coordinate | ``down`` |
| ``probe`` | lead-in probes +y, -y, +x, -x (yaw yields against the long walls), centre, press; then the yaw sweep | entered: SUCCESS; popped out / too wide: ``fine``; sank: probes restart |
| ``down`` | descend at ``edge_speed`` | surface: next axis' ``slide`` or ``fine``; entered: SUCCESS |
| ``centre`` | back along -u by clearance + chamfer (the tip's lead-in is against the far wall) | entered: SUCCESS; else ``fine`` |
| ``fine`` | the spiral of eq. 5.12-5.14 out to ``edge_fine`` (``Search``, spiral) | its outcome |

Units: m, N, s; poses (6,) in the hole frame.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from bttamp.bt import FAILURE, RUNNING, SUCCESS
from bttamp.sim import arm_connectors as ac

__all__ = ["EdgeBounds", "EdgeSearch", "edge_bounds"]

_Z = np.zeros(6)
_DEBUG = bool(__import__("os").environ.get("EDGE_DEBUG"))


class EdgeBounds(NamedTuple):
    """Extents of the plug's tip face (plug frame) and the port's top face (port frame), m.

    plug_lo, plug_hi: (2,) x, y of the face's bounding box; top_lo, top_hi: (2,) x, y of the
    top face's outer boundary; lead: m, clearance + chamfer (the tip's lead-in step).
    """

    plug_lo: tuple
    plug_hi: tuple
    top_lo: tuple
    top_hi: tuple
    lead: float


def edge_bounds(g: ac.ConnectorGeometry) -> EdgeBounds | None:
    """``EdgeBounds`` of a rectangular connector variant from its geometry (None for BNC:
    the post has no flat top to slide on).

    The top face is the wall ring of ``arm_connectors._rect_port``: x within +-(widest grown
    row + wall), y from the lowest row's grown bottom minus the wall to the cavity's top
    (RJ45: with the latch channel) plus the wall.
    """
    if g.category == "bnc":
        return None
    rows = ac._row_bounds(g, g.clearance)
    xo = max(hw for hw, _, _ in rows) + g.wall
    y_hi = rows[-1][2] + (ac._tab_channel(g)[2] if g.lock == "tab" else 0.0)
    return EdgeBounds((-0.5 * g.width, -0.5 * g.height), (0.5 * g.width, 0.5 * g.height),
                      (-xo, rows[0][1] - g.wall), (xo, y_hi + g.wall),
                      g.clearance + g.chamfer)  # fmt: skip


def _import_phases():
    from bttamp.manipulation.skills import insertion_phases as ph

    return ph


class EdgeSearch:
    """The edge search policy (module table); same interface as ``insertion_phases.Phase``.

    Args:
      p: ``ConnectorParams`` with ``bounds`` (``EdgeBounds``).
      mem: ``InsertionMemory``; ``mem.port_xy`` receives the located port (2,) (NaN: not yet).
      cfg: ``SearchConfig`` (its pitch and speed drive the fine spiral).
    """

    NAME = "Search"

    def __init__(self, p, mem, cfg):
        ph = _import_phases()
        if p.bounds is None:
            raise ValueError(f"connector {p.name!r}: the edge search needs EdgeBounds "
                             "(params_from_entry(..., bounds=edge_bounds(g)))")  # fmt: skip
        self.p, self.mem, self.cfg, self.k, self.reason = p, mem, cfg, p.phase, ""
        self.b = p.bounds
        self._fine_cfg = dataclasses.replace(cfg, strategy="spiral")
        self._ph = ph

    # -- helpers -----------------------------------------------------------------------
    def _log(self, obs, what):
        self.mem.log.append((obs.t, self.NAME, what))

    def _done(self, obs, what):
        self.mem.entry_xy, self.mem.search_clock = obs.x[:2].copy(), 0.0
        self._log(obs, f"SUCCESS {what}")
        return self._ph.hold(obs.x, self.mem.pressing, self.k.kp_pos), SUCCESS

    def _fail(self, obs, why):
        self.reason = why
        self._log(obs, f"FAILURE: {why}")
        return self._ph.hold(obs.x, self.mem.pressing, self.k.kp_pos), FAILURE

    def _set(self, obs, stage, **kw):
        if _DEBUG:
            print(f"  {obs.t:.2f} {stage} x={obs.x[:3] * 1e3} press={-obs.lam[2]:.1f}")
        self.stage, self.t_stage, self.x_stage = stage, obs.t, obs.x.copy()
        self.__dict__.update(kw)

    def _slide(self, obs, axis):
        u = np.zeros(2)
        u[axis] = 1.0
        self._set(obs, "slide", axis=axis, u=u, lost=None, x_sup=obs.x[:2].copy(),
                  lost_press=False, n_stuck=0, x_prev=obs.x[:2].copy(), t_prev=obs.t)  # fmt: skip

    def _fine(self, obs, resume=False):
        self._set(obs, "fine")
        p = self.p._replace(search_radius=self.k.edge_fine)
        self.inner = self._ph.Search(p, self.mem, self._fine_cfg)
        self.inner.start(obs)

    @property
    def _rot0(self):
        """(3,) the orientation to move with off the top: the meet's (the probes' yaw
        changes stay local to one probe sequence)."""
        m = self.mem
        return (m.x_meet if m.x_meet is not None else self.x0)[3:]

    @property
    def _dip(self):
        return min(self.k.dip, 0.5 * self.b.lead)  # m, the lead-in has dropped in

    def _resume_fine(self, obs, why):
        if self.initial:  # the first probe found the top, not the hole: locate by edges
            self.initial, self.ref = False, obs.depth
            self._log(obs, f"edge search: {why}: on the top")
            self._next_axis(obs)
            return self._ph.hold(obs.x, self.mem.pressing, self.k.kp_pos), RUNNING
        self._log(obs, f"edge search: {why}, the fine spiral goes on")
        self.ref = max(self.ref, obs.depth)  # the plug rests on a surface here (a tilted top)
        self.probes += 1
        if self.probes > 3 and self.passes < self.k.edge_passes:  # locate the port afresh
            self.passes += 1
            self.mem.port_xy = np.full(2, np.nan)
            self._log(obs, f"edge search: pass {self.passes + 1}")
            self.start_pass(obs)
            return self._ph.hold(obs.x, self.mem.pressing, self.k.kp_pos), RUNNING
        if self.inner is None:
            self._fine(obs)
            return self._ph.hold(obs.x, self.mem.pressing, self.k.kp_pos), RUNNING
        self.stage = "fine"
        self.inner.t_last = obs.t
        self.inner.clock += 2 * self.b.lead / max(self._fine_cfg.speed, 1e-6)  # past the spot
        return self._ph.hold(obs.x, self.mem.pressing, self.k.kp_pos), RUNNING

    def _start_probe(self, obs):
        self._set(obs, "probe", j=0, ctr=obs.x[:2].copy(), ext=np.zeros(4), t_probe=obs.t,
                  yaw_ref=float(obs.x[5]), x_prev=obs.x[:2].copy(), t_prev=obs.t,
                  d_probe=obs.depth, restarts=0, yaw_prev=float(obs.x[5]),
                  t_yaw=obs.t)  # fmt: skip
        return self._probe_step(obs)

    def _blocked(self, obs, axis) -> bool:
        """Whether the tip is at rest along ``axis`` (slower than ``edge_rest`` m/s since the
        last tick): the probe's wall holds it."""
        dt = max(obs.t - self.t_prev, 1e-9)
        v = abs(obs.x[axis] - self.x_prev[axis]) / dt
        self.x_prev, self.t_prev = obs.x[:2].copy(), obs.t
        return v < self.k.edge_rest

    def _probe_step(self, obs):
        """Centring by the lead-in (ENTERED partially: the tip's lead-in in the hole constrains
        x, y to a box of half-width clearance + chamfer): press ``probe_force`` along +y, -y,
        +x, -x for ``edge_probe`` s each, centre on the mid-points, then press in. Also after
        the tip entered without it (the walls then bound x, y to +-clearance): the probes line
        the plug's yaw up with the walls before Embed.

        Yaw: stiff while the tip moves (a tilted top's friction acts at one end of the plug
        and would turn it), compliant once a y probe's wall stops it (the long wall bears on
        the lead-in and turns it into line); held at that yaw through the x probes and the
        press. A tip that sinks by the dip during the probes has changed contact (more of the
        lead-in went in): the probes restart there. Centred but not in after ``edge_settle``
        s: the *yaw sweep* - a triangle wave of amplitude ``edge_sweep`` rad about the held
        yaw at ``edge_sweep_rate`` rad/s, x, y compliant, pressing f_meet: the widest plugs
        (DB-37/50, C19/C21-like) fit only within 2 c / W ~ 0.4-0.7 deg of the port's yaw, and
        the plug drops in as the sweep passes it."""
        k, p = self.k, self.p
        rel = obs.depth - self.ref
        if rel >= p.found_travel and (self.j >= 4 or obs.depth - self.d_probe >= p.found_travel):
            # centred and pressed in, or sank by found_travel during the probes (in by itself)
            return self._done(obs, f"entered at depth {obs.depth * 1e3:.2f} mm (centred)")
        if rel < 0.5 * self._dip:
            return self._resume_fine(obs, "lead-in popped out")
        j, dt = self.j, obs.t - self.t_probe
        a = (1, 1, 0, 0)[j] if j < 4 else 1
        rest = self._blocked(obs, a)
        if j < 4 and obs.depth - self.d_probe > self._dip and self.restarts < 2:
            self.restarts += 1  # sank further in: the extents so far were at another contact
            self.j, self.t_probe, self.d_probe = 0, obs.t, obs.depth
            self.ctr = obs.x[:2].copy()
            j, dt = 0, 0.0
        yaw_rate = (obs.x[5] - self.yaw_prev) / max(obs.t - self.t_yaw, 1e-9)
        self.yaw_prev, self.t_yaw = float(obs.x[5]), obs.t
        turning = j < 2 and abs(yaw_rate) > k.edge_yaw_rest and dt < 4 * k.edge_probe
        if j < 4 and dt >= k.edge_probe and not turning:
            a, sgn = (1, 1, 0, 0)[j], (1, -1, 1, -1)[j]
            self.ext[j] = obs.x[a]
            if sgn < 0:
                span = self.ext[j - 1] - self.ext[j]
                if span > 2 * self.b.lead + 5e-4:  # not the lead-in's box: the outer edge
                    return self._resume_fine(obs, f"probe span {span * 1e3:.2f} mm")
                self.ctr[a] = 0.5 * (self.ext[j - 1] + self.ext[j])
            self.j, self.t_probe = j + 1, obs.t
            j, dt = self.j, 0.0
        t_sweep = 4 * k.edge_sweep / k.edge_sweep_rate
        if j >= 4 and dt > k.edge_settle + t_sweep:
            return self._resume_fine(obs, "centred but not entered")
        w = k.kp_weak
        x_d = self.x_stage.copy()
        x_d[:2] = self.ctr
        x_d[5] = self.yaw_ref
        lam_d = np.r_[0, 0, -p.meet_force, 0, 0, 0]
        kp_x = np.r_[k.kp_pos, k.kp_pos, 0, k.kp_pos, k.kp_pos, k.kp_pos]
        kp_f = np.r_[0, 0, k.kf_lin, 0, 0, 0]
        v_ff = _Z
        if j < 2 and rest and dt > 0.25 * k.edge_probe:  # against the long wall: yaw yields
            x_d[5], kp_x[5], kp_f[5] = obs.x[5], 0.0, k.edge_yaw_gain * k.kf_rot
            self.yaw_ref = float(obs.x[5])
        if j < 4:
            a, sgn = (1, 1, 0, 0)[j], (1, -1, 1, -1)[j]
            lam_d[a], kp_x[a], kp_f[a] = sgn * k.probe_force, 0.0, 2 * k.kf_lin
        elif dt > k.edge_settle:  # the yaw sweep (triangle wave from the held yaw)
            s = (dt - k.edge_settle) * k.edge_sweep_rate / k.edge_sweep
            x_d[5] = self.yaw_ref + k.edge_sweep * (1.0 - abs((s + 1.0) % 4.0 - 2.0))
            up = ((s + 1.0) % 4.0) < 2.0
            v_ff = np.r_[0, 0, 0, 0, 0, k.edge_sweep_rate if up else -k.edge_sweep_rate]
            if k.edge_sweep_xy:
                kp_x[:2], kp_f[:2] = w, k.kf_lin
        return self._ph.Command(x_d, v_ff, lam_d, kp_x, kp_f), RUNNING

    # -- policy ------------------------------------------------------------------------
    def start(self, obs):
        self.t0, self.x0 = obs.t, np.asarray(obs.x, float).copy()
        m = self.mem
        self.ref, self.passes, self.inner, self.probes = m.depth_meet, 0, None, 0
        self.initial = False
        if m.resume and m.search_x0 is not None:  # after Recover: the fine spiral resumes
            self._fine(obs, resume=True)
            return
        if m.port_xy is None:
            m.port_xy = np.full(2, np.nan)
        p = self.p
        if p.found_travel <= obs.depth <= p.embed_depth + p.miss_margin:  # the meet went in
            self._set(obs, "entered")
            return
        self.passes = 0
        self.start_pass(obs)

    def start_pass(self, obs):
        m = self.mem
        self.inner, self.probes, self.initial = None, 0, False
        on_top = -obs.lam[2] >= 0.5 * self.p.meet_force and abs(obs.depth) < self.p.found_travel
        if on_top and np.isnan(m.port_xy).all():
            # the meet may have put the lead-in into the hole already (a small error): probe
            # first; free motion beyond the lead-in's box means the top, then the slides
            self.ref, self.initial = obs.depth - self._dip, True
            self._set(obs, "check", x_prev=obs.x[:2].copy(), t_prev=obs.t, n_rest=0)
        elif on_top:  # the surface height (depth) where the plug met the top
            self.ref = obs.depth
            self._next_axis(obs)
        else:  # a restart off the top: back above the best estimate, meet again
            self.ref = m.depth_meet
            tgt = np.where(np.isnan(m.port_xy), m.x_meet[:2] if m.x_meet is not None else
                           obs.x[:2], m.port_xy)  # fmt: skip
            self._set(obs, "lift", target=tgt)

    def _next_axis(self, obs):
        if np.isnan(self.mem.port_xy[1]):
            self._slide(obs, 1)
        elif np.isnan(self.mem.port_xy[0]):
            self._slide(obs, 0)
        else:
            self._fine(obs)

    def step(self, obs):
        k, p = self.k, self.p
        ph = self._ph
        if self.stage == "probe":
            return self._probe_step(obs)
        if self.stage == "entered":
            return self._done(obs, f"entered at depth {obs.depth * 1e3:.2f} mm (at the meet)")
        if self.stage == "check":  # push +y: free beyond the lead-in's box = on the top
            if obs.x[1] - self.x_stage[1] > 2 * self.b.lead + 3e-4:
                self.initial, self.ref = False, obs.depth
                self._next_axis(obs)
                return self.step(obs)
            rest = self._blocked(obs, 1) if hasattr(self, "t_prev") else False
            self.n_rest = self.n_rest + 1 if rest else 0
            if obs.t - self.t_stage > 3 * k.edge_probe and (
                self.n_rest >= 3 or obs.t - self.t_stage > 10 * k.edge_probe
            ):  # stopped by a wall (at rest for 3 ticks, not just slowed by friction): in the hole
                self._log(obs, "edge search: the lead-in is in the hole")
                return self._start_probe(obs)
            x_d = self.x_stage.copy()
            lam_d = np.r_[0, k.probe_force, -p.meet_force, 0, 0, 0]
            kp_x = np.r_[k.kp_pos, 0, 0, k.kp_pos, k.kp_pos, k.kp_pos]
            kp_f = np.r_[0, 2 * k.kf_lin, k.kf_lin, 0, 0, 0]
            if rest:  # yaw yields only against a wall (sliding, a tilted top's friction turns it)
                x_d[5], kp_x[5], kp_f[5] = obs.x[5], 0.0, k.kf_rot
                self.x_stage[5] = obs.x[5]
            return ph.Command(x_d, _Z, lam_d, kp_x, kp_f), RUNNING
        if self.stage == "fine":
            if obs.depth - self.ref >= self._dip:  # the lead-in (or more) dropped in
                return self._start_probe(obs)
            cmd, st = self.inner.step(obs._replace(depth=obs.depth - self.ref))
            self.reason = self.inner.reason
            if st == FAILURE and "exhausted" in self.reason and self.passes < k.edge_passes:
                # the located port was off by more than edge_fine: locate it again from here
                self.passes += 1
                m = self.mem
                m.port_xy = np.full(2, np.nan)
                m.search_x0, m.search_clock, m.resume = None, 0.0, False
                self._log(obs, f"edge search: pass {self.passes + 1}")
                self.start_pass(obs)
                return self.step(obs)
            return cmd, st
        if obs.t - self.t0 > k.search_timeout:
            return self._fail(obs, "edge search timeout")
        press = -obs.lam[2]
        kp = np.full(6, k.kp_pos)
        if self.stage == "slide":
            u3 = np.r_[self.u, 0.0]
            if self.lost is None:
                if press >= 0.5 * p.meet_force:  # SURFACE: remember the last supported spot
                    self.x_sup, self.ref = obs.x[:2].copy(), obs.depth
                elif obs.depth > self.ref + k.dip:  # lost the surface (kappa: SURFACE -> ?)
                    self.lost = self.x_sup + self.u * k.edge_speed * k.edge_lag
            if (
                self.lost is not None
                and press >= 0.5 * p.meet_force
                and not (float(obs.lam[:2] @ self.u) >= k.edge_block)
            ):  # a transient (the support moved between walls): still SURFACE
                self.lost = None
                self.x_sup, self.ref = obs.x[:2].copy(), obs.depth
            stuck = (  # (y only: the x slide rides on the +y wall, away from the hole)
                self.axis == 1
                and self.lost is None
                and float(obs.lam[:2] @ self.u) >= k.edge_block
                and self._blocked(obs, self.axis)
            )  # on the top, yet a wall stops the slide: part of the lead-in caught the hole
            self.n_stuck = self.n_stuck + 1 if stuck else 0
            if self.n_stuck >= 3:
                a = self.axis
                tgt = obs.x[:2] - self.u * self.b.lead
                self._log(obs, f"edge search: caught on the hole's far wall along {'xy'[a]}")
                if np.isnan(self.mem.port_xy[0]):  # y is known: the x slide next
                    self.mem.port_xy[1] = tgt[1]
                    tgt[1] += self.b.top_hi[1] - self.b.plug_hi[1] - k.edge_inset
                    self._set(obs, "lift", target=tgt)
                else:
                    self._set(obs, "centre", target=tgt)
            if self.stage == "slide" and self.lost is not None:
                along = float((obs.x[:2] - self.lost) @ self.u)
                blocked = float(obs.lam[:2] @ self.u) >= k.edge_block
                if blocked and along < 2 * self.b.lead + 5e-4:  # the hole's far wall
                    self._log(obs, "edge search: in the hole, centring")
                    tgt = obs.x[:2] - self.u * self.b.lead
                    self._set(obs, "centre", target=tgt)
                elif along >= k.edge_travel and obs.depth >= self.ref + k.edge_drop:
                    # slid on freely and sank past any tilt of the top: the port's outer edge
                    a = self.axis
                    c = self.lost[a] + self.b.plug_lo[a] - self.b.top_hi[a]
                    self.mem.port_xy[a] = c
                    self._log(obs, f"edge search: port {'xy'[a]} = {c * 1e3:.2f} mm")
                    tgt = obs.x[:2].copy()
                    tgt[a] = c
                    if a == 1 and np.isnan(self.mem.port_xy[0]):
                        # the x slide rides on the top's +y wall (flush with its outer edge,
                        # ``edge_inset`` inside): no part of the hole can catch the plug
                        tgt[1] = c + self.b.top_hi[1] - self.b.plug_hi[1] - k.edge_inset
                    elif a == 0:
                        tgt[1] = self.mem.port_xy[1]
                    self._set(obs, "lift", target=tgt)
            if self.stage == "slide":
                travel = float((obs.x[:2] - self.x_stage[:2]) @ self.u)
                a = self.axis
                span = self.b.top_hi[a] - self.b.top_lo[a] + self.b.plug_hi[a] - self.b.plug_lo[a]
                if travel > span + 2 * p.search_radius:
                    return self._fail(obs, f"edge search: no edge along {'xy'[a]}")
                x_d = self.x_stage.copy()
                x_d[:2] += self.u * k.edge_speed * (obs.t - self.t_stage)
                v_ff = np.r_[k.edge_speed * u3, 0, 0, 0]
                kp_x = np.r_[k.kp_pos, k.kp_pos, 0, k.kp_pos, k.kp_pos, k.kp_pos]
                kp_f = np.r_[0, 0, 2 * k.kf_lin, 0, 0, 0]
                lam_d = np.r_[0, 0, -p.meet_force, 0, 0, 0]
                return ph.Command(x_d, v_ff, lam_d, kp_x, kp_f), RUNNING
        if self.stage == "lift":
            if obs.depth <= self.ref - k.recover_lift:
                self._set(obs, "move", target=self.target)
            else:
                return ph.lift(obs, self.x_stage[2], self.t_stage, self._rot0, k), RUNNING
        if self.stage == "move":  # a straight line at edge_move_speed (feed-forward), then hold
            d = self.target - self.x_stage[:2]
            dist = float(np.linalg.norm(d))
            u = d / dist if dist > 1e-12 else np.zeros(2)
            s = min(k.edge_move_speed * (obs.t - self.t_stage), dist)
            x_d = self.x_stage.copy()
            x_d[:2] = self.x_stage[:2] + s * u
            x_d[3:] = self._rot0
            v = k.edge_move_speed if s < dist else 0.0
            if s >= dist and np.linalg.norm(obs.x[:2] - self.target) < 1e-4:
                self._set(obs, "down")
            return ph.Command(x_d, np.r_[v * u, 0, 0, 0, 0], _Z, kp, _Z), RUNNING
        if self.stage == "down":
            if obs.depth >= self.ref + p.found_travel:  # through the mouth: centre, align
                return self._start_probe(obs)
            if press >= p.meet_force:  # on the top again
                self.ref = obs.depth
                self._next_axis(obs)
                return self.step(obs)
            x_d = self.x_stage.copy()
            x_d[2] -= k.edge_speed * (obs.t - self.t_stage)
            v_ff = np.r_[0, 0, -k.edge_speed, 0, 0, 0]
            return ph.Command(x_d, v_ff, _Z, kp, _Z), RUNNING
        # centre: the tip's lead-in sits against the far wall; step back by the lead
        if obs.depth >= self.ref + p.found_travel:
            return self._start_probe(obs)
        if obs.t - self.t_stage > k.dip_time:
            self.mem.port_xy[self.axis] = self.target[self.axis]
            self._fine(obs)
            return self.step(obs)
        x_d = self.x_stage.copy()
        x_d[:2] = self.target
        kp_x = np.r_[k.kp_pos, k.kp_pos, 0, k.kp_pos, k.kp_pos, k.kp_pos]
        kp_f = np.r_[0, 0, k.kf_lin, 0, 0, 0]
        lam_d = np.r_[0, 0, -p.meet_force, 0, 0, 0]
        return ph.Command(x_d, _Z, lam_d, kp_x, kp_f), RUNNING


def _finite(v) -> bool:
    return all(math.isfinite(x) for x in np.ravel(v))
