"""Insertion phases as small host policies (thesis §5.5, Fig. 5.4-5.5, eq. 5.11-5.15).

A phase maps observations to a ``Command`` for the parallel force/position controller
(eq. 5.6-5.9) and a status, and reads/writes the shared ``InsertionMemory`` (meet pose,
contact state, lock, reasons). The behavior-tree leaves of ``insertion_tree`` wrap them.

| phase | command | SUCCESS | FAILURE |
| --- | --- | --- | --- |
| ``Meet`` | linear move along v_dir = -z at ``v`` | eq. 5.11: v_dir . f >= f_meet | past the port / timeout |
| ``Search`` | press f_meet in z; x, y (or tilt) follow the pattern | depth >= found_travel | pattern done / MISSED |
| ``Embed`` | force ramp in z, compliant x y and rotations | depth >= d_k - tol and press >= f_embed | JAMMED 0.1 s, stall, MISSED |
| ``Deconflict`` | zero wrench on every axis, hold the pose | wrench zeroed for 0.1 s | timeout |
| ``Lock`` | by lock type: screw/twist turn, push press, tab/null pass | turned / pressed | turn blocked |
| ``PullTest`` | pull ``f_pull`` along +z | held (travel < 1 mm) | pulled out |
| ``Unlock`` | twist/screw back, tab press (kept on), push press | done | turn blocked |
| ``Extract`` | move out along +z, compliant lateral | tip 3 mm out of the mouth | force limit (still locked) |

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
    "Search",
    "SearchConfig",
    "Unlock",
    "hold",
]

KP_POS = 15.0  # 1/s, position gain of eq. 5.6
KF_LIN = 0.002  # m/(N s), force gain of eq. 5.8 (linear axes)
KF_ROT = 2.0  # rad/(N m s), torque gain of eq. 5.8
DIP = 1.5e-4  # m, travel past the mouth that pauses the search pattern
DIP_TIME = 0.6  # s, longest pause per dip
DIP_TURNS = 2.0  # turns of the local search circle during a dip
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
    """

    x_meet: np.ndarray | None = None
    depth_meet: float = 0.0
    state: int = 0
    locked: bool = False
    pressing: float = 0.0
    jams: int = 0
    log: list = dataclasses.field(default_factory=list)


def hold(x, press: float = 0.0) -> Command:
    """Position hold of pose ``x`` (6,) on every axis."""
    return Command(np.asarray(x, float).copy(), _Z, _Z, np.full(6, KP_POS), _Z, press)


class Phase:
    """A phase policy: ``start(obs)`` then ``step(obs) -> (Command, status)``; ``reason``
    names a failure."""

    NAME = ""

    def __init__(self, p: ConnectorParams, mem: InsertionMemory):
        self.p, self.mem, self.reason = p, mem, ""

    def start(self, obs: Obs) -> None:
        self.t0, self.x0 = obs.t, np.asarray(obs.x, float).copy()

    def step(self, obs: Obs) -> tuple[Command, int]:
        raise NotImplementedError

    def fail(self, obs: Obs, reason: str):
        self.reason = reason
        self.mem.log.append((obs.t, self.NAME, f"FAILURE: {reason}"))
        return hold(obs.x, self.mem.pressing), FAILURE

    def done(self, obs: Obs, what: str = ""):
        self.mem.log.append((obs.t, self.NAME, f"SUCCESS {what}".strip()))
        return hold(obs.x, self.mem.pressing), SUCCESS

    def state(self, obs: Obs) -> int:
        s = int(classify(self.p, obs.lam, obs.depth))
        self.mem.state = s
        return s


class Meet(Phase):
    """Linear move along v_dir = -z until eq. 5.11 trips: v_dir . (R_ee f) >= f_meet, with f
    the force the plug applies on the environment (the sensor reads -f), i.e. press >= f_meet.
    """

    NAME = "Meet"

    def __init__(self, p, mem, v: float = 0.01, timeout: float = 10.0):
        super().__init__(p, mem)
        self.v, self.timeout = v, timeout

    def step(self, obs):
        v_dir = np.r_[0.0, 0.0, -1.0]
        if v_dir @ obs.lam[:3] >= self.p.meet_force:  # (5.11)
            self.mem.x_meet, self.mem.depth_meet = obs.x.copy(), obs.depth
            self.state(obs)
            return self.done(obs, f"at depth {obs.depth * 1e3:.2f} mm")
        if obs.depth > self.p.embed_depth + self.p.miss_margin + 0.005:
            return self.fail(obs, "no surface met")
        if obs.t - self.t0 > self.timeout:
            return self.fail(obs, f"no contact in {self.timeout} s")
        x_d = self.x0 + np.r_[self.v * (obs.t - self.t0) * v_dir, 0, 0, 0]
        return Command(x_d, np.r_[self.v * v_dir, 0, 0, 0], _Z, np.full(6, KP_POS), _Z), RUNNING


@dataclasses.dataclass(frozen=True)
class SearchConfig:
    """Search policy settings.

    strategy: ``"spiral"`` (eq. 5.12-5.14), ``"lissajous"`` (eq. 5.15) or ``"tilt"``.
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
        if self.strategy not in ("spiral", "lissajous", "tilt"):
            raise ValueError(f"SearchConfig.strategy={self.strategy!r}; expected 'spiral', "
                             "'lissajous' or 'tilt'")  # fmt: skip


class Search(Phase):
    """Blind search around the meet point pressing f_meet along -z, until the tip drops past
    the mouth by ``found_travel`` (contact state ENTERED or deeper)."""

    NAME = "Search"

    def __init__(self, p, mem, cfg: SearchConfig | None = None, timeout: float = 30.0):
        super().__init__(p, mem)
        self.cfg = SearchConfig() if cfg is None else cfg
        self.timeout = timeout

    def start(self, obs):
        super().start(obs)
        c, R = self.cfg, self.p.search_radius
        self.clock, self.t_last, self.t_dip = 0.0, obs.t, None
        if c.strategy == "spiral":
            db, dr = srch.archimedes_steps(c.pitch, c.speed * c.dt, R)
            self.path = np.vstack([np.zeros(3), srch.spiral(db, dr, beta0=-math.pi / 4)])
        elif c.strategy == "lissajous":  # amplitude grows to R over the search time
            n = int(self.timeout / c.dt)
            t = np.arange(n) * c.dt
            T = R / c.speed * 4.0
            eta = np.r_[R, R] / T**c.lissajous_sigma
            xy = srch.lissajous(
                t, eta, c.lissajous_sigma, np.r_[c.lissajous_omega], np.r_[0, 0.5 * math.pi]
            )
            self.path = np.c_[xy, np.zeros(n)]
        else:
            n = int(self.timeout / c.dt)
            self.path = srch.tilt(np.arange(n) * c.dt, c.tilt_angle, c.tilt_omega)

    def step(self, obs):
        s = self.state(obs)
        if s == MISSED:
            return self.fail(obs, f"slid past the port (depth {obs.depth * 1e3:.1f} mm)")
        if s in (ENTERED, JAMMED, BOTTOMED):
            return self.done(obs, f"entered at depth {obs.depth * 1e3:.2f} mm")
        # a dip (DIP, or half of found_travel) pauses the pattern: the tip's lead-in is in the
        # hole, and a local circle of the pitch's radius centres it; the pattern clock stops
        dip = obs.depth >= min(0.5 * self.p.found_travel, DIP)
        if not dip:
            self.t_dip = None
        elif self.t_dip is None:
            self.t_dip, self.x_dip = obs.t, obs.x[:2].copy()
        dip = dip and obs.t - self.t_dip < DIP_TIME  # an edge that does not let go: move on
        dt_ctl = obs.t - self.t_last
        self.t_last = obs.t
        if not dip:
            self.clock += dt_ctl
        i = int(self.clock / self.cfg.dt)
        if i >= len(self.path) or obs.t - self.t0 > self.timeout:
            return self.fail(obs, "search pattern exhausted")
        x_d = self.x0.copy()
        kp_x = np.r_[KP_POS, KP_POS, 0, KP_POS, KP_POS, KP_POS]
        if dip:  # the tip's lead-in is in the hole: a local growing Lissajous circle (eq. 5.15)
            t = obs.t - self.t_dip
            eta = self.cfg.pitch / DIP_TIME
            w = 2 * math.pi * DIP_TURNS / DIP_TIME
            xy = srch.lissajous(
                np.r_[t], np.r_[eta, eta], 1.0, np.r_[w, w], np.r_[0.5 * math.pi, 0]
            )
            x_d[:2] = self.x_dip + xy[0]
        elif self.cfg.strategy == "tilt":
            x_d[3:] += self.path[i]
        else:
            x_d[:2] += self.path[i, :2]
        lam_d = np.r_[0, 0, -self.p.meet_force, 0, 0, 0]
        kp_f = np.r_[2 * KF_LIN, 2 * KF_LIN, KF_LIN, 0, 0, 0]  # parallel: compliant x, y
        return Command(x_d, _Z, lam_d, kp_x, kp_f), RUNNING


class Embed(Phase):
    """Force ramp along -z (compliant x, y and rotations) until depth >= d_kappa - tol and the
    pressing force >= f_embed; FAILURE (``reason`` starts with "jammed") on a jam."""

    NAME = "Embed"

    def __init__(self, p, mem, rate: float | None = None, timeout: float = 6.0):
        super().__init__(p, mem)
        self.rate = 2.0 * p.embed_force if rate is None else rate  # N/s
        self.timeout = timeout

    def start(self, obs):
        super().start(obs)
        self.t_jam, self.best, self.t_best = None, obs.depth, obs.t

    def step(self, obs):
        p, s = self.p, self.state(obs)
        if s == BOTTOMED:
            return self.done(obs, f"bottomed at {obs.depth * 1e3:.2f} mm")
        if s == MISSED:
            return self.fail(obs, f"slid past the port (depth {obs.depth * 1e3:.1f} mm)")
        if s == JAMMED:
            self.t_jam = obs.t if self.t_jam is None else self.t_jam
            if obs.t - self.t_jam >= 0.1:
                return self.fail(obs, f"jammed at depth {obs.depth * 1e3:.2f} mm")
        else:
            self.t_jam = None
        if obs.depth > self.best + 1e-4:
            self.best, self.t_best = obs.depth, obs.t
        if obs.t - self.t_best > 1.5:
            return self.fail(obs, f"jammed: no progress at depth {obs.depth * 1e3:.2f} mm")
        if obs.t - self.t0 > self.timeout:
            return self.fail(obs, f"embed timeout at depth {obs.depth * 1e3:.2f} mm")
        f = min(p.meet_force + self.rate * (obs.t - self.t0), 1.2 * p.jam_force)
        lam_d = np.r_[0, 0, -f, 0, 0, 0]
        kp_x = np.r_[0.3, 0.3, 0, 0.3, 0.3, 0.3]  # weak pose hold (no drift), force dominates
        kp_f = np.r_[KF_LIN, KF_LIN, KF_LIN, KF_ROT, KF_ROT, KF_ROT]
        return Command(self.x0, _Z, lam_d, kp_x, kp_f), RUNNING


class Deconflict(Phase):
    """Commands the opposite of the experienced wrench (zero wrench set point on every axis)
    while holding the pose weakly, until the wrench is zeroed (thesis §5.5)."""

    NAME = "Deconflict"

    def __init__(self, p, mem, f_zero: float = 1.0, timeout: float = 2.0):
        super().__init__(p, mem)
        self.f_zero, self.timeout = f_zero, timeout

    def start(self, obs):
        super().start(obs)
        self.mem.jams += 1
        self.t_ok = None

    def step(self, obs):
        if np.linalg.norm(obs.lam[:3]) < self.f_zero:
            self.t_ok = obs.t if self.t_ok is None else self.t_ok
            if obs.t - self.t_ok >= 0.1:
                return self.done(obs, "wrench zeroed")
        else:
            self.t_ok = None
        if obs.t - self.t0 > self.timeout:
            return self.fail(obs, "wrench not zeroed")
        kp_f = np.r_[KF_LIN, KF_LIN, KF_LIN, KF_ROT, KF_ROT, KF_ROT]
        return Command(self.x0, _Z, _Z, np.full(6, 0.3), kp_f), RUNNING


class _Turn(Phase):
    """Yaw turn by ``angle`` rad at ``w`` rad/s pressing ``press`` N (compliant x, y, roll,
    pitch); FAILURE when the yaw lags the reference by more than 0.3 rad (blocked)."""

    def __init__(self, p, mem, angle: float, press: float, w: float = 1.5):
        super().__init__(p, mem)
        self.angle, self.press, self.w = angle, press, w

    def step(self, obs):
        T = abs(self.angle) / self.w
        t = obs.t - self.t0
        yaw_d = self.x0[5] + self.angle * min(t / T, 1.0)
        lag = yaw_d - obs.x[5]
        if abs(lag) > 0.3:
            return self.fail(obs, f"turn blocked ({math.degrees(lag):.0f} deg behind)")
        if t >= T and abs(lag) < math.radians(2.0):
            return self.done(obs, f"turned {math.degrees(self.angle):.0f} deg")
        if t > T + 2.0:
            return self.fail(obs, "turn did not settle")
        x_d = self.x0.copy()
        x_d[5] = yaw_d
        v_ff = np.r_[0, 0, 0, 0, 0, math.copysign(self.w, self.angle) if t < T else 0.0]
        lam_d = np.r_[0, 0, -self.press, 0, 0, 0]
        kp_x = np.r_[0.3, 0.3, 0, 0.3, 0.3, KP_POS]
        kp_f = np.r_[KF_LIN, KF_LIN, KF_LIN, KF_ROT, KF_ROT, 0]
        return Command(x_d, v_ff, lam_d, kp_x, kp_f, self.mem.pressing), RUNNING


class _Press(Phase):
    """Press along -z to ``force`` N for ``duration`` s, then SUCCESS."""

    def __init__(self, p, mem, force: float, duration: float = 0.3):
        super().__init__(p, mem)
        self.force, self.duration = force, duration

    def step(self, obs):
        if obs.t - self.t0 >= self.duration:
            return self.done(obs, f"pressed {self.force:.0f} N")
        kp_f = np.r_[KF_LIN, KF_LIN, KF_LIN, KF_ROT, KF_ROT, KF_ROT]
        lam_d = np.r_[0, 0, -self.force, 0, 0, 0]
        return Command(self.x0, _Z, lam_d, np.r_[0.3, 0.3, 0, 0.3, 0.3, 0.3], kp_f), RUNNING


class _Pass(Phase):
    def step(self, obs):
        return self.done(obs, "pass-through")


class Lock(Phase):
    """Lock by the connector's lock type (thesis §5.5): screw = multi-turn, twist = alpha <
    pi (BNC), push = press, tabbed = snapped during embed (pass), null = pass-through."""

    NAME = "Lock"

    def __init__(self, p, mem):
        super().__init__(p, mem)
        L = p.lock
        if L in (LockType.SCREW, LockType.TWIST):
            self.impl = _Turn(p, mem, p.twist_angle, 0.5 * p.embed_force)
        elif L == LockType.PUSH:
            self.impl = _Press(p, mem, 1.5 * p.embed_force)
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

    def __init__(self, p, mem, tab_force: float = 3.0):
        Phase.__init__(self, p, mem)
        L, self.tab_force = p.lock, tab_force
        if L in (LockType.SCREW, LockType.TWIST):
            self.impl = _Turn(p, mem, -p.twist_angle, 0.3 * p.embed_force)
        elif L == LockType.PUSH:
            self.impl = _Press(p, mem, 1.5 * p.embed_force)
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
    """Pulls ``f_pull`` N along +z for ``duration`` s: SUCCESS (contact state LOCKED) if the
    plug travels out less than ``max_travel``; FAILURE if it pulls out. Null locks pass."""

    NAME = "PullTest"

    def __init__(self, p, mem, f_pull: float = 10.0, duration: float = 0.5, max_travel=1e-3):
        super().__init__(p, mem)
        self.f_pull, self.duration, self.max_travel = f_pull, duration, max_travel

    def step(self, obs):
        if self.p.lock == LockType.NULL:
            return self.done(obs, "no lock to test")
        out = self.x0[2] - obs.x[2]
        if -out > self.max_travel:
            self.mem.locked = False
            return self.fail(obs, f"pulled out {-out * 1e3:.1f} mm at {self.f_pull:.0f} N")
        if obs.t - self.t0 >= self.duration:
            self.mem.locked, self.mem.state = True, LOCKED
            return self.done(obs, f"held {self.f_pull:.0f} N")
        lam_d = np.r_[0, 0, self.f_pull, 0, 0, 0]
        kp_x = np.r_[KP_POS, KP_POS, 0, KP_POS, KP_POS, KP_POS]
        kp_f = np.r_[0, 0, KF_LIN, 0, 0, 0]
        return Command(self.x0, _Z, lam_d, kp_x, kp_f, self.mem.pressing), RUNNING


class Extract(Phase):
    """Moves out along +z at ``v`` (compliant x, y and rotations) until the tip is 3 mm out of
    the mouth; FAILURE when the pulling force passes ``force_limit`` (still locked)."""

    NAME = "Extract"

    def __init__(self, p, mem, v: float = 0.01, force_limit: float | None = None):
        super().__init__(p, mem)
        self.v = v
        self.force_limit = 3.0 * p.embed_force if force_limit is None else force_limit

    def step(self, obs):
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
        kp_x = np.r_[0.3, 0.3, KP_POS, 0.3, 0.3, 0.3]
        kp_f = np.r_[KF_LIN, KF_LIN, 0, KF_ROT, KF_ROT, KF_ROT]
        v_ff = np.r_[0, 0, self.v, 0, 0, 0]
        return Command(x_d, v_ff, _Z, kp_x, kp_f, self.mem.pressing), RUNNING


PHASES = {c.NAME: c for c in (Meet, Search, Embed, Deconflict, Lock, PullTest, Unlock, Extract)}
