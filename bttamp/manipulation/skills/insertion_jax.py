"""The insertion state machine as a pure JAX tick (thesis §5.5, Fig. 5.4-5.5, eq. 5.6-5.14).

The same trees as the host (``insertion_tree.insert_tree``, ``unplug_tree``: Meet -> Retry(Recover,
Search, Retry(Fallback(Embed, ForceFailure(Deconflict)))) -> Lock -> PullTest, then Unlock ->
Extract) are compiled with ``bt.compile`` (node-table engine) against JAX leaves that transcribe
the host phases of ``insertion_phases`` line by line: the same contact-state classification
(``insertion_contact.classify`` with ``xp=jax.numpy``, thresholds from the same
``ConnectorParams``), the same ``PhaseParams``, the same commands. The compliance controller
(eq. 5.6, 5.8, 5.9: ``pi = K_px (x_d - x) + K_pf (lambda_d - lambda_hat) + v_ff``, clipped, then
``speedj``: q_ref += J^-1 pi dt) and the F/T low-pass filter of ``insertion_control`` are JAX
too, so ``policy(obs, state) -> (ctrl, press, state)`` is one jittable, vmappable function that
drives the C-MuJoCo bench on the host and the MJX bench in a batched ``lax.scan``
(``insertion_jax_plant``).

Blackboard (dict pytree, float32; every leaf has the same five ports, defaults ``{key}``):

| key | shape | what |
| --- | --- | --- |
| ``obs`` | (13,) | x (6) TCP pose m / rotvec rad, lam (6) filtered wrench on the environment N / N m, depth m |
| ``conn`` | (13,) | per-trial ``ConnectorParams`` numbers (``CONN``), lock code, spiral length, mouth height |
| ``mem`` | (``MEM.size``,) | the ``InsertionMemory`` (``MEM``: meet pose, search origin and clock, misses, lock, ...) and the outcome log |
| ``scratch`` | (``SCRATCH``,) | the running leaf's own state (start pose, stage, timers); re-set on its first tick |
| ``cmd`` | (31,) | the ``Command``: x_d, v_ff, lam_d, kp_x, kp_f (6 each), press |

The Search leaf is the spiral of eq. 5.12-5.14 with the dip circle (eq. 5.15), or, for a policy
built with ``SearchConfig("edge")``, on rectangular ports (the per-trial ``has_bounds``) the
contact-state edge search of ``insertion_edge`` (``insertion_jax_edge``: its slides, the edge law,
lift/move/down, the lead-in probes with rest-gated yaw, probe restarts, the yaw sweep, the fine
spiral and the relocating passes); BNC keeps the spiral, as the host leaf. Embed has the host's
yaw wiggle after ``wiggle_after`` s without progress and the ``embed_tilt`` roll/pitch bound;
Recover counts attempts (``attempts``) and after the edge search goes back over the port's last
estimate with the meet's orientation (the host's session-3 fix). Deviations from the host
phases: at most ``MAX_MISSES`` misses are remembered; the edge search's ``resume`` branch (the
fine spiral resumed after Recover, which the host's Recover never requests after an edge
search) is not transcribed; float32 instead of float64, with a ``EPS_T`` margin on every
duration threshold and the trial time taken as k dt (the step count), so both plants see the
same clock. The phase transitions equal the host phases' tick for tick on a scripted contact
world, and the edge search replays the host's commands tick for tick on recorded bench
observations (tests/manipulation/test_insertion_jax.py); on the bench the float32 rounding and
the host's float64 clock (from about half the start times 100 steps of 2 ms sum to less than
0.2 s, and the host's 0.2 s probe takes 21 ticks) shift phase ends by a few ticks, which can
change a chaotic trial's path.

Measured (session 4, CPU here, 2 cores at load 20-31, niced; ``configs/insertion_mjx.yaml``:
``insertion_table``'s 250 Table 5.4 trials of seed 0, strategy edge, 60 s horizon, run
``results/insertion_mjx/s4_edge_seed0``): the jitted policy on the C-MuJoCo bench inserts and
removes 250 of 250 (every phase of every category 100 %, Wilson 95 % [93, 100]); mean cumulative
search D-Sub 5.06 s, IEC 3.59 s, BNC 5.38 s, RJ45 3.13 s, HDMI 2.69 s (thesis 6.2 / 4.1 / 11.0 s;
the host phases on the same trials 5.03 / 3.55 / 5.60 / 3.13 / 2.68 s), and agrees with the host
phases (``insertion_table`` s3_edge40_seed0) on every trial's outcome and final phase (250/250).
Seed 1: 249/250 (RJ45 98 %, one trial caught on a wall where the host's slide lost the top),
agreement 249/250. Session 3, before the edge search was transcribed: D-Sub 67 %, IEC 80 %.
Cost ~3.1 CPU s per trial (a jit of ~15 s per process included).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from bttamp import bt
from bttamp.bt import FAILURE, IDLE, RUNNING, SUCCESS
from bttamp.manipulation.knowledge import LockType
from bttamp.manipulation.skills import insertion_search as srch
from bttamp.manipulation.skills.insertion_contact import (
    BOTTOMED,
    ENTERED,
    JAMMED,
    MISSED,
    ConnectorParams,
    PhaseParams,
    classify,
)
from bttamp.manipulation.skills.insertion_phases import PHASES, SearchConfig
from bttamp.manipulation.skills.insertion_tree import insert_tree, unplug_tree

__all__ = [
    "CONN",
    "LOCK_CODES",
    "MAX_MISSES",
    "MEM",
    "PHASE_NAMES",
    "InsertionPolicy",
    "PlantObs",
    "PolicyState",
    "conn_vector",
    "jax_registry",
    "rotvec",
    "spiral_path",
    "tcp_jacobian",
]

PHASE_NAMES = tuple(PHASES)  # Meet Recover Search Embed Deconflict Lock PullTest Unlock Extract
LOCK_CODES = {LockType.NULL: 0, LockType.PUSH: 1, LockType.TWIST: 2, LockType.SCREW: 3,
              LockType.TABBED: 4}  # fmt: skip
MAX_MISSES = 16
SCRATCH = 64
_F32 = jnp.float32
# s: simulated times are float32 here (float64 on the host); every comparison of a duration
# with a threshold gets this margin, so a duration that is a whole number of ticks decides as in
# exact arithmetic (float32 2.24 - 2.14 = 0.0999999 would miss jam_time = 0.1 by a tick).
EPS_T = 1e-4


class _Layout:
    """Named slices of a flat float32 vector (the blackboard's ``mem``/``conn`` entries)."""

    def __init__(self, **sizes: int):
        self.slices, o = {}, 0
        for name, n in sizes.items():
            self.slices[name] = (o, n)
            o += n
        self.size = o

    def get(self, v, name):
        o, n = self.slices[name]
        return v[o] if n == 1 else v[o : o + n]

    def set(self, v, name, value, when=True):
        o, n = self.slices[name]
        value = jnp.asarray(value, _F32)
        if n == 1:
            return v.at[o].set(jnp.where(when, value, v[o]))
        return v.at[o : o + n].set(jnp.where(when, jnp.reshape(value, (n,)), v[o : o + n]))

    def init(self, **values) -> np.ndarray:
        v = np.zeros(self.size, np.float32)
        for k, x in values.items():
            o, n = self.slices[k]
            v[o : o + n] = x
        return v


CONN = _Layout(meet_force=1, embed_force=1, embed_depth=1, twist_angle=1, jam_force=1,
               jam_lateral=1, found_travel=1, depth_tol=1, miss_margin=1, pull_travel=1,
               lock=1, n_path=1, mouth=1, n_sweep=1, search_radius=1, has_bounds=1, plug_lo=2,
               plug_hi=2, top_lo=2, top_hi=2, lead=1, n_fine=1)  # fmt: skip
MEM = _Layout(x_meet=6, search_x0=6, has_search=1, search_clock=1, entry_xy=2, has_entry=1,
              misses=2 * MAX_MISSES, n_miss=1, missed=1, resume=1, pressing=1, locked=1, jams=1,
              state=1, ok_t=len(PHASE_NAMES), search_pending=1, search_valid=1, depth_meet=1,
              port_xy=2, edge_on=1, attempts=1)  # fmt: skip
_NAN = float("nan")


def mem_init() -> np.ndarray:
    """The memory of a fresh trial (no meet, no search, no misses; outcome times NaN)."""
    return MEM.init(ok_t=np.full(len(PHASE_NAMES), np.nan), search_pending=np.nan,
                    search_valid=np.nan, port_xy=np.full(2, np.nan))  # fmt: skip


def conn_vector(p: ConnectorParams, n_path: int, mouth: float, n_sweep: int = 0,
                n_fine: int = 0) -> np.ndarray:  # fmt: skip
    """(CONN.size,) float32 per-trial connector numbers of ``p`` (``CONN`` layout): n_path,
    n_sweep, n_fine the lengths of the search, wall-search and fine (edge search) spirals,
    mouth m the mouth height; ``p.bounds`` (``insertion_edge.EdgeBounds``, None: BNC) the
    plug face and port top extents of the edge search (``has_bounds``)."""
    b = p.bounds
    extra = {} if b is None else dict(has_bounds=1.0, plug_lo=b.plug_lo, plug_hi=b.plug_hi,
                                      top_lo=b.top_lo, top_hi=b.top_hi, lead=b.lead)  # fmt: skip
    return CONN.init(meet_force=p.meet_force, embed_force=p.embed_force,
                     embed_depth=p.embed_depth, twist_angle=p.twist_angle, jam_force=p.jam_force,
                     jam_lateral=p.jam_lateral, found_travel=p.found_travel,
                     depth_tol=p.depth_tol, miss_margin=p.miss_margin,
                     pull_travel=p.pull_travel, lock=LOCK_CODES[p.lock], n_path=n_path,
                     mouth=mouth, n_sweep=n_sweep, search_radius=p.search_radius,
                     n_fine=n_fine, **extra)  # fmt: skip


def spiral_path(cfg: SearchConfig, r_max: float) -> np.ndarray:
    """(n, 3) the host Search's spiral pattern (eq. 5.12-5.14) out to ``r_max`` m, as
    ``insertion_phases.Search._pattern``: the origin, then ``spiral(archimedes_steps)`` from
    beta0 = -pi/4. The step sequence does not depend on the radius (it only ends the loop), so a
    connector of search radius R uses the first ``spiral_length(cfg, R)`` points."""
    db, dr = srch.archimedes_steps(cfg.pitch, cfg.speed * cfg.dt, r_max)
    return np.vstack([np.zeros(3), srch.spiral(db, dr, beta0=-math.pi / 4)])


def spiral_length(cfg: SearchConfig, r: float) -> int:
    """Number of pattern points of the host spiral for search radius ``r`` m."""
    return len(srch.archimedes_steps(cfg.pitch, cfg.speed * cfg.dt, r)[0]) + 1


def wall_sweep(k: PhaseParams, r_max: float) -> np.ndarray:
    """(n, 3) Meet's wall-search spiral beside the port (pitch ``beside_pitch``, arc step
    ``recover_speed`` x 10 ms, eq. 5.12-5.14) out to ``r_max`` m, as the host Meet's."""
    db, dr = srch.archimedes_steps(k.beside_pitch, k.recover_speed * 0.01, r_max)
    return srch.spiral(db, dr)


def rotvec(R):
    """(3,) rotation vector of a rotation matrix (3, 3), angle in [0, pi] (``mju_quat2Vel``)."""
    c = jnp.clip(0.5 * (jnp.trace(R) - 1.0), -1.0, 1.0)
    a = jnp.arccos(c)
    w = jnp.stack([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = jnp.sin(a)
    k = jnp.where(s > 1e-6, a / (2.0 * jnp.where(s > 1e-6, s, 1.0)), 0.5 + a * a / 12.0)
    return k * w


# --------------------------------------------------------------------------- commands
def _cmd(x_d, v_ff, lam_d, kp_x, kp_f, press=0.0):
    return jnp.concatenate([jnp.asarray(a, _F32).reshape(6) for a in (x_d, v_ff, lam_d, kp_x, kp_f)]
                           + [jnp.asarray(press, _F32).reshape(1)])  # fmt: skip


def _v6(*a):
    return jnp.stack([jnp.asarray(v, _F32) for v in a])


_Z6 = np.zeros(6, np.float32)


def _hold(x, press, k: PhaseParams):
    return _cmd(x, _Z6, _Z6, np.full(6, k.kp_pos, np.float32), _Z6, press)


class _Obs(NamedTuple):
    t: jax.Array
    x: jax.Array
    lam: jax.Array
    depth: jax.Array


def _params(c) -> ConnectorParams:
    """ConnectorParams with traced numbers (what ``classify`` reads)."""
    g = lambda n: CONN.get(c, n)  # noqa: E731
    return ConnectorParams("jax", LockType.NULL, g("meet_force"), g("embed_force"),
                           g("embed_depth"), 0.0, g("twist_angle"), g("jam_force"),
                           g("jam_lateral"), g("found_travel"), g("depth_tol"), g("miss_margin"),
                           g("pull_travel"))  # fmt: skip


def _log(mem, name, t, ok):
    """Records a SUCCESS of phase ``name`` at time ``t`` (when ``ok``) in the outcome log."""
    i = PHASE_NAMES.index(name)
    o, _ = MEM.slices["ok_t"]
    return mem.at[o + i].set(jnp.where(ok, t, mem[o + i]))


def _status(fail, done):
    return jnp.where(fail, FAILURE, jnp.where(done, SUCCESS, RUNNING)).astype(jnp.int32)


# --------------------------------------------------------------------------- leaves
class _Leaves:
    """The JAX phase leaves; each is ``fn(inputs, ctx) -> (status, outputs)``."""

    def __init__(self, k: PhaseParams, cfg: SearchConfig, path: np.ndarray, control_dt: float,
                 sweep: np.ndarray, edge: bool = False):  # fmt: skip
        self.k, self.cfg, self.edge = k, cfg, edge
        self.path = jnp.asarray(path[:, :2], _F32)
        self.sweep = jnp.asarray(sweep[:, :2], _F32)
        self.control_dt = control_dt

    # shared helpers -----------------------------------------------------
    @staticmethod
    def _unpack(i, ctx):
        o = i["obs"]
        return _Obs(ctx.time, o[:6], o[6:12], o[12]), i["conn"], i["mem"], i["scratch"]

    @staticmethod
    def _out(status, mem, sc, cmd):
        return status, {"mem": mem, "scratch": sc, "cmd": cmd}

    def _skipped(self, i, x0, mem):
        """Whether pattern point ``i`` lies within ``miss_skip`` of a recorded miss."""
        xy = x0[:2] + self.path[jnp.clip(i, 0, self.path.shape[0] - 1)]
        ms = MEM.get(mem, "misses").reshape(MAX_MISSES, 2)
        valid = jnp.arange(MAX_MISSES) < MEM.get(mem, "n_miss")
        d = jnp.linalg.norm(xy[None] - ms, axis=-1)
        return jnp.any(valid & (d < self.k.miss_skip))

    def _advance(self, i, n, x0, mem):
        """Host ``while i < len(path) and skip[i]: i += 1``."""
        return jax.lax.while_loop(lambda j: (j < n) & self._skipped(j, x0, mem), lambda j: j + 1, i)

    @staticmethod
    def _add_miss(mem, xy, when):
        n = MEM.get(mem, "n_miss")
        o, _ = MEM.slices["misses"]
        j = jnp.clip(n, 0, MAX_MISSES - 1).astype(jnp.int32)
        ok = when & (n < MAX_MISSES)
        mem = mem.at[o + 2 * j].set(jnp.where(ok, xy[0], mem[o + 2 * j]))
        mem = mem.at[o + 2 * j + 1].set(jnp.where(ok, xy[1], mem[o + 2 * j + 1]))
        return MEM.set(mem, "n_miss", n + 1, ok)

    # Meet -----------------------------------------------------------------
    def meet(self, i, ctx):
        """``insertion_phases.Meet``: the linear move until eq. 5.11 trips; beside the port (the
        tip passes the mouth by d + miss_margin without contact) the wall-search spiral, lift,
        step towards the wall and meet again, at most ``beside_attempts`` times. The stages run
        in one tick in the host's order (a stage that ends falls through to the next)."""
        k = self.k
        ob, c, mem, sc = self._unpack(i, ctx)
        # scratch: x0 (6), stage (0 down, 1 sweep, 2 up, 3 over), tries, t_stage, x_stage (6)
        # at 9..14, u (2) at 15..16, target (2) at 17..18
        sc0 = sc.at[:6].set(ob.x).at[6].set(0.0).at[7].set(0.0).at[8].set(ob.t)
        sc = jnp.where(ctx.first, sc0.at[9:15].set(ob.x), sc)
        x0, tries, kp6 = sc[:6], sc[7], np.full(6, k.kp_pos, np.float32)
        timeout = ctx.elapsed > k.meet_timeout * (1 + tries) + 30.0 + EPS_T
        d_beside = CONN.get(c, "embed_depth") + CONN.get(c, "miss_margin")
        beside = ob.depth > d_beside
        hold = _hold(ob.x, MEM.get(mem, "pressing"), k)
        fail, done, cmd = timeout, jnp.zeros((), bool), hold

        def stage(sc, s, t_stage=None, x_stage=None):
            sc = sc.at[6].set(s).at[8].set(ob.t if t_stage is None else t_stage)
            return sc.at[9:15].set(ob.x if x_stage is None else x_stage)

        # down
        act = ~fail & (sc[6] == 0)
        met = -ob.lam[2] >= CONN.get(c, "meet_force")  # v_dir . f, v_dir = -z (5.11)
        done = act & met & ~beside
        fail = fail | (act & met & beside)
        wall = act & ~met & beside
        fail = fail | (wall & (tries >= k.beside_attempts))
        to_sweep = wall & (tries < k.beside_attempts)
        late = act & ~met & ~beside & (ob.t - sc[8] > k.meet_timeout + EPS_T)
        fail = fail | late
        v = k.meet_speed
        base = jnp.where(tries > 0, sc[9:15], x0)
        x_d = base.at[2].add(-v * (ob.t - sc[8]))
        run = act & ~met & ~beside & ~late
        cmd = jnp.where(run, _cmd(x_d, _v6(0, 0, -v, 0, 0, 0), _Z6, kp6, _Z6), cmd)
        sc = jnp.where(to_sweep, stage(sc, 1.0).at[7].set(tries + 1), sc)
        # sweep: the wall-search spiral at this height until a lateral force shows the wall
        act = ~fail & ~done & ~run & (sc[6] == 1)
        f_lat = ob.lam[:2]
        n_lat = jnp.linalg.norm(f_lat)
        hit = act & (n_lat >= CONN.get(c, "meet_force"))
        u = f_lat / jnp.where(n_lat > 0, n_lat, 1.0)
        sc = jnp.where(hit, stage(sc, 2.0).at[15:17].set(u), sc)
        j = jnp.floor((ob.t - sc[8]) / 0.01 + 1e-3).astype(jnp.int32)
        sweep_run = act & ~hit
        fail = fail | (sweep_run & (j >= CONN.get(c, "n_sweep")))
        sweep_run = sweep_run & (j < CONN.get(c, "n_sweep"))
        xs = sc[9:15].at[:2].add(self.sweep[jnp.clip(j, 0, self.sweep.shape[0] - 1)])
        cmd = jnp.where(sweep_run, _cmd(xs, _Z6, _Z6, kp6, _Z6), cmd)
        # up: lift recover_lift above the mouth
        act = ~fail & ~done & ~run & ~sweep_run & (sc[6] == 2)
        above = act & (ob.depth <= -k.recover_lift)
        tgt = ob.x[:2] + k.beside_step * sc[15:17]
        sc = jnp.where(above, stage(sc, 3.0).at[17:19].set(tgt), sc)
        up_run = act & ~above
        xu = sc[9:15].at[2].add(k.recover_speed * (ob.t - sc[8]))
        cmd = jnp.where(up_run, _cmd(xu, _v6(0, 0, k.recover_speed, 0, 0, 0), _Z6, kp6, _Z6), cmd)
        # over: move above the wall, then meet again
        act = ~fail & ~done & ~run & ~sweep_run & ~up_run & (sc[6] == 3)
        xo = sc[9:15].at[:2].set(sc[17:19])
        cmd = jnp.where(act, _cmd(xo, _Z6, _Z6, kp6, _Z6), cmd)
        there = act & (jnp.linalg.norm(ob.x[:2] - sc[17:19]) < 2e-4)
        sc = jnp.where(there, stage(sc, 0.0), sc)
        mem = MEM.set(mem, "x_meet", ob.x, done)
        mem = MEM.set(mem, "depth_meet", ob.depth, done)
        mem = _log(mem, "Meet", ob.t, done)
        cmd = jnp.where(fail | done, hold, cmd)
        return self._out(_status(fail, done), mem, sc, cmd)

    # Recover --------------------------------------------------------------
    def recover(self, i, ctx):
        """``insertion_phases.Recover``: first attempt (``attempts`` == 1) SUCCESS at once;
        else lift, re-centre on the resumed pattern point, or, after the edge search (``edge_on``,
        or no pattern yet), over the port's last estimate (the meet point where not located),
        the estimate cleared; lift and move with the meet's orientation."""
        k = self.k
        ob, c, mem, sc = self._unpack(i, ctx)
        # start (first tick): scratch = x0 (6), first, stage, target (2), has_target, x_up (6),
        # edge at 17
        attempts = MEM.get(mem, "attempts") + jnp.where(ctx.first, 1.0, 0.0)
        mem = MEM.set(mem, "attempts", attempts)
        first_attempt = attempts == 1
        edge = (MEM.get(mem, "edge_on") > 0) | (MEM.get(mem, "has_search") == 0)
        clock = MEM.get(mem, "search_clock")
        s0 = MEM.get(mem, "search_x0")
        shift = ((MEM.get(mem, "missed") > 0) & (MEM.get(mem, "n_miss") > 0)
                 & jnp.isfinite(clock) & ~first_attempt & ~edge)  # fmt: skip
        nm = jnp.clip(MEM.get(mem, "n_miss") - 1, 0, MAX_MISSES - 1).astype(jnp.int32)
        q = MEM.get(mem, "misses").reshape(MAX_MISSES, 2)[nm]
        o = s0[:2]
        rho = jnp.linalg.norm(q - o)
        u = jnp.where(rho > 1e-9, (q - o) / jnp.where(rho > 1e-9, rho, 1.0), 0.0)
        s_new = s0.at[:2].set(o - jnp.maximum(k.miss_shift * rho, k.miss_skip) * u)
        s_new = jnp.where(shift, s_new, s0)
        clock = jnp.where(shift, 0.0, clock)
        n = CONN.get(c, "n_path").astype(jnp.int32)
        fin = jnp.isfinite(clock)
        i0 = jnp.floor(jnp.where(fin, clock, 0.0) / self.cfg.dt + 1e-3).astype(jnp.int32)
        i1 = self._advance(i0, n, s_new, mem)
        clock = jnp.where(fin, i1 * self.cfg.dt, clock)
        has_t = fin & (i1 < n)
        target = s_new[:2] + self.path[jnp.clip(i1, 0, self.path.shape[0] - 1)]
        # the edge search's restart point: its estimate where located, else the meet point
        pxy = MEM.get(mem, "port_xy")
        e_tgt = jnp.where(jnp.isfinite(pxy), pxy, MEM.get(mem, "x_meet")[:2])
        target = jnp.where(edge, e_tgt, target)
        has_t = has_t | edge
        start = ctx.first & ~first_attempt
        mem = MEM.set(mem, "search_x0", s_new, start & ~edge)
        mem = MEM.set(mem, "search_clock", clock, start & ~edge)
        mem = MEM.set(mem, "port_xy", jnp.full(2, jnp.nan), start & edge)
        mem = MEM.set(mem, "edge_on", 0.0, start & edge)
        mem = MEM.set(mem, "resume", 0.0, start & edge)
        sc0 = sc.at[:6].set(ob.x).at[6].set(first_attempt.astype(_F32)).at[7].set(0.0)
        sc0 = sc0.at[8:10].set(target).at[10].set(has_t.astype(_F32)).at[17].set(edge)
        sc = jnp.where(ctx.first, sc0, sc)
        x0, first, stage, tgt, has_tgt = sc[:6], sc[6] > 0, sc[7], sc[8:10], sc[10] > 0
        was_edge = sc[17] > 0
        rot0 = MEM.get(mem, "x_meet")[3:]  # the meet's orientation
        # step
        timeout = ctx.elapsed > (CONN.get(c, "embed_depth") + 0.02) / k.recover_speed + 3.0 + EPS_T
        up = ob.depth <= -k.recover_lift
        lifting = stage == 0
        to_move = lifting & up
        sc = sc.at[7].set(jnp.where(to_move, 1.0, stage))
        sc = sc.at[11:17].set(jnp.where(to_move, ob.x, sc[11:17]))
        x_up = sc[11:17]
        x_d = x_up.at[:2].set(tgt).at[3:].set(rot0)
        there = jnp.linalg.norm(ob.x[:2] - tgt) < 2e-4
        moving = ~lifting | to_move
        fail = ~first & (~has_tgt | timeout)
        done = first | (~fail & moving & there)
        recentred = done & ~first
        mem = MEM.set(mem, "resume", jnp.where(was_edge, 0.0, 1.0), recentred)
        mem = MEM.set(mem, "missed", 0.0, recentred)
        mem = _log(mem, "Recover", ob.t, done)
        # lift (insertion_phases.lift): rise from x0 z at recover_speed, rotation the meet's
        xl = ob.x.at[2].set(x0[2] + k.recover_speed * ctx.elapsed).at[3:].set(rot0)
        kw, kp = k.kp_weak, k.kp_pos
        lift_cmd = _cmd(xl, _v6(0, 0, k.recover_speed, 0, 0, 0), _Z6,
                        _v6(kw, kw, kp, kp, kp, kp), _v6(k.kf_lin, k.kf_lin, 0, 0, 0, 0))  # fmt: skip
        move_cmd = _cmd(x_d, _Z6, _Z6, np.full(6, kp, np.float32), _Z6)
        cmd = jnp.where(moving, move_cmd, lift_cmd)
        cmd = jnp.where(fail | done, _hold(ob.x, MEM.get(mem, "pressing"), k), cmd)
        return self._out(_status(fail, done), mem, sc, cmd)

    # Search ---------------------------------------------------------------
    def _spiral(self, ob, c, mem, ss, n, elapsed):
        """One ``insertion_phases.Search.step`` of the spiral (eq. 5.12-5.14) with the dip
        circle (eq. 5.15) on the first ``n`` pattern points; ``ss`` (12,) its state: x0 (6),
        clock, t_last, dip flag, t_dip, x_dip (2); ``elapsed`` s since its start. Returns
        (fail, done, exhausted, mem, ss, cmd); ``exhausted``: the failure is the pattern's end
        or the timeout (the host's "search pattern exhausted"), not a miss."""
        k, cfg = self.k, self.cfg
        p = _params(c)
        x0, clock, t_last, dip_on, t_dip, x_dip = ss[:6], ss[6], ss[7], ss[8] > 0, ss[9], ss[10:12]
        clock_prev = clock
        s = classify(p, ob.lam, ob.depth, xp=jnp)
        mem = MEM.set(mem, "state", s)
        missed = s == MISSED
        entered = (s == ENTERED) | (s == JAMMED) | (s == BOTTOMED)
        dip = ob.depth >= jnp.minimum(0.5 * p.found_travel, k.dip)
        new_dip = dip & ~dip_on
        t_dip = jnp.where(new_dip, ob.t, t_dip)
        x_dip = jnp.where(new_dip, ob.x[:2], x_dip)
        dip_on = dip
        dip = dip & (ob.t - t_dip < k.dip_time - EPS_T)
        clock = jnp.where(dip, clock, clock + (ob.t - t_last))
        i0 = jnp.floor(clock / cfg.dt + 1e-3).astype(jnp.int32)
        i1 = self._advance(i0, n, x0, mem)
        clock = jnp.where(i1 > i0, i1 * cfg.dt, clock)
        exhausted = (i1 >= n) | (elapsed > k.search_timeout + EPS_T)
        fail = missed | (~entered & exhausted)
        done = ~missed & entered
        ss = ss.at[6].set(clock).at[7].set(ob.t).at[8].set(dip_on.astype(_F32))
        ss = ss.at[9].set(t_dip).at[10:12].set(x_dip)
        mem = self._add_miss(mem, ob.x[:2], missed)
        mem = MEM.set(mem, "missed", 1.0, missed)
        mem = MEM.set(mem, "entry_xy", ob.x[:2], done)
        mem = MEM.set(mem, "has_entry", 1.0, done)
        mem = MEM.set(mem, "search_clock", jnp.where(done, clock_prev, clock), ~missed)
        mem = MEM.set(mem, "search_clock", jnp.inf, ~missed & ~entered & exhausted)
        # command
        kr = k.kp_pos if k.search_compliant_rot == 0 else k.kp_weak
        kp = k.kp_pos
        t = ob.t - t_dip
        eta = cfg.pitch / k.dip_time
        w = 2 * math.pi * k.dip_turns / k.dip_time
        xy_dip = x_dip + eta * t * jnp.sin(w * t + jnp.array([0.5 * math.pi, 0.0]))  # (5.15)
        xy = jnp.where(dip, xy_dip, x0[:2] + self.path[jnp.clip(i1, 0, self.path.shape[0] - 1)])
        x_d = x0.at[:2].set(xy)
        yaw_soft = dip & (k.dip_yaw > 0)
        kp_x = _v6(kp, kp, 0.0, kr, kr, jnp.where(yaw_soft, k.kp_weak, kp))
        kf_r = 0.0 if kr == k.kp_pos else k.kf_rot
        kp_f = _v6(2 * k.kf_lin, 2 * k.kf_lin, k.kf_lin, kf_r, kf_r,
                   jnp.where(yaw_soft, k.kf_rot, 0.0))  # fmt: skip
        run = _cmd(x_d, _Z6, _v6(0, 0, -p.meet_force, 0, 0, 0), kp_x, kp_f)
        cmd = jnp.where(fail | done, _hold(ob.x, MEM.get(mem, "pressing"), k), run)
        return fail, done, ~missed & exhausted, mem, ss, cmd

    def search(self, i, ctx):
        """``insertion_phases.Search`` with the spiral (eq. 5.12-5.14) and the dip circle; with
        the policy's ``edge`` strategy and a rectangular port (``has_bounds``) the edge search
        of ``insertion_edge`` instead (``insertion_jax_edge``), as the host leaf picks it."""
        ob, c, mem, sc = self._unpack(i, ctx)
        # spiral start: scratch = x0 (6), clock, t_last, dip_on, t_dip, x_dip (2)
        resume = (MEM.get(mem, "resume") > 0) & (MEM.get(mem, "has_search") > 0)
        x0s = jnp.where(resume, MEM.get(mem, "search_x0"), ob.x)
        clk = jnp.where(resume, MEM.get(mem, "search_clock"), 0.0)
        sc0 = sc.at[:6].set(x0s).at[6].set(clk).at[7].set(ob.t).at[8].set(0.0)
        ss = jnp.where(ctx.first, sc0, sc)[:12]
        m1 = MEM.set(mem, "resume", 0.0, ctx.first)
        m1 = MEM.set(m1, "search_x0", ss[:6], ctx.first)
        m1 = MEM.set(m1, "has_search", 1.0, ctx.first)
        n = CONN.get(c, "n_path").astype(jnp.int32)
        fail, done, _, m1, ss, cmd = self._spiral(ob, c, m1, ss, n, ctx.elapsed)
        status, sc1 = _status(fail, done), sc.at[:12].set(ss)
        if self.edge:
            from bttamp.manipulation.skills import insertion_jax_edge as je

            E = sc[: je.ES.size]
            E, m2 = jax.lax.cond(ctx.first, lambda: je.edge_start(self, ob, c, mem, E),
                                 lambda: (E, mem))  # fmt: skip
            E, m2, cmd2, st2 = je.edge_step(self, ob, c, m2, E)
            use = CONN.get(c, "has_bounds") > 0
            mem = jnp.where(use, m2, m1)
            cmd = jnp.where(use, cmd2, cmd)
            status = jnp.where(use, st2, status).astype(jnp.int32)
            sc = jnp.where(use, sc.at[: je.ES.size].set(E), sc1)
            fail, done = status == FAILURE, status == SUCCESS
        else:
            mem, sc = m1, sc1
        # outcome log: a Search success counts unless a miss follows before the next Search
        pend = MEM.get(mem, "search_pending")
        mem = MEM.set(mem, "search_valid", pend, ctx.first & jnp.isfinite(pend))
        mem = MEM.set(mem, "search_pending", _NAN, ctx.first)
        mem = MEM.set(mem, "search_pending", ob.t, done)
        return self._out(status, mem, sc, cmd)

    # Embed ----------------------------------------------------------------
    def embed(self, i, ctx):
        """``insertion_phases.Embed``: force ramp, jam/stall/timeout, lateral probe, misses."""
        k = self.k
        ob, c, mem, sc = self._unpack(i, ctx)
        p = _params(c)
        # scratch: x0 (6), jam_on, t_jam, best, t_best, probe_on, t_probe, j, xb (6) at 13..18,
        # wiggle on, t_wig, yaw0 at 19..21
        sc0 = sc.at[:6].set(ob.x).at[6].set(0.0).at[8].set(ob.depth).at[9].set(ob.t)
        sc = jnp.where(ctx.first, sc0.at[10].set(0.0).at[19].set(0.0).at[21].set(ob.x[5]), sc)
        x0 = sc[:6]
        already = MEM.get(mem, "missed") > 0
        s = classify(p, ob.lam, ob.depth, xp=jnp)
        probing = sc[10] > 0
        start_probe = ~already & ~probing & (s == BOTTOMED)
        sc = jnp.where(start_probe, sc.at[10].set(1.0).at[11].set(ob.t).at[12].set(0.0)
                       .at[13:19].set(ob.x), sc)  # fmt: skip
        in_probe = ~already & (sc[10] > 0)
        # probe (Embed._probe)
        xb, j, tp = sc[13:19], sc[12], sc[11]
        moved = jnp.linalg.norm(ob.x[:2] - xb[:2])
        probe_miss = in_probe & (moved > k.probe_travel)
        nxt = in_probe & ~probe_miss & (ob.t - tp >= k.probe_time - EPS_T)
        j = jnp.where(nxt, j + 1, j)
        tp = jnp.where(nxt, ob.t, tp)
        probe_done = nxt & (j >= 4)
        sc = jnp.where(in_probe, sc.at[11].set(tp).at[12].set(j), sc)
        dirs = jnp.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]], _F32)
        u = dirs[jnp.clip(j, 0, 3).astype(jnp.int32)]
        kw, kf, kr = k.kp_weak, k.kf_lin, k.kf_rot
        probe_cmd = _cmd(xb, _Z6, _v6(k.probe_force * u[0], k.probe_force * u[1], -p.meet_force,
                                      0, 0, 0),
                         _v6(0, 0, 0, kw, kw, kw), _v6(2 * kf, 2 * kf, kf, kr, kr, kr))  # fmt: skip
        # the ramp (not probing)
        ramp = ~already & ~in_probe
        missed_now = ramp & (s == MISSED)
        jam = ramp & ~missed_now & (s == JAMMED)
        t_jam = jnp.where(jam & (sc[6] == 0), ob.t, sc[7])
        jam_fail = jam & (ob.t - t_jam >= k.jam_time - EPS_T)
        sc = jnp.where(ramp, sc.at[6].set(jam.astype(_F32)).at[7].set(t_jam), sc)
        better = ramp & ~missed_now & ~jam_fail & (ob.depth > sc[8] + 1e-4)
        sc = jnp.where(better, sc.at[8].set(ob.depth).at[9].set(ob.t), sc)
        going = ramp & ~missed_now & ~jam_fail
        stall = going & (ob.t - sc[9] > k.stall_time + EPS_T)
        tout = going & ~stall & (ctx.elapsed > k.embed_timeout + EPS_T)
        f = jnp.minimum(p.meet_force + k.embed_rate * p.embed_force * ctx.elapsed,
                        1.2 * p.jam_force)  # fmt: skip
        # the yaw wiggle after wiggle_after s without progress (a plug wider than 2 c / yaw fits
        # only near the port's yaw), keeping the yaw where progress resumed; roll and pitch
        # compliance saturating at embed_tilt from the start (insertion_phases.Embed)
        ramp_run = going & ~stall & ~tout
        kp_x, kp_f, v_ff, x_d = _v6(kw, kw, 0, kw, kw, kw), _v6(kf, kf, kf, kr, kr, kr), _Z6, x0
        if k.embed_wiggle > 0:
            wig = ramp_run & (ob.t - sc[9] > k.wiggle_after + EPS_T)
            start_wig = wig & (sc[19] == 0)
            sc = sc.at[20].set(jnp.where(start_wig, ob.t, sc[20]))
            ph = 2 * math.pi * k.wiggle_freq * (ob.t - sc[20])
            amp = k.embed_wiggle
            x_w = x0.at[5].set(sc[21] + amp * jnp.sin(ph))
            v_w = _Z6.copy()
            v_w = jnp.asarray(v_w).at[5].set(amp * 2 * math.pi * k.wiggle_freq * jnp.cos(ph))
            resume_yaw = ramp_run & ~wig & (sc[19] > 0)
            sc = sc.at[21].set(jnp.where(resume_yaw, ob.x[5], sc[21]))
            sc = sc.at[5].set(jnp.where(resume_yaw, ob.x[5], sc[5]))
            x0 = sc[:6]
            sc = sc.at[19].set(jnp.where(ramp_run, wig.astype(_F32), sc[19]))
            x_d = jnp.where(wig, x_w, x0)
            v_ff = jnp.where(wig, v_w, v_ff)
            kp_x = jnp.where(wig, kp_x.at[5].set(k.kp_pos), kp_x)
            kp_f = jnp.where(wig, kp_f.at[5].set(0.0), kp_f)
        dev = ob.x[3:5] - x0[3:5]
        over = jnp.abs(dev) > k.embed_tilt
        x_d = x_d.at[3:5].set(jnp.where(over, x0[3:5] + jnp.clip(dev, -k.embed_tilt, k.embed_tilt),
                                        x_d[3:5]))  # fmt: skip
        kp_x = kp_x.at[3:5].set(jnp.where(over, k.kp_pos, kp_x[3:5]))
        kp_f = kp_f.at[3:5].set(jnp.where(over, 0.0, kp_f[3:5]))
        ramp_cmd = _cmd(x_d, v_ff, _v6(0, 0, -f, 0, 0, 0), kp_x, kp_f)
        # _miss: first miss of this attempt records the entry point
        miss = probe_miss | missed_now
        rec = miss & ~already & (MEM.get(mem, "has_entry") > 0)
        mem = self._add_miss(mem, MEM.get(mem, "entry_xy"), rec)
        mem = MEM.set(mem, "missed", 1.0, miss)
        mem = MEM.set(
            mem, "state", jnp.where(probe_miss, MISSED, jnp.where(probe_done, BOTTOMED, s))
        )
        mem = MEM.set(mem, "search_pending", _NAN, miss)  # that entry was no search success
        fail = already | miss | jam_fail | stall | tout
        done = probe_done
        mem = _log(mem, "Embed", ob.t, done)
        cmd = jnp.where(in_probe, probe_cmd, ramp_cmd)
        cmd = jnp.where(fail | done, _hold(ob.x, MEM.get(mem, "pressing"), k), cmd)
        return self._out(_status(fail, done), mem, sc, cmd)

    # Deconflict -----------------------------------------------------------
    def deconflict(self, i, ctx):
        """``insertion_phases.Deconflict``: zero wrench set point until the wrench is zeroed."""
        k = self.k
        ob, c, mem, sc = self._unpack(i, ctx)
        missed = MEM.get(mem, "missed") > 0
        mem = MEM.set(mem, "jams", MEM.get(mem, "jams") + 1, ctx.first & ~missed)
        sc = jnp.where(ctx.first, sc.at[:6].set(ob.x).at[6].set(0.0), sc)
        low = jnp.linalg.norm(ob.lam[:3]) < k.deconflict_force
        t_ok = jnp.where(low & (sc[6] == 0), ob.t, sc[7])
        sc = sc.at[6].set(low.astype(_F32)).at[7].set(t_ok)
        done = ~missed & low & (ob.t - t_ok >= 0.1 - EPS_T)
        fail = missed | (~done & (ctx.elapsed > k.deconflict_timeout + EPS_T))
        mem = _log(mem, "Deconflict", ob.t, done)
        kf, kr = k.kf_lin, k.kf_rot
        run = _cmd(sc[:6], _Z6, _Z6, np.full(6, k.kp_weak, np.float32), _v6(kf, kf, kf, kr, kr, kr))
        cmd = jnp.where(fail | done, _hold(ob.x, MEM.get(mem, "pressing"), k), run)
        return self._out(_status(fail, done), mem, sc, cmd)

    # Lock / Unlock --------------------------------------------------------
    def _turn(self, ob, x0, el, angle, press, pressing):
        """``insertion_phases._Turn``: (fail, done, command)."""
        k = self.k
        T = jnp.maximum(jnp.abs(angle) / k.turn_speed, 1e-6)
        yaw_d = x0[5] + angle * jnp.minimum(el / T, 1.0)
        lag = yaw_d - ob.x[5]
        fail = jnp.abs(lag) > k.turn_block
        done = ~fail & (el >= T - EPS_T) & (jnp.abs(lag) < math.radians(2.0))
        fail = fail | (~done & (el > T + 2.0 + EPS_T))
        kw, kf, kr = k.kp_weak, k.kf_lin, k.kf_rot
        wz = jnp.where(el < T - EPS_T, jnp.sign(angle) * k.turn_speed, 0.0)
        cmd = _cmd(x0.at[5].set(yaw_d), _v6(0, 0, 0, 0, 0, wz), _v6(0, 0, -press, 0, 0, 0),
                   _v6(kw, kw, 0, kw, kw, k.kp_pos), _v6(kf, kf, kf, kr, kr, 0), pressing)  # fmt: skip
        return fail, done, cmd

    def _press(self, x0, el, force, duration, pressing):
        """``insertion_phases._Press``: (done, command)."""
        k = self.k
        kw, kf, kr = k.kp_weak, k.kf_lin, k.kf_rot
        cmd = _cmd(x0, _Z6, _v6(0, 0, -force, 0, 0, 0), _v6(kw, kw, 0, kw, kw, kw),
                   _v6(kf, kf, kf, kr, kr, kr), pressing)  # fmt: skip
        return el >= duration - EPS_T, cmd

    def _lock(self, i, ctx, unlock: bool):
        k = self.k
        ob, c, mem, sc = self._unpack(i, ctx)
        lock = CONN.get(c, "lock")
        ef = CONN.get(c, "embed_force")
        if unlock:  # tabbed: the finger presses the tab (kept on through the extraction)
            mem = MEM.set(mem, "pressing", k.tab_force, ctx.first & (lock == LOCK_CODES["tabbed"]))
        pressing = MEM.get(mem, "pressing")
        sc = jnp.where(ctx.first, sc.at[:6].set(ob.x), sc)
        x0, el = sc[:6], ctx.elapsed
        turn = (lock == LOCK_CODES["twist"]) | (lock == LOCK_CODES["screw"])
        angle = (-1.0 if unlock else 1.0) * CONN.get(c, "twist_angle")
        f_turn = (k.unlock_press if unlock else k.lock_press) * ef
        t_fail, t_done, t_cmd = self._turn(ob, x0, el, angle, f_turn, pressing)
        push = lock == LOCK_CODES["push"]
        tab = unlock & (lock == LOCK_CODES["tabbed"])
        f_press = jnp.where(push, k.push_press * ef, 0.0)
        p_done, p_cmd = self._press(x0, el, f_press, 0.3, pressing)
        pressed = push | tab
        fail = turn & t_fail
        done = jnp.where(turn, t_done, jnp.where(pressed, p_done, True))
        cmd = jnp.where(turn, t_cmd, p_cmd)
        name = "Unlock" if unlock else "Lock"
        mem = _log(mem, name, ob.t, done & ~fail)
        cmd = jnp.where(fail | done, _hold(ob.x, pressing, k), cmd)
        cmd = cmd.at[30].set(pressing)
        return self._out(_status(fail, done), mem, sc, cmd)

    def lock(self, i, ctx):
        """``insertion_phases.Lock``: twist/screw turn, push press, tabbed/null pass."""
        return self._lock(i, ctx, unlock=False)

    def unlock(self, i, ctx):
        """``insertion_phases.Unlock``: turn back, push press, tab press (kept on), null pass."""
        return self._lock(i, ctx, unlock=True)

    # PullTest -------------------------------------------------------------
    def pull_test(self, i, ctx):
        """``insertion_phases.PullTest``: pull ``pull_force`` for ``pull_duration`` s."""
        k = self.k
        ob, c, mem, sc = self._unpack(i, ctx)
        sc = jnp.where(ctx.first, sc.at[:6].set(ob.x), sc)
        x0 = sc[:6]
        null = CONN.get(c, "lock") == LOCK_CODES["null"]
        out = ob.x[2] - x0[2]
        pulled = ~null & (out > CONN.get(c, "pull_travel"))
        held = ~null & ~pulled & (ctx.elapsed >= k.pull_duration - EPS_T)
        mem = MEM.set(mem, "locked", 0.0, pulled)
        mem = MEM.set(mem, "locked", 1.0, held)
        fail, done = pulled, null | held
        mem = _log(mem, "PullTest", ob.t, done)
        pressing = MEM.get(mem, "pressing")
        kp = k.kp_pos
        run = _cmd(x0, _Z6, _v6(0, 0, k.pull_force, 0, 0, 0), _v6(kp, kp, 0, kp, kp, kp),
                   _v6(0, 0, k.kf_lin, 0, 0, 0), pressing)  # fmt: skip
        cmd = jnp.where(fail | done, _hold(ob.x, pressing, k), run)
        return self._out(_status(fail, done), mem, sc, cmd)

    # Extract --------------------------------------------------------------
    def extract(self, i, ctx):
        """``insertion_phases.Extract``: out along +z until 3 mm above the mouth."""
        k = self.k
        ob, c, mem, sc = self._unpack(i, ctx)
        sc = jnp.where(ctx.first, sc.at[:6].set(ob.x), sc)
        x0, el = sc[:6], ctx.elapsed
        limit = k.extract_force * CONN.get(c, "embed_force")
        fail = ob.lam[2] > limit
        done = ~fail & (ob.depth < -0.003)
        fail = fail | (
            ~done & (el > (CONN.get(c, "embed_depth") + 0.01) / k.extract_speed + 2.0 + EPS_T)
        )
        mem = MEM.set(mem, "pressing", 0.0, done)
        mem = MEM.set(mem, "locked", 0.0, done)
        mem = _log(mem, "Extract", ob.t, done)
        pressing = MEM.get(mem, "pressing")
        v, kw, kf, kr = k.extract_speed, k.kp_weak, k.kf_lin, k.kf_rot
        run = _cmd(x0.at[2].add(v * el), _v6(0, 0, v, 0, 0, 0), _Z6,
                   _v6(kw, kw, k.kp_pos, kw, kw, kw), _v6(kf, kf, 0, kr, kr, kr), pressing)  # fmt: skip
        cmd = jnp.where(fail | done, _hold(ob.x, pressing, k), run)
        return self._out(_status(fail, done), mem, sc, cmd)

    def table(self) -> dict:
        return {"Meet": self.meet, "Recover": self.recover, "Search": self.search,
                "Embed": self.embed, "Deconflict": self.deconflict, "Lock": self.lock,
                "PullTest": self.pull_test, "Unlock": self.unlock,
                "Extract": self.extract}  # fmt: skip


def jax_registry() -> bt.Registry:
    """``bt.Registry`` of the JAX phase leaves: the host names (``insertion_phases.PHASES``),
    each with ports obs/conn (inputs), mem/scratch (in-out) and cmd (output), all defaulting to
    the blackboard key of the same name; Search also takes the host's ``strategy`` port."""
    reg = bt.Registry()
    ports = (bt.Input("obs", bt.Array(13), "{obs}"), bt.Input("conn", bt.Array(CONN.size), "{conn}"),
             bt.InOut("mem", bt.Array(MEM.size), "{mem}"),
             bt.InOut("scratch", bt.Array(SCRATCH), "{scratch}"),
             bt.Output("cmd", bt.Array(31), "{cmd}"))  # fmt: skip
    strategy = bt.Input("strategy", bt.Str, "spiral", "host strategy ('edge': the edge search on "
                        "rectangular ports; else the spiral)")  # fmt: skip
    for name in PHASE_NAMES:
        reg.action(name, *ports, *((strategy,) if name == "Search" else ()))
    return reg


class PlantObs(NamedTuple):
    """What the policy reads from a bench (C ``MjData`` or ``mjx.Data``), hole frame.

    t: () s; tip_pos: (3,) m and tip_mat: (3, 3) of the plug tip site; ft: (6,) raw F/T sensor
    reading (force N, torque N m, site frame); axis: (6, 3) world axes of the hand joints
    hx..hrz; anchor: (6, 3) their anchors, m (for the TCP Jacobian, as ``mj_jacSite``).
    """

    t: jax.Array
    tip_pos: jax.Array
    tip_mat: jax.Array
    ft: jax.Array
    axis: jax.Array
    anchor: jax.Array


def tcp_jacobian(obs: PlantObs):
    """(6, 6) TCP twist (linear, angular) per hand joint velocity, as ``mj_jacSite``: slides
    hx hy hz move the tip along their axes, hinges hrx hry hrz turn it about their anchors."""
    ax, an = jnp.asarray(obs.axis, _F32), jnp.asarray(obs.anchor, _F32)
    p = jnp.asarray(obs.tip_pos, _F32)
    lin = jnp.concatenate([ax[:3], jnp.cross(ax[3:], p[None] - an[3:])])  # (6 joints, 3)
    rot = jnp.concatenate([jnp.zeros((3, 3), _F32), ax[3:]])
    return jnp.concatenate([lin.T, rot.T])


class PolicyState(NamedTuple):
    """The scan carry of one trial: bt (``bt.BTState``), bb (blackboard dict), q_ref (6,)
    servo reference, lam (6,) filtered wrench, bias (6,) F/T tare, k () physics step count,
    status () int32 root status of the last tick (RUNNING until the trees end)."""

    bt: bt.BTState
    bb: dict
    q_ref: jax.Array
    lam: jax.Array
    bias: jax.Array
    k: jax.Array
    status: jax.Array


class InsertionPolicy:
    """The compiled trial tree ``Sequence(Timeout(Insert, T), Timeout(Unplug, T))`` and the
    compliance controller, as pure JAX.

    Args:
      phase: ``PhaseParams`` (the same for every trial of a batch).
      search: ``SearchConfig`` (pitch, speed, dt of the spiral); strategy ``"edge"``: the edge
        search (``insertion_jax_edge``) on rectangular ports, the spiral on BNC (as the host
        leaf); any other strategy runs the spiral.
      r_max: m, largest search radius of the trials (length of the constant spiral).
      timeout: s per skill (Insert, then Unplug), as ``run_tree``'s.
      dt: s physics step; control_steps: physics steps per tick (host ``run_tree``: 5).
      tau_filter: s F/T filter; v_max: (m/s, rad/s) twist limits (``InsertionPlant``; None:
        ``(phase.speed_limit, 2.0)`` as ``insertion_trial.run_trial``).
    """

    def __init__(self, phase: PhaseParams | None = None, search: SearchConfig | None = None,
                 r_max: float = 0.03, timeout: float = 120.0, dt: float = 0.002,
                 control_steps: int = 5, tau_filter: float = 0.005,
                 v_max=None):  # fmt: skip
        self.k = PhaseParams() if phase is None else phase
        self.search = SearchConfig() if search is None else search
        self.edge = self.search.strategy == "edge"
        v_max = (self.k.speed_limit, 2.0) if v_max is None else v_max
        self.path = spiral_path(self.search, r_max)
        self.dt, self.control_steps, self.timeout = dt, control_steps, timeout
        self.alpha = dt / (tau_filter + dt)
        self.v_max = np.r_[np.full(3, v_max[0]), np.full(3, v_max[1])].astype(np.float32)
        self.sweep = wall_sweep(self.k, r_max)
        self.leaves = _Leaves(self.k, self.search, self.path, dt * control_steps, self.sweep,
                              self.edge)  # fmt: skip
        insert = insert_tree("edge" if self.edge else "spiral", self.k.embed_attempts,
                             self.k.search_attempts)  # fmt: skip
        trial = bt.Sequence(bt.Timeout(insert, timeout), bt.Timeout(unplug_tree(), timeout),
                            name="Trial")  # fmt: skip
        self.tree = bt.build(trial, jax_registry())
        self.compiled = bt.compile(self.tree, self.leaves.table())
        self.table = jax.tree.map(jnp.asarray, self.compiled.tables[0])  # constant, not carried
        self.jit_policy = jax.jit(self.policy)
        self.jit_stop = jax.jit(self.stop, static_argnums=1)

    def spiral_length(self, r: float) -> int:
        """Points of the search spiral for search radius ``r`` m (raises if over ``r_max``)."""
        n = spiral_length(self.search, r)
        if n > len(self.path):
            raise ValueError(f"search radius {r} m needs {n} spiral points; the policy holds "
                             f"{len(self.path)} (raise r_max)")  # fmt: skip
        return n

    def sweep_length(self, r: float) -> int:
        """Points of Meet's wall-search spiral for search radius ``r`` m."""
        return len(srch.archimedes_steps(self.k.beside_pitch, self.k.recover_speed * 0.01, r)[0])

    def conn(self, p: ConnectorParams, mouth: float) -> np.ndarray:
        """The per-trial numbers of connector ``p`` with mouth height ``mouth`` m."""
        r = p.search_radius
        n_fine = self.spiral_length(self.k.edge_fine) if self.edge else 0
        bounds = p.bounds if self.edge else None
        return conn_vector(p._replace(bounds=bounds), self.spiral_length(r), mouth,
                           self.sweep_length(r), n_fine)  # fmt: skip

    def init(self, conn, obs: PlantObs, q0) -> PolicyState:
        """State of a fresh trial: ``conn`` (CONN.size,) per-trial numbers, ``obs`` the bench
        at rest (its F/T reading becomes the tare, as ``InsertionPlant``), q0 (6,) hand joints."""
        bb = self.compiled.init_blackboard({
            "obs": np.zeros(13, np.float32), "conn": np.asarray(conn, np.float32),
            "mem": mem_init(), "scratch": np.zeros(SCRATCH, np.float32),
            "cmd": np.zeros(31, np.float32)})  # fmt: skip
        return PolicyState(self.compiled.init(bb)._replace(table=None), bb, jnp.asarray(q0, _F32),
                           jnp.zeros(6, _F32), jnp.asarray(obs.ft, _F32),
                           jnp.zeros((), jnp.int32), jnp.asarray(RUNNING, jnp.int32))  # fmt: skip

    def observe(self, obs: PlantObs, st: PolicyState):
        """(x (6,), lam (6,), depth, state): the TCP pose, the tared F/T reading rotated into the
        hole frame and low-pass filtered (``InsertionPlant``: updated after every physics step,
        so not on the first call), the depth past the estimated mouth."""
        R = jnp.asarray(obs.tip_mat, _F32).reshape(3, 3)
        raw = jnp.asarray(obs.ft, _F32) - st.bias
        w = jnp.concatenate([R @ raw[:3], R @ raw[3:]])
        lam = jnp.where(st.k > 0, st.lam + self.alpha * (w - st.lam), st.lam)
        pos = jnp.asarray(obs.tip_pos, _F32)
        x = jnp.concatenate([pos, rotvec(R)])
        depth = CONN.get(st.bb["conn"], "mouth") - pos[2]
        return x, lam, depth, st._replace(lam=lam)

    def _tick(self, t, x, lam, depth, st: PolicyState) -> PolicyState:
        bb = dict(st.bb)
        bb["obs"] = jnp.concatenate([x, lam, depth[None]])
        status, bts, bb = self.compiled.tick(st.bt._replace(table=self.table), bb,
                                             jnp.asarray(t, _F32))  # fmt: skip
        return st._replace(bt=bts._replace(table=None), bb=bb, status=status)

    def _servo(self, obs: PlantObs, x, lam, st: PolicyState):
        c = st.bb["cmd"]
        x_d, v_ff, lam_d, kp_x, kp_f, press = c[:6], c[6:12], c[12:18], c[18:24], c[24:30], c[30]
        pi = kp_x * (x_d - x) + kp_f * (lam_d - lam) + v_ff  # (5.6), (5.8), (5.9)
        pi = jnp.clip(pi, -self.v_max, self.v_max)
        J = tcp_jacobian(obs)
        qd = jnp.linalg.solve(J + 1e-9 * jnp.eye(6), pi)  # speedj
        q_ref = st.q_ref + qd * self.dt
        return q_ref, press, st._replace(q_ref=q_ref, k=st.k + 1)

    def time(self, st: PolicyState):
        """() float32 s, simulated time of the trial: k dt (the plants' own clocks differ: C
        MuJoCo sums float64 steps, MJX float32 ones, which drift by ~10 ms over 60 s)."""
        return st.k.astype(_F32) * jnp.asarray(self.dt, _F32)

    def stop(self, st: PolicyState, t_max: float) -> PolicyState:
        """Ends the trial (no more ticks: status IDLE) once ``time`` >= ``t_max`` s."""
        late = (self.time(st) >= t_max - 1e-6) & (st.status == RUNNING)
        return st._replace(status=jnp.where(late, IDLE, st.status).astype(jnp.int32))

    def step(self, obs: PlantObs, st: PolicyState, tick: bool | None = None):
        """One physics step of the policy: ``(ctrl (6,) servo reference, press N, state)``.

        The tree ticks at ``time(st)`` (= ``obs.t``) on every ``control_steps``-th call while it runs (host
        ``run_tree``), then the compliance controller (``InsertionPlant.step``) turns the
        command into the servo reference. ``tick``: None decides with ``lax.cond`` (the host
        path); True/False is the caller's static schedule, a traced bool its schedule inside a
        scan (the MJX rollout: the scan index, not batched, so the branch stays a branch under
        ``vmap``); the tick then applies only while the trees run.
        """
        x, lam, depth, st = self.observe(obs, st)
        run = st.status == RUNNING
        t = self.time(st)
        if tick is None:
            due = (st.k % self.control_steps == 0) & run
            st = jax.lax.cond(due, lambda s: self._tick(t, x, lam, depth, s), lambda s: s, st)
        elif isinstance(tick, bool):
            if tick:
                new = self._tick(t, x, lam, depth, st)
                st = jax.tree.map(lambda a, b: jnp.where(run, a, b), new, st)
        else:  # a traced flag the caller does not batch (a scan index): a real branch

            def ticked(s):
                new = self._tick(t, x, lam, depth, s)
                return jax.tree.map(lambda a, b: jnp.where(run, a, b), new, s)

            st = jax.lax.cond(tick, ticked, lambda s: s, st)
        return self._servo(obs, x, lam, st)

    def policy(self, obs: PlantObs, st: PolicyState):
        """``step(obs, st)`` with the tick schedule decided inside: pure; jit and vmap it."""
        return self.step(obs, st)

    def outcome(self, st: PolicyState) -> dict:
        """Per-trial outcome from the memory (``insertion_trial.run_trial``'s ``ok``/``time``):
        {phase: (ok, cumulative s)} for TRIAL_PHASES, plus inserted/removed/jams/misses."""
        mem = np.asarray(st.bb["mem"])
        t = dict(zip(PHASE_NAMES, MEM.get(mem, "ok_t"), strict=True))
        sv, sp = MEM.get(mem, "search_valid"), MEM.get(mem, "search_pending")
        t_search = sp if np.isfinite(sp) else sv
        inserted = bool(np.isfinite(t["PullTest"]))
        t_rem = t["PullTest"] if inserted else np.nan
        lock_t = np.nanmax([t["Lock"], t["PullTest"]]) if inserted else np.nan
        times = {"Meet": t["Meet"], "Search": t_search, "Embed": t["Embed"], "Lock": lock_t,
                 "Unlock": t["Unlock"] - t_rem, "Unplug": t["Extract"] - t_rem}  # fmt: skip
        ok = {name: bool(np.isfinite(v)) for name, v in times.items()}
        return {"ok": ok, "time": {n: float(v) for n, v in times.items()},
                "inserted": inserted, "removed": ok["Unplug"],
                "jams": int(MEM.get(mem, "jams")), "misses": int(MEM.get(mem, "n_miss"))}  # fmt: skip
