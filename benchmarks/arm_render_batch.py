"""Wrist-camera RGB, depth and segmentation for a batch of arm states (offscreen, EGL).

A check that rendering works where the batched rollouts run (``MUJOCO_GL=egl``; on a GPU node
EGL renders on the GPU) and what it costs: ``--batch`` random arm configurations around home
(C MuJoCo kinematics), each rendered by ``sim.arm_render.WristCamera`` at ``--width`` x
``--height``. Per frame it checks the outputs are sane (depth finite and positive where a geom
is seen, at least one geom in the segmentation, RGB not blank) and reports frames per second
for RGB alone and for RGB + depth + segmentation. The scene is the arm with the tool rack off
(``tools=False, task=False``: no OpenCV needed for marker textures) plus a few boxes on the
table so the camera sees something.

MJX has no renderer of its own in this install (``mjx.render`` needs MuJoCo Warp), so the
frames come from the C renderer, one state after another.

Run: ``MUJOCO_GL=egl MENAGERIE_ROOT=/work/shared/menagerie .venv/bin/python
benchmarks/arm_render_batch.py --batch 8``; GPU: ``scripts/gpu_run.sh python3
benchmarks/arm_render_batch.py --batch 256``. Writes ``$OUT/arm_render_batch.json`` (else
``results/benchmarks/``).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import time
import warnings

import mujoco
import numpy as np

from bttamp.sim import arm_constants as K
from bttamp.sim.arm import ArmSceneConfig, make_arm_scene
from bttamp.sim.arm_render import WristCamera

BLOCKS = tuple(
    (f"block{i}", (0.03, 0.03, 0.03), (0.55 + 0.1 * (i % 3), -0.2 + 0.2 * (i // 3)), 0.2)
    for i in range(6)
)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=8)
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    args = p.parse_args()
    warnings.filterwarnings("ignore", "Attach conflict")
    sc = make_arm_scene(ArmSceneConfig(tools=False, task=False, blocks=BLOCKS))
    m, d = sc.model, sc.home_data()
    rng = np.random.default_rng(0)
    qs = K.HOME_Q + rng.uniform(-0.4, 0.4, size=(args.batch, 6))
    cam = WristCamera(m, K.CAMERA, args.width, args.height, fast=True)
    bad, t_rgb, t_all = [], 0.0, 0.0
    for i, q in enumerate(qs):
        d.qpos[sc.arm_qpos] = q
        mujoco.mj_kinematics(m, d)
        t = time.perf_counter()
        cam.capture(d, depth=False, seg=False)
        t_rgb += time.perf_counter() - t
        t = time.perf_counter()
        f = cam.capture(d)
        t_all += time.perf_counter() - t
        seen = f.segmentation >= 0
        ok = (f.rgb.std() > 1.0 and seen.any() and np.all(np.isfinite(f.depth[seen]))
              and np.all(f.depth[seen] > 0))  # fmt: skip
        if not ok:
            bad.append(i)
    cam.close()
    doc = dict(gl=os.environ.get("MUJOCO_GL", ""), batch=args.batch,
               size=[args.width, args.height], rgb_fps=args.batch / t_rgb,
               rgbds_fps=args.batch / t_all, bad_frames=bad)  # fmt: skip
    print(f"MUJOCO_GL={doc['gl']}: {args.batch} frames {args.width}x{args.height}: "
          f"RGB {doc['rgb_fps']:.1f} frames/s, RGB+depth+segmentation {doc['rgbds_fps']:.1f} "
          f"frames/s; bad frames {bad}")  # fmt: skip
    out = pathlib.Path(os.environ.get("OUT") or "results/benchmarks")
    out.mkdir(parents=True, exist_ok=True)
    (out / "arm_render_batch.json").write_text(json.dumps(doc, indent=1))


if __name__ == "__main__":
    main()
