"""Fiducial (ArUco) detection and marker pose from rendered images (OpenCV).

Used by Visual Servo and by "Add Frame" for the tool rack (thesis §5.3.1: the rack was located
with an AprilTag and pushed to the database).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["MarkerDetection", "detect_markers"]


class MarkerDetection(NamedTuple):
    """One detected marker. corners: (4, 2) px (OpenCV order); T_cam_marker: (4, 4) pose of
    the marker frame in the OpenCV camera frame (x right, y down, z forward), m."""

    marker_id: int
    corners: np.ndarray
    T_cam_marker: np.ndarray


def detect_markers(rgb: np.ndarray, K: np.ndarray, size: float, dictionary: str) -> list:
    """Detects ArUco markers in an (H, W, 3) uint8 RGB image and estimates their poses.

    Args:
      rgb: image.
      K: (3, 3) camera matrix (``arm_render.camera_matrix``); no distortion.
      size: marker side length, m.
      dictionary: OpenCV dictionary name, e.g. ``"DICT_4X4_50"``.

    Returns:
      list of ``MarkerDetection`` (empty when none is seen).
    """
    import cv2

    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    corners, ids, _ = cv2.aruco.ArucoDetector(d, params).detectMarkers(gray)
    if ids is None:
        return []
    h = 0.5 * size
    obj = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], np.float64)
    out = []
    for c, i in zip(corners, ids.ravel(), strict=True):
        ok, rvec, tvec = cv2.solvePnP(obj, c.reshape(4, 2).astype(np.float64), K, None,
                                      flags=cv2.SOLVEPNP_IPPE_SQUARE)  # fmt: skip
        if not ok:
            continue
        T = np.eye(4)
        T[:3, :3] = cv2.Rodrigues(rvec)[0]
        T[:3, 3] = tvec.ravel()
        out.append(MarkerDetection(int(i), c.reshape(4, 2), T))
    return out
