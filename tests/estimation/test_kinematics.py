"""Cassie leg FK from the menagerie arrays against MuJoCo's own kinematics and Jacobians."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from bttamp.estimation import LEGS, cassie_leg_chain, encoders_from_qpos, legs_kinematics
from bttamp.sim.assets import load_spec


@pytest.fixture(scope="module")
def cassie():
    spec = load_spec("agility_cassie")
    chains = {c: cassie_leg_chain(spec.compile(), contact=c) for c in ("heel", "center", "toe")}
    for c, ch in chains.items():  # MuJoCo sites at the chain's contact points
        for i, leg in enumerate(LEGS):
            spec.body(f"{leg}-foot").add_site(name=f"{leg}-{c}", pos=np.asarray(ch.tip[i], float))
    m = spec.compile()
    return m, mujoco.MjData(m), chains


def _random_pose(m, d, rng):
    d.qpos[:] = m.qpos0 + rng.uniform(-0.6, 0.6, m.nq)  # closures ignored: FK needs none
    d.qpos[3:7] /= np.linalg.norm(d.qpos[3:7])
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)


def test_fk_matches_mujoco_sites_and_jacobians(cassie):
    m, d, chains = cassie
    rng = np.random.default_rng(0)
    imu = m.site("imu").id
    fk = jax.jit(lambda ch, q: legs_kinematics(ch, q, jnp.eye(7)))
    for _ in range(5):
        _random_pose(m, d, rng)
        Ri, pi = d.site_xmat[imu].reshape(3, 3), d.site_xpos[imu]
        for name, ch in chains.items():
            q = jnp.asarray(encoders_from_qpos(ch, d.qpos), jnp.float32)
            pos, rot, cov, jac = (np.asarray(x) for x in fk(ch, q))
            for i, leg in enumerate(LEGS):
                sid = m.site(f"{leg}-{name}").id
                np.testing.assert_allclose(pos[i], Ri.T @ (d.site_xpos[sid] - pi), atol=2e-6)
                foot = d.xmat[m.body(f"{leg}-foot").id].reshape(3, 3)
                np.testing.assert_allclose(rot[i], Ri.T @ foot, atol=2e-6)
                # d(site - imu)/dq in the IMU frame with the pelvis fixed = MuJoCo's Jacobians.
                jp, jimu = np.zeros((3, m.nv)), np.zeros((3, m.nv))
                mujoco.mj_jacSite(m, d, jp, None, sid)
                mujoco.mj_jacSite(m, d, jimu, None, imu)
                dofs = m.jnt_dofadr[
                    [
                        m.joint(f"{leg}-{j}").id
                        for j in (
                            "hip-roll",
                            "hip-yaw",
                            "hip-pitch",
                            "knee",
                            "shin",
                            "tarsus",
                            "foot",
                        )
                    ]
                ]
                np.testing.assert_allclose(jac[i], Ri.T @ (jp - jimu)[:, dofs], atol=2e-5)
                np.testing.assert_allclose(cov[i], jac[i] @ jac[i].T, rtol=1e-5, atol=1e-9)


def test_contact_points_are_capsule_ends(cassie):
    _, _, chains = cassie
    toe, heel, mid = (np.asarray(chains[c].tip) for c in ("toe", "heel", "center"))
    np.testing.assert_allclose((toe + heel) / 2, mid, atol=1e-7)
    np.testing.assert_allclose(np.linalg.norm(toe - heel, axis=-1), 2 * 0.08, atol=1e-4)


def test_bad_names_are_errors():
    m = load_spec("agility_cassie").compile()
    with pytest.raises(ValueError, match="contact must be one of"):
        cassie_leg_chain(m, contact="ankle")
    with pytest.raises(ValueError, match="no site 'vn100'"):
        cassie_leg_chain(m, site="vn100")
