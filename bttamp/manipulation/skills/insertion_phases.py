"""Insertion phases as small host policies (thesis §5.5, Fig. 5.4-5.5, eq. 5.11-5.15).

A phase maps observations to a ``Command`` for the parallel force/position controller
(eq. 5.6-5.9) and a status, and reads/writes the shared ``InsertionMemory`` (meet pose,
contact state, lock, reasons). The behavior-tree leaves of ``insertion_tree`` wrap them.

| phase | command | SUCCESS | FAILURE |
| --- | --- | --- | --- |
| ``Meet`` | linear move along v_dir = -z at ``v`` | eq. 5.11: v_dir . f >= f_meet | past the port / timeout |
| ``Recover`` | after a failed attempt: lift above the mouth, re-centre on the resumed pattern point | re-centred (first attempt: at once) | pattern exhausted |
| ``Search`` | press f_meet in z; x, y (or tilt) follow the pattern (resumed after a miss, skipping the missed spot) | depth >= found_travel | pattern done / MISSED |
| ``Embed`` | force ramp in z, compliant x y and rotations | depth >= d_k - tol and press >= f_embed | JAMMED ``jam_time``, stall, MISSED (recorded) |
| ``Deconflict`` | zero wrench on every axis, hold the pose | wrench zeroed for 0.1 s | timeout / after a miss |
| ``Lock`` | by lock type: screw/twist turn, push press, tab/null pass | turned / pressed | turn blocked |
| ``PullTest`` | pull ``pull_force`` along +z | held (travel < ``pull_travel``) | pulled out |
| ``Unlock`` | twist/screw back, tab press (kept on), push press | done | turn blocked |
| ``Extract`` | move out along +z, compliant lateral | tip 3 mm out of the mouth | force limit (still locked) |

Every gain, speed, timeout and threshold is a field of ``PhaseParams`` (``p.phase``; defaults
documented there), overridable from the experiment config.

A *miss* (the tip slid off the outside of a protruding port after Search saw it drop: Embed
then finds MISSED) is recorded in the memory; the Insert tree's outer retry runs ``Recover``,
which lifts the plug ``recover_lift`` above the mouth, moves the search origin away from the
miss (``miss_shift``: the tip fell off the far side of the port) and re-centres on the
restarted pattern; Search resumes there, skipping pattern points within ``miss_skip`` of every
recorded miss. After a jam Deconflict could not clear, it resumes where it stopped.

Units: m, rad, N, N m, s. Poses (6,) are position and rotation vector in the hole frame.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from bttamp.bt import FAILURE, RUNNING, SUCCESS
from bttamp.manipulation.knowledge import LockType
from bttamp.manipulation.skills import insertion_search as srch
from bttamp.manipulation.skills.insertion_contact import (
    BOTTOMED,
    ENTERED,
    JAMMED,
    LOCKED,
    MISSED,
    ConnectorParams,
    PhaseParams,
    classify,
)

__all__ = [
    "PHASES",
    "Command",
    "Deconflict",
    "Embed",
    "Extract",
    "InsertionMemory",
    "Lock",
    "Meet",
    "Obs",
    "Phase",
    "PullTest",
    "Recover",
    "Search",
    "SearchConfig",
    "Unlock",
    "hold",
]

_DEFAULT = PhaseParams()
_Z = np.zeros(6)
_LIN, _ROT = np.r_[1.0, 1, 1, 0, 0, 0], np.r_[0.0, 0, 0, 1, 1, 1]


class Command(NamedTuple):
    """Set point of the compliance controller.

    x_d: (6,) pose reference; v_ff: (6,) reference twist (feed-forward), m/s | rad/s;
    lam_d: (6,) desired wrench on the environment, N | N m; kp_x: (6,) 1/s (eq. 5.6);
    kp_f: (6,) m/(N s) | rad/(N m s) (eq. 5.8); press: N on the RJ45 tab keypoint.
    """

    x_d: np.ndarray
    v_ff: np.ndarray
    lam_d: np.ndarray
    kp_x: np.ndarray
    kp_f: np.ndarray
    press: float = 0.0


class Obs(NamedTuple):
    """t: s; x: (6,) TCP pose; lam: (6,) wrench on the environment (filtered); depth: m past
    the estimated mouth."""

    t: float
    x: np.ndarray
    lam: np.ndarray
    depth: float


@dataclasses.dataclass
class InsertionMemory:
    """What the phases share (the blackboard of the insertion tree).

    x_meet: (6,) pose where the meet tripped; depth_meet: m; state: last contact state;
    locked: lock verified by the pull test; pressing: tab pressed (unlock) N; log: (t, phase,
    event) lines; jams: Deconflict count.
    search_x0: (6,) search origin; search_clock: s, pattern clock where the search stopped
    (inf: pattern exhausted); search_path: (n, 3) pattern offsets; entry_xy: (2,) where the last
    search saw the tip enter; misses: list of (2,) entry points that turned out MISSED;
    missed: the last embed attempt ended MISSED; resume: Recover re-centred, Search resumes;
    search_dt: s between pattern points; port_xy: (2,) port located by the edge search (NaN
    where not yet); attempts: Recover runs (search attempts started).
    """

    x_meet: np.ndarray | None = None
    depth_meet: float = 0.0
    state: int = 0
    locked: bool = False
    pressing: float = 0.0
    jams: int = 0
    log: list = dataclasses.field(default_factory=list)
    search_x0: np.ndarray | None = None
    search_clock: float = 0.0
    search_path: np.ndarray | None = None
    entry_xy: np.ndarray | None = None
    misses: list = dataclasses.field(default_factory=list)
    missed: bool = False
    resume: bool = False
    search_dt: float = 0.01
    port_xy: np.ndarray | None = None
    attempts: int = 0


def hold(x, press: float = 0.0, kp: float = _DEFAULT.kp_pos) -> Command:
    """Position hold of pose ``x`` (6,) on every axis (gain ``kp`` 1/s)."""
    return Command(np.asarray(x, float).copy(), _Z, _Z, np.full(6, kp), _Z, press)


def lift(obs, z0: float, t0: float, rot, k) -> Command:
    """Rise at ``k.recover_speed`` from height ``z0`` (set at time ``t0``), rotation held at
    ``rot`` (3,), x/y compliant (weak servo, force null) so the plug follows the port."""
    x_d = obs.x.copy()
    x_d[2] = z0 + k.recover_speed * (obs.t - t0)
    x_d[3:] = rot
    v_ff = np.r_[0, 0, k.recover_speed, 0, 0, 0]
    kp_x = np.r_[k.kp_weak, k.kp_weak, k.kp_pos, k.kp_pos, k.kp_pos, k.kp_pos]
    kp_f = np.r_[k.kf_lin, k.kf_lin, 0, 0, 0, 0]
    return Command(x_d, v_ff, _Z, kp_x, kp_f)


class Phase:
    """A phase policy: ``start(obs)`` then ``step(obs) -> (Command, status)``; ``reason``
    names a failure."""

    NAME = ""

    def __init__(self, p: ConnectorParams, mem: InsertionMemory):
        self.p, self.mem, self.reason = p, mem, ""
        self.k = p.phase

    def start(self, obs: Obs) -> None:
        self.t0, self.x0 = obs.t, np.asarray(obs.x, float).copy()

    def step(self, obs: Obs) -> tuple[Command, int]:
        raise NotImplementedError

    def fail(self, obs: Obs, reason: str):
        self.reason = reason
        self.mem.log.append((obs.t, self.NAME, f"FAILURE: {reason}"))
        return hold(obs.x, self.mem.pressing, self.k.kp_pos), FAILURE

    def done(self, obs: Obs, what: str = ""):
        self.mem.log.append((obs.t, self.NAME, f"SUCCESS {what}".strip()))
        return hold(obs.x, self.mem.pressing, self.k.kp_pos), SUCCESS

    def state(self, obs: Obs) -> int:
        s = int(classify(self.p, obs.lam, obs.depth))
        self.mem.state = s
        return s


class Meet(Phase):
    """Linear move along v_dir = -z until eq. 5.11 trips: v_dir . (R_ee f) >= f_meet, with f
    the force the plug applies on the environment (the sensor reads -f), i.e. press >= f_meet.

    Beside the port: when the tip passes the mouth by d_kappa + miss_margin without contact,
    the plug is wholly beside the port. It then sweeps a spiral (pitch ``beside_pitch``) at
    that height, below the port's top, until a lateral force >= f_meet shows the port's outer
    wall; it lifts ``recover_lift`` above the mouth, steps ``beside_step`` towards the wall
    (along the contact force) and meets again, at most ``beside_attempts`` times.
    """

    NAME = "Meet"

    def __init__(self, p, mem, v: float | None = None, timeout: float | None = None):
        super().__init__(p, mem)
        self.v = self.k.meet_speed if v is None else v
        self.timeout = self.k.meet_timeout if timeout is None else timeout

    def start(self, obs):
        super().start(obs)
        self.stage, self.tries, self.t_stage = "down", 0, obs.t

    def _stage(self, obs, stage):
        self.stage, self.t_stage, self.x_stage = stage, obs.t, obs.x.copy()

    def step(self, obs):
        k, p = self.k, self.p
        if obs.t - self.t0 > self.timeout * (1 + self.tries) + 30.0:
            return self.fail(obs, f"no contact in {obs.t - self.t0:.0f} s")
        kp = np.full(6, k.kp_pos)
        if self.stage == "down":
            v_dir = np.r_[0.0, 0.0, -1.0]
            if v_dir @ obs.lam[:3] >= p.meet_force:  # (5.11)
                if obs.depth > p.embed_depth + p.miss_margin:
                    return self.fail(obs, f"met a surface {obs.depth * 1e3:.1f} mm past the mouth")
                self.mem.x_meet, self.mem.depth_meet = obs.x.copy(), obs.depth
                self.state(obs)
                return self.done(obs, f"at depth {obs.depth * 1e3:.2f} mm")
            if obs.depth > p.embed_depth + p.miss_margin:  # beside the port: find its wall
                if self.tries >= k.beside_attempts:
                    return self.fail(obs, "no surface met")
                self.tries += 1
                self.mem.log.append((obs.t, self.NAME, "beside the port: wall search"))
                self._stage(obs, "sweep")
                db, dr = srch.archimedes_steps(k.beside_pitch, k.recover_speed * 0.01,
                                               p.search_radius)  # fmt: skip
                self.sweep = srch.spiral(db, dr)
            elif obs.t - self.t_stage > self.timeout:
                return self.fail(obs, f"no contact in {self.timeout} s")
            else:
                x_d = self.x_stage.copy() if self.tries else self.x0.copy()
                x_d[2] -= self.v * (obs.t - self.t_stage)
                return Command(x_d, np.r_[self.v * v_dir, 0, 0, 0], _Z, kp, _Z), RUNNING
        if self.stage == "sweep":
            f_lat = obs.lam[:2]
            if np.linalg.norm(f_lat) >= p.meet_force:  # the port's outer wall
                self.u = f_lat / np.linalg.norm(f_lat)
                self._stage(obs, "up")
            else:
                i = int((obs.t - self.t_stage) / 0.01)
                if i >= len(self.sweep):
                    return self.fail(obs, "no surface met (wall search exhausted)")
                x_d = self.x_stage.copy()
                x_d[:2] += self.sweep[i, :2]
                return Command(x_d, _Z, _Z, kp, _Z), RUNNING
        if self.stage == "up":
            if obs.depth <= -k.recover_lift:
                self._stage(obs, "over")
                self.target = obs.x[:2] + k.beside_step * self.u
            else:
                x_d = self.x_stage.copy()
                x_d[2] += k.recover_speed * (obs.t - self.t_stage)
                return Command(x_d, np.r_[0, 0, k.recover_speed, 0, 0, 0], _Z, kp, _Z), RUNNING
        # over: move above the wall, then meet again
        x_d = self.x_stage.copy()
        x_d[:2] = self.target
        if np.linalg.norm(obs.x[:2] - self.target) < 2e-4:
            self._stage(obs, "down")
        return Command(x_d, _Z, _Z, kp, _Z), RUNNING


@dataclasses.dataclass(frozen=True)
class SearchConfig:
    """Search policy settings.

    strategy: ``"spiral"`` (eq. 5.12-5.14), ``"lissajous"`` (eq. 5.15), ``"tilt"`` or ``"edge"``
      (``insertion_edge``: contact-state edge location, then a fine spiral; rectangular ports,
      BNC falls back to the spiral).
    pitch: m per spiral turn; speed: m/s along the pattern; dt: s between pattern points.
    lissajous_omega: (2,) rad/s for x, y; lissajous_sigma: time exponent.
    tilt_angle: rad; tilt_omega: rad/s.
    """

    strategy: str = "spiral"
    pitch: float = 0.6e-3
    speed: float = 0.03
    dt: float = 0.01
    lissajous_omega: tuple = (9.0, 7.0)
    lissajous_sigma: float = 1.0
    tilt_angle: float = math.radians(3.0)
    tilt_omega: float = 4.0

    def __post_init__(self):
        if self.strategy not in ("spiral", "lissajous", "tilt", "edge"):
            raise ValueError(f"SearchConfig.strategy={self.strategy!r}; expected 'spiral', "
                             "'lissajous', 'tilt' or 'edge'")  # fmt: skip


class Search(Phase):
    """Blind search around the meet point pressing f_meet along -z, until the tip drops past
    the mouth by ``found_travel`` (contact state ENTERED or deeper). After ``Recover`` it resumes
    the pattern where the last attempt stopped, skipping points within ``miss_skip`` of a miss.
    """

    NAME = "Search"

    def __init__(self, p, mem, cfg: SearchConfig | None = None, timeout: float | None = None):
        super().__init__(p, mem)
        self.cfg = SearchConfig() if cfg is None else cfg
        self.timeout = self.k.search_timeout if timeout is None else timeout

    def _pattern(self):
        c, R = self.cfg, self.p.search_radius
        if c.strategy == "spiral":
            db, dr = srch.archimedes_steps(c.pitch, c.speed * c.dt, R)
            return np.vstack([np.zeros(3), srch.spiral(db, dr, beta0=-math.pi / 4)])
        n = int(self.timeout / c.dt)
        if c.strategy == "lissajous":  # amplitude grows to R over the search time
            t = np.arange(n) * c.dt
            T = R / c.speed * 4.0
            eta = np.r_[R, R] / T**c.lissajous_sigma
            xy = srch.lissajous(
                t, eta, c.lissajous_sigma, np.r_[c.lissajous_omega], np.r_[0, 0.5 * math.pi]
            )
            return np.c_[xy, np.zeros(n)]
        return srch.tilt(np.arange(n) * c.dt, c.tilt_angle, c.tilt_omega)

    def start(self, obs):
        super().start(obs)
        m = self.mem
        self.t_last, self.t_dip = obs.t, None
        if m.resume and m.search_x0 is not None:  # resumed after Recover
            self.x0, self.clock, self.path = m.search_x0.copy(), m.search_clock, m.search_path
        else:
            self.clock, self.path = 0.0, self._pattern()
        m.resume = False
        m.search_x0, m.search_path, m.search_dt = self.x0.copy(), self.path, self.cfg.dt
        self.skip = _skipped(self.path, self.x0, m.misses, self.k.miss_skip, self.cfg.strategy)

    def step(self, obs):
        s, k, m = self.state(obs), self.k, self.mem
        if s == MISSED:  # fell off the port top: Recover moves the origin away from here
            m.misses.append(obs.x[:2].copy())
            m.missed = True
            return self.fail(obs, f"slid past the port (depth {obs.depth * 1e3:.1f} mm)")
        if s in (ENTERED, JAMMED, BOTTOMED):
            m.entry_xy, m.search_clock = obs.x[:2].copy(), self.clock
            return self.done(obs, f"entered at depth {obs.depth * 1e3:.2f} mm")
        # a dip (``dip``, or half of found_travel) pauses the pattern: the tip's lead-in is in
        # the hole, and a local circle of the pitch's radius centres it; the pattern clock stops
        dip = obs.depth >= min(0.5 * self.p.found_travel, k.dip)
        if not dip:
            self.t_dip = None
        elif self.t_dip is None:
            self.t_dip, self.x_dip = obs.t, obs.x[:2].copy()
        dip = dip and obs.t - self.t_dip < k.dip_time  # an edge that does not let go: move on
        dt_ctl = obs.t - self.t_last
        self.t_last = obs.t
        if not dip:
            self.clock += dt_ctl
        i = int(self.clock / self.cfg.dt)
        while i < len(self.path) and self.skip[i]:  # jump over the missed spots
            i += 1
            self.clock = i * self.cfg.dt
        m.search_clock = self.clock
        if i >= len(self.path) or obs.t - self.t0 > self.timeout:
            m.search_clock = math.inf
            return self.fail(obs, "search pattern exhausted")
        x_d = self.x0.copy()
        kr = k.kp_pos if k.search_compliant_rot == 0 or self.cfg.strategy == "tilt" else k.kp_weak
        kp_x = np.r_[k.kp_pos, k.kp_pos, 0, kr, kr, k.kp_pos]
        if dip:  # the tip's lead-in is in the hole: a local growing Lissajous circle (eq. 5.15)
            t = obs.t - self.t_dip
            eta = self.cfg.pitch / k.dip_time
            w = 2 * math.pi * k.dip_turns / k.dip_time
            xy = srch.lissajous(
                np.r_[t], np.r_[eta, eta], 1.0, np.r_[w, w], np.r_[0.5 * math.pi, 0]
            )
            x_d[:2] = self.x_dip + xy[0]
        elif self.cfg.strategy == "tilt":
            x_d[3:] += self.path[i]
        else:
            x_d[:2] += self.path[i, :2]
        lam_d = np.r_[0, 0, -self.p.meet_force, 0, 0, 0]
        kf_r = 0.0 if kr == k.kp_pos else k.kf_rot  # compliant roll/pitch: the face aligns
        kp_f = np.r_[2 * k.kf_lin, 2 * k.kf_lin, k.kf_lin, kf_r, kf_r, 0]  # parallel: x, y
        if dip and k.dip_yaw:  # the lead-in's edges bear on the walls: yaw yields, aligns
            kp_x[5], kp_f[5] = k.kp_weak, k.kf_rot
        return Command(x_d, _Z, lam_d, kp_x, kp_f), RUNNING


def _skipped(path, x0, misses, radius, strategy) -> np.ndarray:
    """(n,) bool: pattern points within ``radius`` m of a recorded miss (xy, hole frame)."""
    if not misses or strategy == "tilt":
        return np.zeros(len(path), bool)
    xy = x0[:2] + path[:, :2]
    d = np.linalg.norm(xy[:, None, :] - np.asarray(misses)[None], axis=-1)
    return d.min(axis=1) < radius


class Recover(Phase):
    """Start of every Search attempt. First attempt: SUCCESS at once. After a failed attempt
    (a miss, a jam that Deconflict could not clear, or a search failure): lift along +z until
    the tip is ``recover_lift`` above the mouth (compliant x, y, so a plug beside a wall slides
    up along it; the orientation back to the meet's), then move in x, y to the search pattern
    point where the search resumes (past the skipped spots) and set ``memory.resume``; after
    the edge search (no pattern yet, or ``memory.port_xy`` set) back over the meet point,
    the port located afresh. FAILURE if the pattern is
    exhausted."""

    NAME = "Recover"

    def start(self, obs):
        super().start(obs)
        m = self.mem
        m.attempts += 1
        self.first = m.attempts == 1
        self.rot0 = (m.x_meet if m.x_meet is not None else self.x0)[3:].copy()  # meet's
        if self.first:
            return
        self.stage, self.target = "lift", None
        if m.port_xy is not None or m.search_x0 is None or m.search_path is None:
            # the edge search: locate afresh, from its last estimate (else the meet point)
            xy = m.port_xy if m.port_xy is not None else np.full(2, np.nan)
            base = (m.x_meet if m.x_meet is not None else obs.x)[:2]
            self.target = np.where(np.isfinite(xy), xy, base).astype(float)
            m.port_xy, m.resume = None, False
            self.edge = True
            return
        self.edge = False
        if m.missed and m.misses and math.isfinite(m.search_clock):  # re-centre away from it
            o, q = m.search_x0[:2], m.misses[-1]
            rho = float(np.linalg.norm(q - o))
            u = (q - o) / rho if rho > 1e-9 else np.zeros(2)
            m.search_x0 = m.search_x0.copy()
            m.search_x0[:2] = o - max(self.k.miss_shift * rho, self.k.miss_skip) * u
            m.search_clock = 0.0
        if math.isfinite(m.search_clock):
            i = int(m.search_clock / m.search_dt)
            skip = _skipped(m.search_path, m.search_x0, m.misses, self.k.miss_skip, "spiral")
            while i < len(m.search_path) and skip[i]:
                i += 1
            m.search_clock = i * m.search_dt
            if i < len(m.search_path):
                self.target = m.search_x0[:2] + m.search_path[i, :2]

    def step(self, obs):
        m, k = self.mem, self.k
        if self.first:
            return self.done(obs, "first attempt")
        if self.target is None:
            return self.fail(obs, "search pattern exhausted")
        if obs.t - self.t0 > (self.p.embed_depth + 0.02) / k.recover_speed + 3.0:
            return self.fail(obs, "recover timeout")
        if self.stage == "lift":
            if obs.depth <= -k.recover_lift:
                self.stage, self.t_move, self.x_up = "move", obs.t, obs.x.copy()
            else:
                return lift(obs, self.x0[2], self.t0, self.rot0, k), RUNNING
        x_d = self.x_up.copy()
        x_d[:2], x_d[3:] = self.target, self.rot0
        if np.linalg.norm(obs.x[:2] - self.target) < 2e-4:
            m.resume, m.missed = not self.edge, False
            return self.done(obs, f"re-centred after {len(m.misses)} miss(es)")
        return Command(x_d, _Z, _Z, np.full(6, k.kp_pos), _Z), RUNNING


class Embed(Phase):
    """Force ramp along -z (compliant x, y and rotations; roll and pitch within
    ``embed_tilt`` of the start, held stiffly at that bound beyond: on the lead-in alone a
    compliant plug can pivot on an edge and tip over) until depth >= d_kappa - tol and the
    pressing force >= f_embed; FAILURE (``reason`` starts with "jammed") on a jam; on MISSED
    the entry point is recorded as a miss (``memory.misses``)."""

    NAME = "Embed"

    def __init__(self, p, mem, rate: float | None = None, timeout: float | None = None):
        super().__init__(p, mem)
        self.rate = self.k.embed_rate * p.embed_force if rate is None else rate  # N/s
        self.timeout = self.k.embed_timeout if timeout is None else timeout

    def start(self, obs):
        super().start(obs)
        self.t_jam, self.best, self.t_best = None, obs.depth, obs.t
        self.t_wig, self.yaw0 = None, float(self.x0[5])
        self.probe = None  # (t_start, direction index, x at the bottom)

    def _miss(self, obs, why):
        if not self.mem.missed:
            self.mem.missed = True
            if self.mem.entry_xy is not None:
                self.mem.misses.append(self.mem.entry_xy.copy())
        return self.fail(obs, why)

    def _probe(self, obs):
        """Lateral probe at the bottom (ENTERED constrains x, y: e_kappa = 110110): press
        ``probe_force`` along +-x, +-y for ``probe_time`` s each under force control; a tip that
        moves more than ``probe_travel`` is beside the port, not in it (MISSED)."""
        k = self.k
        t0, j, xb = self.probe
        moved = float(np.linalg.norm(obs.x[:2] - xb[:2]))
        if moved > k.probe_travel:
            self.mem.state = MISSED
            return self._miss(obs, f"lateral probe moved {moved * 1e3:.1f} mm at the bottom: "
                              "beside the port")  # fmt: skip
        if obs.t - t0 >= k.probe_time:
            j, t0 = j + 1, obs.t
            if j == 4:
                self.mem.state = BOTTOMED
                return self.done(obs, f"bottomed at {obs.depth * 1e3:.2f} mm, probe held")
            self.probe = (t0, j, xb)
        u = ((1, 0), (-1, 0), (0, 1), (0, -1))[j]
        lam_d = np.r_[k.probe_force * u[0], k.probe_force * u[1], -self.p.meet_force, 0, 0, 0]
        w = k.kp_weak
        kp_x = np.r_[0, 0, 0, w, w, w]
        kp_f = np.r_[2 * k.kf_lin, 2 * k.kf_lin, k.kf_lin, k.kf_rot, k.kf_rot, k.kf_rot]
        return Command(xb, _Z, lam_d, kp_x, kp_f), RUNNING

    def step(self, obs):
        p, k = self.p, self.k
        if self.mem.missed:  # a retry after a miss: the outer retry recovers
            return self.fail(obs, "missed the port: recover first")
        if self.probe is not None:
            return self._probe(obs)
        s = self.state(obs)
        if s == BOTTOMED:
            if k.probe_time <= 0 or k.probe_force <= 0:
                return self.done(obs, f"bottomed at {obs.depth * 1e3:.2f} mm")
            self.probe = (obs.t, 0, obs.x.copy())
            return self._probe(obs)
        if s == MISSED:
            return self._miss(obs, f"slid past the port (depth {obs.depth * 1e3:.1f} mm)")
        if s == JAMMED:
            self.t_jam = obs.t if self.t_jam is None else self.t_jam
            if obs.t - self.t_jam >= k.jam_time:
                return self.fail(obs, f"jammed at depth {obs.depth * 1e3:.2f} mm")
        else:
            self.t_jam = None
        if obs.depth > self.best + 1e-4:
            self.best, self.t_best = obs.depth, obs.t
        if obs.t - self.t_best > k.stall_time:
            return self.fail(obs, f"jammed: no progress at depth {obs.depth * 1e3:.2f} mm")
        if obs.t - self.t0 > self.timeout:
            return self.fail(obs, f"embed timeout at depth {obs.depth * 1e3:.2f} mm")
        f = min(p.meet_force + self.rate * (obs.t - self.t0), 1.2 * p.jam_force)
        lam_d = np.r_[0, 0, -f, 0, 0, 0]
        w = k.kp_weak
        kp_x = np.r_[w, w, 0, w, w, w]  # weak pose hold (no drift), force dominates
        kp_f = np.r_[k.kf_lin, k.kf_lin, k.kf_lin, k.kf_rot, k.kf_rot, k.kf_rot]
        x_d = self.x0
        if k.embed_wiggle > 0 and obs.t - self.t_best > k.wiggle_after:
            # no progress: the yaw wiggle (a plug wider than 2 c / yaw fits only near the
            # port's yaw; the wiggle sweeps through it while the force ramp presses)
            if self.t_wig is None:
                self.t_wig = obs.t
                self.mem.log.append((obs.t, self.NAME, f"yaw wiggle at {obs.depth * 1e3:.2f} mm"))
            x_d = self.x0.copy()
            ph = 2 * math.pi * k.wiggle_freq * (obs.t - self.t_wig)
            x_d[5] = self.yaw0 + k.embed_wiggle * math.sin(ph)
            v_ff = np.r_[0, 0, 0, 0, 0, k.embed_wiggle * 2 * math.pi * k.wiggle_freq * math.cos(ph)]
            kp_x[5], kp_f[5] = k.kp_pos, 0.0
        else:
            if self.t_wig is not None:  # progress again: keep the yaw the wiggle found
                self.t_wig, self.yaw0 = None, float(obs.x[5])
                self.x0 = self.x0.copy()
                self.x0[5] = self.yaw0
                x_d = self.x0
            v_ff = _Z
        dev = obs.x[3:5] - self.x0[3:5]
        over = np.abs(dev) > k.embed_tilt
        if over.any():  # roll/pitch compliance saturates: held stiffly at the bound
            x_d = x_d.copy()
            x_d[3:5] = self.x0[3:5] + np.clip(dev, -k.embed_tilt, k.embed_tilt)
            kp_x[3:5] = np.where(over, k.kp_pos, kp_x[3:5])
            kp_f[3:5] = np.where(over, 0.0, kp_f[3:5])
        return Command(x_d, v_ff, lam_d, kp_x, kp_f), RUNNING


class Deconflict(Phase):
    """Commands the opposite of the experienced wrench (zero wrench set point on every axis)
    while holding the pose weakly, until the wrench is zeroed (thesis §5.5). After a miss
    there is nothing to deconflict: FAILURE at once (the outer retry recovers)."""

    NAME = "Deconflict"

    def __init__(self, p, mem, f_zero: float | None = None, timeout: float | None = None):
        super().__init__(p, mem)
        self.f_zero = self.k.deconflict_force if f_zero is None else f_zero
        self.timeout = self.k.deconflict_timeout if timeout is None else timeout

    def start(self, obs):
        super().start(obs)
        if not self.mem.missed:
            self.mem.jams += 1
        self.t_ok = None

    def step(self, obs):
        k = self.k
        if self.mem.missed:
            return self.fail(obs, "missed the port: nothing to deconflict")
        if np.linalg.norm(obs.lam[:3]) < self.f_zero:
            self.t_ok = obs.t if self.t_ok is None else self.t_ok
            if obs.t - self.t_ok >= 0.1:
                return self.done(obs, "wrench zeroed")
        else:
            self.t_ok = None
        if obs.t - self.t0 > self.timeout:
            return self.fail(obs, "wrench not zeroed")
        kp_f = np.r_[k.kf_lin, k.kf_lin, k.kf_lin, k.kf_rot, k.kf_rot, k.kf_rot]
        return Command(self.x0, _Z, _Z, np.full(6, k.kp_weak), kp_f), RUNNING


class _Turn(Phase):
    """Yaw turn by ``angle`` rad at ``turn_speed`` rad/s pressing ``press`` N (compliant x, y,
    roll, pitch); FAILURE when the yaw lags the reference by more than ``turn_block`` rad."""

    def __init__(self, p, mem, angle: float, press: float):
        super().__init__(p, mem)
        self.angle, self.press, self.w = angle, press, self.k.turn_speed

    def step(self, obs):
        k = self.k
        T = abs(self.angle) / self.w
        t = obs.t - self.t0
        yaw_d = self.x0[5] + self.angle * min(t / T, 1.0)
        lag = yaw_d - obs.x[5]
        if abs(lag) > k.turn_block:
            return self.fail(obs, f"turn blocked ({math.degrees(lag):.0f} deg behind)")
        if t >= T and abs(lag) < math.radians(2.0):
            return self.done(obs, f"turned {math.degrees(self.angle):.0f} deg")
        if t > T + 2.0:
            return self.fail(obs, "turn did not settle")
        x_d = self.x0.copy()
        x_d[5] = yaw_d
        v_ff = np.r_[0, 0, 0, 0, 0, math.copysign(self.w, self.angle) if t < T else 0.0]
        lam_d = np.r_[0, 0, -self.press, 0, 0, 0]
        w = k.kp_weak
        kp_x = np.r_[w, w, 0, w, w, k.kp_pos]
        kp_f = np.r_[k.kf_lin, k.kf_lin, k.kf_lin, k.kf_rot, k.kf_rot, 0]
        return Command(x_d, v_ff, lam_d, kp_x, kp_f, self.mem.pressing), RUNNING


class _Press(Phase):
    """Press along -z to ``force`` N for ``duration`` s, then SUCCESS."""

    def __init__(self, p, mem, force: float, duration: float = 0.3):
        super().__init__(p, mem)
        self.force, self.duration = force, duration

    def step(self, obs):
        k = self.k
        if obs.t - self.t0 >= self.duration:
            return self.done(obs, f"pressed {self.force:.0f} N")
        kp_f = np.r_[k.kf_lin, k.kf_lin, k.kf_lin, k.kf_rot, k.kf_rot, k.kf_rot]
        lam_d = np.r_[0, 0, -self.force, 0, 0, 0]
        w = k.kp_weak
        return Command(self.x0, _Z, lam_d, np.r_[w, w, 0, w, w, w], kp_f), RUNNING


class _Pass(Phase):
    def step(self, obs):
        return self.done(obs, "pass-through")


class Lock(Phase):
    """Lock by the connector's lock type (thesis §5.5): screw = multi-turn, twist = alpha <
    pi (BNC), push = press, tabbed = snapped during embed (pass), null = pass-through."""

    NAME = "Lock"

    def __init__(self, p, mem):
        super().__init__(p, mem)
        L, k = p.lock, self.k
        if L in (LockType.SCREW, LockType.TWIST):
            self.impl = _Turn(p, mem, p.twist_angle, k.lock_press * p.embed_force)
        elif L == LockType.PUSH:
            self.impl = _Press(p, mem, k.push_press * p.embed_force)
        else:
            self.impl = _Pass(p, mem)
        self.impl.NAME = self.NAME

    def start(self, obs):
        self.impl.start(obs)

    def step(self, obs):
        out = self.impl.step(obs)
        self.reason = self.impl.reason
        return out


class Unlock(Lock):
    """Unlock by lock type: screw/twist turn back, tabbed = finger presses the tab keypoint
    (kept pressed through the extraction), push = press again, null = pass-through."""

    NAME = "Unlock"

    def __init__(self, p, mem, tab_force: float | None = None):
        Phase.__init__(self, p, mem)
        L, k = p.lock, self.k
        self.tab_force = k.tab_force if tab_force is None else tab_force
        if L in (LockType.SCREW, LockType.TWIST):
            self.impl = _Turn(p, mem, -p.twist_angle, k.unlock_press * p.embed_force)
        elif L == LockType.PUSH:
            self.impl = _Press(p, mem, k.push_press * p.embed_force)
        elif L == LockType.TABBED:
            self.impl = _Press(p, mem, 0.0, 0.3)
        else:
            self.impl = _Pass(p, mem)
        self.impl.NAME = self.NAME

    def start(self, obs):
        if self.p.lock == LockType.TABBED:
            self.mem.pressing = self.tab_force
        super().start(obs)

    def step(self, obs):
        cmd, st = super().step(obs)
        return cmd._replace(press=self.mem.pressing), st


class PullTest(Phase):
    """Pulls ``pull_force`` N along +z for ``pull_duration`` s: SUCCESS (contact state LOCKED)
    if the plug travels out less than ``ConnectorParams.pull_travel`` (from the lock geometry:
    BNC bayonet band width, i.e. axial play plus lug diameter); FAILURE if it pulls out.
    Null locks pass."""

    NAME = "PullTest"

    def __init__(self, p, mem, f_pull=None, duration=None, max_travel=None):
        super().__init__(p, mem)
        self.f_pull = self.k.pull_force if f_pull is None else f_pull
        self.duration = self.k.pull_duration if duration is None else duration
        self.max_travel = p.pull_travel if max_travel is None else max_travel

    def step(self, obs):
        k = self.k
        if self.p.lock == LockType.NULL:
            return self.done(obs, "no lock to test")
        out = obs.x[2] - self.x0[2]
        if out > self.max_travel:
            self.mem.locked = False
            return self.fail(obs, f"pulled out {out * 1e3:.1f} mm (limit "
                             f"{self.max_travel * 1e3:.1f} mm) at {self.f_pull:.0f} N")  # fmt: skip
        if obs.t - self.t0 >= self.duration:
            self.mem.locked, self.mem.state = True, LOCKED
            return self.done(obs, f"held {self.f_pull:.0f} N, travel {out * 1e3:.2f} mm")
        lam_d = np.r_[0, 0, self.f_pull, 0, 0, 0]
        kp_x = np.r_[k.kp_pos, k.kp_pos, 0, k.kp_pos, k.kp_pos, k.kp_pos]
        kp_f = np.r_[0, 0, k.kf_lin, 0, 0, 0]
        return Command(self.x0, _Z, lam_d, kp_x, kp_f, self.mem.pressing), RUNNING


class Extract(Phase):
    """Moves out along +z at ``extract_speed`` (compliant x, y and rotations) until the tip is
    3 mm out of the mouth; FAILURE when the pulling force passes ``extract_force`` f_embed
    (still locked)."""

    NAME = "Extract"

    def __init__(self, p, mem, v: float | None = None, force_limit: float | None = None):
        super().__init__(p, mem)
        self.v = self.k.extract_speed if v is None else v
        self.force_limit = (
            self.k.extract_force * p.embed_force if force_limit is None else force_limit
        )

    def step(self, obs):
        k = self.k
        if obs.lam[2] > self.force_limit:
            return self.fail(obs, f"pull force {obs.lam[2]:.1f} N > {self.force_limit:.1f} N: "
                             "still locked")  # fmt: skip
        if obs.depth < -0.003:
            self.mem.pressing = 0.0
            self.mem.locked = False
            return self.done(obs, "out")
        if obs.t - self.t0 > (self.p.embed_depth + 0.01) / self.v + 2.0:
            return self.fail(obs, "extraction timeout")
        x_d = self.x0 + np.r_[0, 0, self.v * (obs.t - self.t0), 0, 0, 0]
        w = k.kp_weak
        kp_x = np.r_[w, w, k.kp_pos, w, w, w]
        kp_f = np.r_[k.kf_lin, k.kf_lin, 0, k.kf_rot, k.kf_rot, k.kf_rot]
        v_ff = np.r_[0, 0, self.v, 0, 0, 0]
        return Command(x_d, v_ff, _Z, kp_x, kp_f, self.mem.pressing), RUNNING


PHASES = {
    c.NAME: c for c in (Meet, Recover, Search, Embed, Deconflict, Lock, PullTest, Unlock, Extract)
}
