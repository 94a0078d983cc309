"""The JAX insertion policy on two plants: the C-MuJoCo bench (host) and the MJX bench (batched).

One ``InsertionPolicy`` (``insertion_jax``) drives

- ``run_host``: one trial on the C-MuJoCo ``InsertionBench``, ``mujoco.mj_step`` between jitted
  policy calls (one call per physics step, the tree ticking every ``control_steps``);
- ``MjxBatch``: the trials of one connector variant as one MJX rollout, ``vmap`` over trials
  (the true port pose, i.e. the panel body's pose, is the only model field that differs) inside
  a ``lax.scan`` over control periods (one tick, then ``control_steps`` physics steps), chunks
  of scans under a ``lax.while_loop`` that stops when every trial's trees have ended.

Variants of a category have different geom counts (a DB-50 has more pins than a DE-9), so one
MJX model cannot hold them; a category's trials run as one batch per variant.

``trial_params`` builds the per-trial numbers from the same schema entry as the host phases
(``connector_entry`` -> ``params_from_entry``, ``pull_travel``).
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from bttamp.bt import FAILURE, RUNNING, SUCCESS
from bttamp.manipulation.skills.insertion_contact import (
    connector_entry,
    params_from_entry,
    pull_travel,
)
from bttamp.manipulation.skills.insertion_jax import PHASE_NAMES, InsertionPolicy, PlantObs
from bttamp.manipulation.skills.insertion_world import JOINTS, make_bench, mouth_height

__all__ = ["MjxBatch", "c_obs", "run_host", "trial_params"]


def trial_params(policy: InsertionPolicy, g, phase=None):
    """(ConnectorParams, conn vector) of connector variant ``g`` for ``policy``."""
    p = params_from_entry(connector_entry(g), phase, travel=pull_travel(g))
    return p, policy.conn(p, mouth_height(g))


def _ids(bench):
    m = bench.model
    return np.array([m.joint(j).id for j in JOINTS])


def c_obs(bench, jids=None) -> PlantObs:
    """``PlantObs`` of a C-MuJoCo bench (the kinematics and sensors of its last step)."""
    d = bench.data
    jids = _ids(bench) if jids is None else jids
    return PlantObs(np.float32(d.time), d.site_xpos[bench.tip].astype(np.float32),
                    d.site_xmat[bench.tip].reshape(3, 3).astype(np.float32),
                    d.sensordata[bench.ft_adr].astype(np.float32),
                    d.xaxis[jids].astype(np.float32), d.xanchor[jids].astype(np.float32))  # fmt: skip


def run_host(policy: InsertionPolicy, g, port_pose, phase=None, t_max: float | None = None,
             events: list | None = None):  # fmt: skip
    """One Insert + Unplug trial of variant ``g`` with the true port at ``port_pose`` (6,) on
    the C-MuJoCo bench, the JAX policy jitted. Returns (outcome dict of
    ``InsertionPolicy.outcome``, final ``PolicyState``, wall s). ``events``: a list that gets
    (t, phase, SUCCESS?) of every leaf that completed in a tick (the host phases' log)."""
    _, conn = trial_params(policy, g, phase)
    bench = make_bench(g, np.asarray(port_pose, float))
    jids = _ids(bench)
    st = policy.init(conn, c_obs(bench, jids), bench.q_ref)
    t_max = 2 * policy.timeout + 1.0 if t_max is None else t_max
    f = policy.jit_policy
    leaves = [n for n in policy.tree.nodes if n.type in PHASE_NAMES]
    t0 = time.perf_counter()
    while True:
        st = policy.jit_stop(st, float(t_max)) if int(st.k) % policy.control_steps == 0 else st
        ctrl, press, st = f(c_obs(bench, jids), st)
        if int(st.k) % policy.control_steps == 1:
            if events is not None:
                s = np.asarray(st.bt.status)
                events += [(bench.time, n.type, s[n.index] == SUCCESS) for n in leaves
                           if s[n.index] in (SUCCESS, FAILURE)]  # fmt: skip
            if int(st.status) != RUNNING:
                break
        bench.q_ref = np.asarray(ctrl, float)
        bench.press_tab(float(press))
        bench.step()
    return policy.outcome(st), st, time.perf_counter() - t0


class MjxBatch:
    """The trials of one connector variant ``g`` as one batched MJX rollout.

    Args:
      policy: ``InsertionPolicy``.
      g: connector variant; port_poses: (B, 6) true port poses (hole frame, m / rad).
      phase: ``PhaseParams`` overrides (as the host); chunk: control periods per scan.
    """

    def __init__(self, policy: InsertionPolicy, g, port_poses, phase=None, chunk: int = 100):
        from mujoco import mjx

        self.policy, self.g, self.chunk = policy, g, chunk
        port_poses = np.asarray(port_poses, float)
        benches = [make_bench(g, pp) for pp in port_poses]
        b0 = benches[0]
        self.model = b0.model
        self.mx = mjx.put_model(self.model)
        panel = self.model.body("panel").id
        self.body_pos = jnp.asarray(np.stack([b.model.body_pos for b in benches]))
        self.body_quat = jnp.asarray(np.stack([b.model.body_quat for b in benches]))
        assert all(np.allclose(b.model.body_pos[panel + 1 :], b0.model.body_pos[panel + 1 :])
                   for b in benches)  # fmt: skip
        ds = [mjx.put_data(b.model, b.data) for b in benches]
        self.d0 = jax.tree.map(lambda *a: jnp.stack(a), *ds)
        _, conn = trial_params(policy, g, phase)
        jids = _ids(b0)
        self.jids, self.tip, self.ft_adr, self.act = jids, b0.tip, b0.ft_adr, b0.act
        self.tab, self.plug, self.press = b0.tab, b0.plug, b0.press
        sts = [policy.init(conn, c_obs(b, jids), b.q_ref) for b in benches]
        self.st0 = jax.tree.map(lambda *a: jnp.stack(a), *sts)
        self.batch = len(benches)
        self._run = jax.jit(self._rollout, static_argnums=(2,))
        self._exe = None

    def _obs(self, d) -> PlantObs:
        return PlantObs(d.time, d.site_xpos[self.tip], d.site_xmat[self.tip], d.sensordata[self.ft_adr],
                        d.xaxis[self.jids], d.xanchor[self.jids])  # fmt: skip

    def _xfrc(self, d, force):
        """``InsertionBench.press_tab`` in JAX: the finger on the RJ45 tab keypoint."""
        x = jnp.zeros_like(d.xfrc_applied)
        if self.tab < 0:
            return x
        R = d.xmat[self.plug]
        f = -force * R[:, 1]
        p = d.site_xpos[self.press]
        for body, sign in ((self.tab, 1.0), (self.plug, -1.0)):
            tau = jnp.cross(p - d.xipos[body], sign * f)
            x = x.at[body].set(jnp.concatenate([sign * f, tau]))
        return jnp.where(force > 0, x, 0.0)

    def _phys(self, mx, d, st, tick):
        from mujoco import mjx

        ctrl, press, st = self.policy.step(self._obs(d), st, tick)
        d = d.replace(ctrl=d.ctrl.at[self.act].set(ctrl), xfrc_applied=self._xfrc(d, press))
        return mjx.step(mx, d), st

    def _period(self, mx, d, st, t_max):
        """One control period: ``control_steps`` physics steps, the tree ticking on the first
        (a ``lax.cond`` on the scan index: one copy of ``mjx.step`` and of the tick)."""
        st = self.policy.stop(st, t_max)
        steps = jnp.arange(self.policy.control_steps)
        body = lambda c, j: (self._phys(mx, *c, j == 0), None)  # noqa: E731
        return jax.lax.scan(body, (d, st), steps)[0]

    def _rollout(self, d, st, t_max: float):
        mx = self.mx
        axes = jax.tree.map(lambda _: None, mx)
        axes = axes.replace(body_pos=0, body_quat=0)
        mxb = mx.replace(body_pos=self.body_pos, body_quat=self.body_quat)
        period = jax.vmap(self._period, in_axes=(axes, 0, 0, None))

        def chunk(carry):
            d, st = carry
            return jax.lax.scan(lambda c, _: (period(mxb, *c, t_max), None), (d, st), None,
                                length=self.chunk)[0]  # fmt: skip

        def going(carry):
            st = carry[1]
            return jnp.any((st.status == RUNNING) & (self.policy.time(st) < t_max - 1e-6))

        return jax.lax.while_loop(going, chunk, (d, st))

    def compile(self, t_max: float | None = None) -> None:
        """Compiles the rollout (the first ``run`` would; this keeps its time apart)."""
        t_max = float(2 * self.policy.timeout + 1.0 if t_max is None else t_max)
        if self._exe is None or self._exe[0] != t_max:
            self._exe = (t_max, self._run.lower(self.d0, self.st0, t_max).compile())

    def run(self, t_max: float | None = None):
        """Rolls the batch out; returns (list of outcome dicts, final states, wall s)."""
        self.compile(t_max)
        t0 = time.perf_counter()
        d, st = self._exe[1](self.d0, self.st0)
        jax.block_until_ready(st.status)
        wall = time.perf_counter() - t0
        outs = [
            self.policy.outcome(jax.tree.map(lambda a, i=i: a[i], st)) for i in range(self.batch)
        ]
        return outs, st, wall
