"""Fiducial markers (OpenCV ArUco) as textured boxes in an MjSpec.

The marker image comes from OpenCV's own dictionary, so a detector reading the rendered image
decodes the id it was given. The texture maps onto the box's top (+z) face; the marker's frame
is the box's top-face centre, x to the right of the printed marker and y up the image, so the
marker's corners are at (+-s/2, +-s/2, 0) in that frame, matching OpenCV's ArUco convention
(corner 0 top-left = (-s/2, +s/2, 0)).
"""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["add_marker", "marker_image"]

_CELL_PX = 12  # texture pixels per marker cell
_QUIET = 1  # white cells of quiet zone around the marker


def marker_image(dictionary: str, marker_id: int) -> tuple[np.ndarray, int]:
    """Returns ((P, P, 3) uint8 RGB texture with a white quiet zone, cells across the marker)."""
    import cv2  # opencv-contrib-python-headless (the lead pins the version)

    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    cells = d.markerSize + 2  # data bits plus the black border
    img = cv2.aruco.generateImageMarker(d, marker_id, cells * _CELL_PX, borderBits=1)
    q = _QUIET * _CELL_PX
    pad = np.full((img.shape[0] + 2 * q,) * 2, 255, np.uint8)
    pad[q:-q, q:-q] = img
    return np.repeat(pad[:, :, None], 3, axis=2), cells


def add_marker(
    spec: mujoco.MjSpec,
    body: mujoco.MjsBody,
    name: str,
    dictionary: str,
    marker_id: int,
    size: float,
    pos,
    quat=(1, 0, 0, 0),
) -> mujoco.MjsGeom:
    """Adds a visual marker box to ``body`` and a site ``name`` at the marker frame.

    Args:
      spec: the spec (owns the texture and material).
      body: body to attach to.
      name: marker name (texture, material, geom and site share it).
      dictionary: OpenCV ArUco dictionary name, e.g. ``"DICT_4X4_50"``.
      marker_id: id in that dictionary.
      size: side of the black square, m.
      pos, quat: marker frame (top-face centre) in ``body``.
    """
    rgb, cells = marker_image(dictionary, marker_id)
    tex = spec.add_texture(
        name=name, type=mujoco.mjtTexture.mjTEXTURE_2D, width=rgb.shape[1], height=rgb.shape[0]
    )
    tex.nchannel = 3
    tex.data = rgb.tobytes()
    mat = spec.add_material(name=name)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = name
    half = 0.5 * size * (cells + 2 * _QUIET) / cells  # the quiet zone is part of the box
    thick = 5e-4
    offset = np.zeros(3)
    mujoco.mju_rotVecQuat(offset, np.array([0.0, 0.0, -thick]), np.asarray(quat, float))
    geom = body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[half, half, thick],
        pos=list(np.asarray(pos, float) + offset),
        quat=list(quat),
        material=name,
        rgba=[1, 1, 1, 1],
        contype=0,
        conaffinity=0,
        group=1,
    )
    body.add_site(name=name, size=[0.003, 0, 0], group=4, pos=list(pos), quat=list(quat))
    return geom
