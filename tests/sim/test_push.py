"""PushWrapper semantics on a point-mass stand-in, and the push sweep's trial bookkeeping.

The wrapper only needs ``com``, ``dt``, ``index`` and the ``CassieSim`` fields it reads, so a
point mass in pure JAX (whose CoM velocity, like MuJoCo's ``cvel``, is that of the last step's
start) checks it against closed forms without an MJX compile; ``tests/sim/test_cassie.py``
checks the same pushes on the MJX Cassie.
"""

import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import Env, State
from flax import struct

from bttamp.sim.push import IMPULSE, VELOCITY, Push, PushWrapper

DT, MASS, STEP_S = 0.01, 31.0, 0.4


@struct.dataclass
class _Data:
    qpos: jax.Array  # (3,) m
    qvel: jax.Array  # (6,) m/s, rad/s
    xfrc_applied: jax.Array  # (1, 6) N, N m
    kin_vel: jax.Array  # (3,) CoM velocity as of the last step's start (MuJoCo's cvel lag)


@struct.dataclass
class _Gait:
    phase: jax.Array
    step_count: jax.Array
    step_start: jax.Array


@struct.dataclass
class _Sim:
    data: _Data
    time: jax.Array
    gait: _Gait


class PointMass(Env):
    """A free point mass with a clock gait: step k spans [k, k + 1) STEP_S, phase within it."""

    def __init__(self):
        self.index = types.SimpleNamespace(total_mass=MASS, pelvis=0)
        self.dt = DT
        self.com_calls = 0  # counted at trace time

    def com(self, sim):
        self.com_calls += 1
        return sim.data.qpos, sim.data.kin_vel

    def _gait(self, t):
        k = jnp.floor(t / STEP_S)
        return _Gait(jnp.mod(t, STEP_S) / STEP_S, k.astype(jnp.int32), k * STEP_S)

    def reset(self, rng):
        v0 = jax.random.normal(rng, (3,))
        data = _Data(jnp.zeros(3), jnp.concatenate([v0, jnp.zeros(3)]), jnp.zeros((1, 6)), v0)
        t = jnp.zeros(())
        return State(_Sim(data, t, self._gait(t)), jnp.zeros(1), jnp.zeros(()), jnp.zeros(()))

    def step(self, state, action):
        sim = state.pipeline_state
        d = sim.data
        v = d.qvel[:3]
        v_new = v + DT * d.xfrc_applied[0, :3] / MASS
        d = d.replace(qpos=d.qpos + DT * v_new, qvel=d.qvel.at[:3].set(v_new), kin_vel=v)
        t = sim.time + DT
        return state.replace(pipeline_state=_Sim(d, t, self._gait(t)))

    observation_size = 1
    action_size = 1
    backend = "none"


def _run(push, steps, seed=0):
    inner = PointMass()
    env = PushWrapper(inner)
    state = env.reset(jax.random.PRNGKey(seed), push)
    step = jax.jit(env.step)
    states = [state]
    for _ in range(steps):
        states.append(step(states[-1], jnp.zeros(1)))
    return inner, states


def test_com_velocity_is_computed_once_per_step_and_carried_exactly():
    push = Push.make(direction=0.4, magnitude=0.3, kind=VELOCITY, trigger_phase=0.5, trigger_step=1)
    inner, states = _run(push, 70)
    assert inner.com_calls == 2  # one at reset, one in the (single) trace of step
    for s in states:  # the carried value is what recomputing it from the state would give
        np.testing.assert_array_equal(s.info["push"].com_vel, s.pipeline_state.data.kin_vel)


def test_velocity_push_at_a_phase_starts_on_time_and_adds_exactly_dv():
    push = Push.make(
        direction=2.0, magnitude=0.3, kind=VELOCITY, trigger_phase=0.37, trigger_step=1
    )
    _, states = _run(push, 70)
    ps = states[-1].info["push"]
    # The definition: the first control step whose state is in step 1 at phase >= 0.37.
    times = [float(s.pipeline_state.time) for s in states]
    first = next(
        i for i, s in enumerate(states)
        if int(s.pipeline_state.gait.step_count) == 1 and float(s.pipeline_state.gait.phase) >= 0.37
    )  # fmt: skip
    np.testing.assert_allclose(float(ps.start_time), times[first], atol=1e-6)
    assert abs(times[first] - (STEP_S + 0.37 * STEP_S)) <= DT + 1e-6
    dv = 0.3 * np.array([np.cos(2.0), np.sin(2.0), 0.0])
    np.testing.assert_allclose(ps.vel_before, states[first].pipeline_state.data.kin_vel, atol=1e-7)
    np.testing.assert_allclose(ps.delta_v, dv, atol=1e-6)
    # The jump is in qvel at once; the lagging CoM velocity shows it one step later.
    np.testing.assert_allclose(
        states[first + 2].pipeline_state.data.kin_vel, ps.vel_before + dv, atol=1e-6
    )


def test_phase_of_an_own_step_duration_triggers_at_that_fraction_of_it():
    """With Push.step_duration = 0.25 s the phase is time since touch-down over 0.25 s."""
    push = Push.make(magnitude=0.2, trigger_phase=0.6, trigger_step=2, step_duration=0.25)
    _, states = _run(push, 120)
    start = float(states[-1].info["push"].start_time)
    # First control-step state with t - 2 STEP_S >= 0.6 * 0.25 s (the env's own phase would
    # put it at 0.6 * STEP_S).
    assert 2 * STEP_S + 0.15 - 1e-6 <= start <= 2 * STEP_S + 0.15 + DT + 1e-6


def test_impulse_push_measures_the_force_integral_over_its_duration():
    push = Push.make(direction=-1.2, magnitude=0.5, kind=IMPULSE, trigger_time=0.05, duration=0.1)
    _, states = _run(push, 30, seed=3)
    ps = states[-1].info["push"]
    assert bool(ps.measured)
    forced = [bool(np.any(s.pipeline_state.data.xfrc_applied != 0)) for s in states[1:]]
    assert sum(forced) == round(0.1 / DT)  # exactly T / dt control steps carry the force
    np.testing.assert_allclose(
        ps.delta_v, 0.5 * np.array([np.cos(-1.2), np.sin(-1.2), 0]), atol=1e-5
    )


def test_sweep_points_draw_reproducible_uniform_phases_per_trial():
    from bttamp.experiments.push_demo import Config, sweep_points

    cfg = Config(phase_sampling="uniform", n_phases=16, seeds=2, directions_deg=[90, 270],
                 magnitudes=[0.3])  # fmt: skip
    p = sweep_points(cfg)
    assert len(p["phase"]) == 64 and len(set(p["phase"])) == 64 and len(set(p["seed"])) == 64
    assert np.all((p["phase"] >= 0) & (np.float32(p["phase"]) < 1))
    np.testing.assert_array_equal(p["phase"], sweep_points(cfg)["phase"])
    other = sweep_points(cfg.model_copy(update={"phase_seed": 1}))["phase"]
    assert not np.array_equal(other, p["phase"])
    sides = sweep_points(cfg.model_copy(update={"trigger_steps": [6, 7]}))
    assert len(sides["phase"]) == len(set(sides["seed"])) == 128
    for d in (90, 270):  # each direction pushes n_phases x seeds times in each trigger step
        m = sides["direction_deg"] == d
        np.testing.assert_array_equal(np.bincount(sides["trigger_step"][m])[6:], [32, 32])
    g = sweep_points(Config(phases=[0.1, 0.6], seeds=3))
    np.testing.assert_array_equal(g["phase"], np.asarray([0.1, 0.6])[g["phase_slot"]])


def test_phase_bins_binned_mean_and_speed_recovery_against_their_definitions():
    from bttamp.experiments.push_demo import Config, binned_mean, phase_bins, speed_recovery

    cfg = Config(phase_sampling="uniform", speed=0.5, recovery_window=1.0)
    phase = np.random.default_rng(0).uniform(0, 1, 200)
    labels, rows = phase_bins(cfg, phase)
    np.testing.assert_array_equal(rows, np.floor(phase * 10).astype(int))
    np.testing.assert_allclose(labels, np.arange(10) / 10 + 0.05)
    cols = np.arange(200) % 3
    vals = np.random.default_rng(1).normal(size=200)
    got = binned_mean(vals, rows, cols, 11, 3)
    for i in range(11):
        for j in range(3):
            m = (rows == i) & (cols == j)
            assert np.isnan(got[i, j]) if not m.any() else np.isclose(got[i, j], vals[m].mean())
    # 3 s at 20 ms; over the last 1 s a whole number of 0.25 s sways averages to the offset.
    t = 0.02 * np.arange(1, 151)
    vel = np.stack([0.45 + 0.1 * np.sin(2 * np.pi * t / 0.25), 0.03 + 0.2 * np.cos(2 * np.pi * t / 0.5),
                    0 * t], axis=-1)[None]  # fmt: skip
    r = speed_recovery(cfg, vel, 0.02, np.array([0.5]))
    np.testing.assert_allclose([r["vx_last"][0], r["vy_last"][0]], [0.45, 0.03], atol=1e-9)
    np.testing.assert_allclose(r["speed_error_last"][0], np.hypot(0.05, 0.03), atol=1e-9)


def test_walking_push_env_clock_uses_the_controllers_step_time():
    from bttamp.control import WalkingConfig
    from bttamp.experiments.push_demo import Config, step_period

    wc = WalkingConfig()
    for v in (0.0, 0.5, 1.0):
        expect = np.clip(wc.step_period + wc.step_period_slope * v, 0.25, 0.5)
        assert step_period(Config(controller="walking", speed=v)) == pytest.approx(expect)


def test_walking_sweep_plots_and_metrics_from_a_synthetic_table():
    """Every figure is drawn (one set per speed) and the counts match the table."""
    import matplotlib.pyplot as plt

    from bttamp.experiments.push_demo import Config, _plots, _walking_metrics, sweep_points

    cfg = Config(controller="walking", phase_sampling="uniform", n_phases=4, seeds=1,
                 directions_deg=[90, 270], magnitudes=[0.3], speeds=[0.0, 0.5])  # fmt: skip
    table = sweep_points(cfg)
    n = len(table["phase"])
    fall = np.where(table["direction_deg"] == 270, 1.5, np.nan)
    table.update(
        fall_time=fall, push_time=np.full(n, 2.0), com_travel=np.zeros(n), follow_s=np.full(n, 4.0),
        recovered=np.isnan(fall) & (table["phase_slot"] > 0), speed_error_last=np.full(n, 0.05),
        push_side=np.where(table["direction_deg"] == 270, 1, 0),
    )  # fmt: skip
    saved = []

    def save_figure(name, fig):
        saved.append(name)
        plt.close(fig)

    pos = np.zeros((n, 5))
    _plots(cfg, types.SimpleNamespace(save_figure=save_figure), table, pos, pos)
    for v in ("_v0", "_v0p5"):
        for name in ("survival_heatmap", "survival_phase_direction", "recovery_phase_direction",
                     "recovery_heatmap", "com_travel_heatmap", "time_to_fall_polar",
                     "survival_phase_side", "recovery_phase_side"):  # fmt: skip
            assert name + v in saved
    m = _walking_metrics(cfg, table)
    assert m["survival"]["k"] == n // 2 and m["recovery"]["k"] == 6  # 2 speeds x 3 slots
    assert m["by_direction_deg"]["270"]["survived"]["k"] == 0
    assert m["by_push_side"]["toward_swing_foot"]["survived"] == {
        "n": 8, "k": 8, "rate": 1.0, "wilson95": [pytest.approx(0.676, abs=1e-3), 1.0]
    }  # fmt: skip
