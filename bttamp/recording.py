"""rerun recordings of MuJoCo/MJX rollouts: body poses as time columns, replayable offline."""

from __future__ import annotations

import pathlib

import mujoco
import numpy as np

__all__ = ["record_rollout"]


def _body_poses(model: mujoco.MjModel, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World positions (T, nbody, 3) and quaternions wxyz (T, nbody, 4) from a qpos trace."""
    data = mujoco.MjData(model)
    pos = np.empty((len(qpos), model.nbody, 3))
    quat = np.empty((len(qpos), model.nbody, 4))
    for t, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        pos[t], quat[t] = data.xpos, data.xquat
    return pos, quat


def _log_geometry(rr, rec, model: mujoco.MjModel, body: int, path: str) -> None:
    """Static primitive shapes of one body (boxes, spheres, capsules), in its frame."""
    for g in np.flatnonzero(model.geom_bodyid == body):
        kind, size = model.geom_type[g], model.geom_size[g]
        pos, quat = model.geom_pos[g], model.geom_quat[g]
        xform = rr.Transform3D(
            translation=pos, quaternion=rr.Quaternion(xyzw=np.r_[quat[1:], quat[:1]])
        )
        rec.log(f"{path}/geom{g}", xform, static=True)
        if kind == mujoco.mjtGeom.mjGEOM_BOX:
            rec.log(f"{path}/geom{g}", rr.Boxes3D(half_sizes=[size]), static=True)
        elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            rec.log(f"{path}/geom{g}", rr.Ellipsoids3D(half_sizes=[[size[0]] * 3]), static=True)
        elif kind in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
            # rerun capsules run along +z, as MuJoCo's; translate to centre the segment.
            rec.log(f"{path}/geom{g}", rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]],
                    translations=[[0, 0, -size[1]]]), static=True)  # fmt: skip


def record_rollout(path: str | pathlib.Path, model: mujoco.MjModel, qpos: np.ndarray,
                   dt: float, name: str = "robot") -> pathlib.Path:  # fmt: skip
    """Writes a rerun ``.rrd`` file of one rollout.

    Args:
      path: output file.
      model: the C MuJoCo model the rollout used.
      qpos: (T, nq) positions, one row per recorded sample.
      dt: seconds between samples.

    Every body's pose is sent as a column over the ``sim_time`` timeline; collision
    primitives are logged once as static children, and the body origins as points.
    """
    import rerun as rr

    qpos = np.asarray(qpos, np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != model.nq:
        raise ValueError(f"qpos must be (T, nq={model.nq}), got {qpos.shape}")
    path = pathlib.Path(path)
    rec = rr.RecordingStream("bttamp")
    rec.save(str(path))
    pos, quat = _body_poses(model, qpos)
    times = rr.TimeColumn("sim_time", duration=np.arange(len(qpos)) * dt)
    for b in range(1, model.nbody):
        entity = f"{name}/{model.body(b).name or f'body{b}'}"
        rec.send_columns(entity, indexes=[times], columns=rr.Transform3D.columns(
            translation=pos[:, b], quaternion=np.c_[quat[:, b, 1:], quat[:, b, :1]]))  # fmt: skip
        _log_geometry(rr, rec, model, b, entity)
    rec.flush()
    rec.disconnect()
    return path
