"""Closed-loop MJX walking on CPU: PD on virtual constraints with ALIP footsteps."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from mujoco import mjx

from bttamp.control import WalkCommand, WalkingConfig, make_walking_controller
from bttamp.control._loop import home_data, simulate
from bttamp.sim.cassie_model import build_model

pytestmark = [pytest.mark.timeout(600), pytest.mark.slow]
SPEED, SECONDS, TICKS_PER_RECORD = 0.5, 3.0, 40


@pytest.fixture(scope="module")
def pd_alip_log():
    model = build_model()
    mx = mjx.put_model(model)
    ctl = make_walking_controller(model, mx, WalkingConfig(law="pd"), model.opt.timestep)
    d0 = home_data(model, mx)

    def command(t, v):  # 1 s ramp from standing
        return WalkCommand(jnp.array([jnp.minimum(t, 1.0) * v, 0.0]), jnp.zeros(()))

    n = int(SECONDS / (TICKS_PER_RECORD * model.opt.timestep))
    run = jax.jit(lambda v: simulate(mx, ctl, d0, ctl.init(d0), command, v, n, TICKS_PER_RECORD))
    _, log = run(SPEED)
    return model, jax.tree.map(np.asarray, log)


def test_pd_alip_walks_without_falling_at_commanded_speed(pd_alip_log):
    _, log = pd_alip_log
    assert log.ok.all() and (log.pelvis_height > 0.7).all()
    late = log.time > 2.0
    assert abs(log.com_vel[late, 0].mean() - SPEED) < 0.15
    assert log.step_count[-1] >= 6


def test_motor_torques_respect_limits(pd_alip_log):
    model, log = pd_alip_log
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    assert (log.torque >= lo - 1e-6).all() and (log.torque <= hi + 1e-6).all()
    # Saturation counts are monotone tick counters.
    assert (np.diff(log.sat_count, axis=0) >= 0).all()
