"""Online perception updates into the metric store (thesis section 5.3.2: the tool-rack pose is
found from a fiducial and pushed to the database at run time).

Poses are (position (3,) m, quaternion (4,) w, x, y, z). The rack pose in the world is

    T_world_rack = T_world_camera * T_camera_tag * T_tag_rack

with T_camera_tag the detected fiducial and T_tag_rack the fixed mounting of the tag on the rack.
"""

import numpy as np

from bttamp.manipulation.knowledge._metric import AbstractMetricStore, MetricRecord, pose_value


def quat_mul(a, b) -> np.ndarray:
    """Hamilton product of quaternions (w, x, y, z), shapes (4,) -> (4,)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def quat_rotate(q, v) -> np.ndarray:
    """Rotates vector v (3,) by unit quaternion q (4,)."""
    qv = quat_mul(quat_mul(q, np.r_[0.0, v]), np.array([q[0], -q[1], -q[2], -q[3]]))
    return qv[1:]


def compose(a: tuple, b: tuple) -> tuple[np.ndarray, np.ndarray]:
    """Returns the pose a * b, each pose a (position (3,), quaternion (4,)) pair."""
    (pa, qa), (pb, qb) = a, b
    q = quat_mul(qa, qb)
    return np.asarray(pa, float) + quat_rotate(qa, np.asarray(pb, float)), q / np.linalg.norm(q)


def push_fiducial_pose(
    store: AbstractMetricStore,
    name: str,
    camera_in_world: tuple,
    tag_in_camera: tuple,
    *,
    stamp: float,
    object_in_tag: tuple = ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)),
) -> MetricRecord:
    """Writes the world pose of `name` seen through a fiducial as a new version in `store`.

    Args:
      store: the metric store.
      name: logical name of the object carrying the tag (e.g. the tool rack).
      camera_in_world, tag_in_camera, object_in_tag: poses (position m, quaternion).
      stamp: s, the image's time stamp.

    Returns:
      The record written (a new version if `name` existed).
    """
    p, q = compose(compose(camera_in_world, tag_in_camera), object_in_tag)
    return store.upsert(name, "pose", pose_value(p, q), stamp=stamp, frame="world")
