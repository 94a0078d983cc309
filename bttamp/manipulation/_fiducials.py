"""Fiducial (ArUco) detection and marker pose from rendered images (OpenCV).

Used by Visual Servo and by "Add Frame" for the tool rack (thesis §5.3.1: the rack was located
with an AprilTag and pushed to the database).

Corner accuracy decides the pose: the depth error of a PnP pose is Z times the relative error
of the marker's image size. Measured on the wrist camera (320 x 240, 0.15-0.4 m, views tilted up
to 15 deg; CPU here): OpenCV's ``CORNER_REFINE_SUBPIX`` (``cornerSubPix``, made for chessboard
saddles) pulls the convex corner of an antialiased, mip-mapped square 0.1-0.25 px inward, a
systematic 0.5-0.9 % shrink of the marker and 1.4-3.3 mm of depth error at 0.3-0.4 m, while the
principal point and focal length are exact (mean corner offset < 0.01 px at the image centre).
``CONTOUR`` and ``APRILTAG`` refinement are worse (0.4-0.7 px RMS). ``refine_edges`` instead
locates each of the four sides where the intensity crosses halfway between the black border and
the white quiet zone (a box-filter antialiased step crosses 50 % exactly at the edge, whatever
its blur), fits a line through them and intersects neighbouring lines: corner RMS 0.02-0.05 px.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["MarkerDetection", "detect_markers", "refine_edges"]


class MarkerDetection(NamedTuple):
    """One detected marker. corners: (4, 2) px (OpenCV order); T_cam_marker: (4, 4) pose of
    the marker frame in the OpenCV camera frame (x right, y down, z forward), m."""

    marker_id: int
    corners: np.ndarray
    T_cam_marker: np.ndarray


def _bilinear(img: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Bilinear samples of a float (H, W) image at (..., 2) points (x, y) px, pixel centres at
    integers; points outside are clamped to the border."""
    h, w = img.shape
    x = np.clip(pts[..., 0], 0.0, w - 1.001)
    y = np.clip(pts[..., 1], 0.0, h - 1.001)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    a, b = img[y0, x0], img[y0, x0 + 1]
    c, d = img[y0 + 1, x0], img[y0 + 1, x0 + 1]
    return (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy


def _edge_points(img, p, q, cells, step=0.1):
    """Sub-pixel points (n, 2) where the side p -> q of a dark square on a light quiet zone
    crosses 50 % intensity; profiles run along the side's normal over +-0.45 of a cell."""
    t = q - p
    length = float(np.linalg.norm(t))
    t = t / length
    nrm = np.array([t[1], -t[0]])
    half = max(1.0, 0.45 * length / cells)  # stay inside the border cell and the quiet zone
    s = np.linspace(0.15, 0.85, max(6, int(0.7 * length)))[:, None] * length
    r = np.arange(-half, half + 1e-9, step)
    pts = p + s[:, :, None] * t + r[None, :, None] * nrm  # (n, m, 2)
    prof = _bilinear(img, pts)  # (n, m)
    if np.mean(prof[:, -1]) < np.mean(prof[:, 0]):  # the normal points into the dark square
        prof, r = prof[:, ::-1], -r[::-1]
    lo, hi = prof[:, :3].mean(1), prof[:, -3:].mean(1)
    level = 0.5 * (lo + hi)
    out = []
    for k in range(len(s)):
        above = np.nonzero(prof[k] >= level[k])[0]
        if hi[k] - lo[k] < 20.0 or len(above) == 0 or above[0] == 0:
            continue
        j = above[0]  # first sample at or above the level, going from dark to light
        a, b = prof[k, j - 1], prof[k, j]
        rr = r[j - 1] + (level[k] - a) / (b - a) * (r[j] - r[j - 1])
        out.append(p + s[k, 0] * t + rr * nrm)
    return np.array(out)


def _fit_line(pts):
    """(point, unit direction) of the total-least-squares line through (n, 2) points."""
    c = pts.mean(0)
    _, _, vt = np.linalg.svd(pts - c)
    return c, vt[0]


def _intersect(l1, l2):
    (c1, d1), (c2, d2) = l1, l2
    a = np.array([d1, -d2]).T
    ts = np.linalg.solve(a, c2 - c1)
    return c1 + ts[0] * d1


def refine_edges(gray: np.ndarray, corners: np.ndarray, cells: int) -> np.ndarray | None:
    """Corners (4, 2) px of a square marker refined from its four sides (module docstring).

    Args:
      gray: (H, W) uint8 or float image.
      corners: (4, 2) px initial corners in order around the square (OpenCV's).
      cells: cells across the marker including its black border (6 for a 4x4 dictionary).

    Returns:
      (4, 2) float64 refined corners, or None where a side has fewer than 4 edge points (the
      side is occluded or leaves the image).
    """
    img = np.asarray(gray, np.float64)
    c = np.asarray(corners, np.float64).reshape(4, 2)
    lines = []
    for i in range(4):
        pts = _edge_points(img, c[i], c[(i + 1) % 4], cells)
        if len(pts) < 4:
            return None
        lines.append(_fit_line(pts))
    # corner i is where side i-1 (corner i-1 -> i) meets side i (corner i -> i+1)
    return np.array([_intersect(lines[i - 1], lines[i]) for i in range(4)])


def detect_markers(
    rgb: np.ndarray, K: np.ndarray, size: float, dictionary: str, refine: str = "edges"
) -> list:
    """Detects ArUco markers in an (H, W, 3) uint8 RGB image and estimates their poses.

    Args:
      rgb: image.
      K: (3, 3) camera matrix (``arm_render.camera_matrix``); no distortion.
      size: marker side length, m.
      dictionary: OpenCV dictionary name, e.g. ``"DICT_4X4_50"``.
      refine: ``"edges"`` (``refine_edges`` after OpenCV's sub-pixel corners) or ``"subpix"``.

    Returns:
      list of ``MarkerDetection`` (empty when none is seen). The pose is IPPE_SQUARE's, then
      refined by Levenberg-Marquardt on the reprojection error of the four corners.
    """
    import cv2

    if refine not in ("edges", "subpix"):
        raise ValueError(f"detect_markers: refine={refine!r}; expected 'edges' or 'subpix'")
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
        c = c.reshape(4, 2).astype(np.float64)
        if refine == "edges":
            r = refine_edges(gray, c, d.markerSize + 2)
            if r is not None and np.max(np.abs(r - c)) < 2.0:
                c = r
        ok, rvec, tvec = cv2.solvePnP(obj, c, K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
        if not ok:
            continue
        rvec, tvec = cv2.solvePnPRefineLM(obj, c, K, None, rvec, tvec)
        T = np.eye(4)
        T[:3, :3] = cv2.Rodrigues(rvec)[0]
        T[:3, 3] = tvec.ravel()
        out.append(MarkerDetection(int(i), c, T))
    return out
