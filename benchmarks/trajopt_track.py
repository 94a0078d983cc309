"""Second refinement stage of the gait library (issue 12): every feasible primitive tracked in
batched MJX by the walking controller (``bttamp/trajopt/_tracking.py``; the definition of
"track" is in its docstring). Runs without casadi (GPU nodes): it loads that one file by path
instead of importing ``bttamp.trajopt``.

Input: ``track_inputs.npz`` written by the ``gait_library`` experiment (``track_inputs: true``;
host side, C MuJoCo: full-model start states, foot targets, durations, end keyframes).
Output (``$OUT`` if set, else ``results/gait_library_track/``): ``track_results.npz``
(``row`` library rows, ``tracked``, ``reason``, errors, end records of the *first* variant:
the one the experiment merges), ``track_variants.npz`` (the end records of every variant,
with ``start_phase`` / ``hip_offset`` per rollout) and ``track_metrics.json`` (counts per
variant, failure reasons, median errors, timings). Variants (``--start-phase`` x
``--hip-offset``) are tiled into one vmapped batch: one compile.

GPU (the lead; < 5 min on one H100 expected: 671 x 4 = 2684 rollouts of ~1800 ticks, about
10 s of stepping at the measured ~0.3 M env-steps/s with two controllers, plus 1-3 min of
compile; not run yet). Session-2 full library (671 re-checked primitives, ``swing_apex``
off; inputs regenerated with the session-4 keys), carry the npz:

  scripts/gpu_run.sh python3 benchmarks/trajopt_track.py \
      --inputs results/gait_library/s4_track/full_track_inputs.npz \
      --start-phase 0.5 --hip-offset 0.1 0 0.06 0.14

and the same with ``--inputs results/gait_library/<run>/track_inputs.npz`` for a library
solved with ``swing_apex`` on (the experiment writes that file). CPU here, a tiny batch:

  MENAGERIE_ROOT=/work/shared/menagerie OUT=/tmp/track .venv/bin/python \
      benchmarks/trajopt_track.py --inputs results/gait_library/s4_apex30/track_inputs.npz \
      --n 2 --start-phase 0.5 --hip-offset 0.1

(the inputs file is under the git-ignored results/: carry it to the GPU node). Merging the
result into a table (no solving: a new run folder with the old sweep copied in; the
session-2 sweep needs ``swing_apex=false``, the setting it was solved with):

  mkdir -p results/gait_library/full_track && \
    cp -r results/gait_library/full/sweep results/gait_library/full_track/
  .venv/bin/bttamp run configs/gait_library_full.yaml run=full_track swing_apex=false \
      track_results=PATH/track_results.npz

Direct tracking (session 5, ``--direct``: ``track_direct``, the primitive-tracking controller
of ``bttamp.control._primitive``; needs the stage points, ``ref_`` keys). Regenerate an
inputs file with them on the host (casadi side; ~34 CPU s for the 562 of full_s4):

  MENAGERIE_ROOT=/work/shared/menagerie .venv/bin/python benchmarks/trajopt_track.py \
      --regen results/gait_library/full_s4 --inputs results/gait_library_track/full_s4_inputs.npz

then, C MuJoCo plant on the CPU (28 primitives: 60-75 CPU s per variant incl. compile) or MJX
(``--plant mjx``, the GPU; command in /work/briefs/gpu_requests/trajtrack.txt):

  MENAGERIE_ROOT=/work/shared/menagerie .venv/bin/python benchmarks/trajopt_track.py --direct \
      --plant c --inputs results/gait_library_track/s4_apex30_inputs.npz \
      --variants '{"best": {"ankle_gain": 300, "accel_feedforward": 1.0, "liftoff": 0.05}}'

Session 6: the session-5 library (its inputs already have the stage points), batched MJX on
the CPU here in resumable batches (``--resume``: each batch's records under FOLDER/<variant>/,
a rerun skips them; one compile for every batch; the GPU command is in
/work/briefs/gpu_requests/s6_trajtrack.txt):

  OUT=results/gait_library_track/s6_mjx_full nice -n 10 .venv/bin/python \
      benchmarks/trajopt_track.py --direct --plant mjx \
      --inputs results/gait_library/full_s5_track/track_inputs.npz --batch 74 \
      --resume results/gait_library_track/s6_mjx_full/resume \
      --variants '{"direct": {"swing_path": "direct"}}'

CPU here: session 3, 2 primitives (load ~20), 130-140 CPU s, nearly all XLA compile; session
4, 1 primitive x 2 start phases 127 CPU s, 28 primitives 164 CPU s, 28 x 3 hip offsets 193
CPU s (load 25-37; results in the ``_tracking`` docstring).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import pathlib
import sys
import time

os.environ.setdefault("MENAGERIE_ROOT", "/work/shared/menagerie")
if "concurrency_optimized_scheduler" not in os.environ.get("XLA_FLAGS", ""):  # DESIGN.md:
    # the CPU deadlock of jit(vmap(scan(mjx.step))) at batch >= 64
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") +
                               " --xla_cpu_enable_concurrency_optimized_scheduler=false")  # fmt: skip
# a resumed run (--resume) reuses the compiled scan
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR",
                      str(pathlib.Path.home() / ".cache" / "bttamp" / "jax"))  # fmt: skip

import numpy as np  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _tracking():
    spec = importlib.util.spec_from_file_location(
        "bttamp_trajopt_tracking", ROOT / "bttamp" / "trajopt" / "_tracking.py"
    )
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def _regenerate(lib_dir: str, dst: str) -> None:
    """Host only (imports bttamp.trajopt, casadi): rewrites ``lib_dir``'s track_inputs.npz with
    the stage points (``ref_`` keys) that ``--direct`` needs, same rows, into ``dst``."""
    from bttamp.sim.cassie_model import build_model
    from bttamp.trajopt import cassie_to_model, load_library

    tr = _tracking()
    lib = load_library(pathlib.Path(lib_dir) / "gait_library.npz")
    with np.load(pathlib.Path(lib_dir) / "track_inputs.npz") as z:
        rows = z["row"]
    keep = np.zeros(len(lib.feasible), bool)
    keep[rows] = True
    joints = tuple(cassie_to_model().tree.joint_names)
    inputs = tr.tracking_inputs(lib, keep, build_model(), joints)
    pathlib.Path(dst).parent.mkdir(parents=True, exist_ok=True)
    np.savez(dst, **inputs)
    print(f"wrote {dst}: {len(rows)} primitives with stage points")


def _direct(a, inputs: dict, out: pathlib.Path) -> dict:
    """``--direct``: the primitive-tracking controller, one run per ``--variants`` entry."""
    import jax

    from bttamp.control import PrimitiveConfig

    tr = _tracking()
    variants = json.loads(a.variants)
    metrics = {"primitives": len(inputs["row"]), "plant": a.plant, "by_variant": {}}
    for j, (name, overrides) in enumerate(variants.items()):
        cfg = PrimitiveConfig(**{k: tuple(v) if isinstance(v, list) else v
                                 for k, v in overrides.items()})  # fmt: skip
        t0, c0 = time.perf_counter(), time.process_time()
        resume = pathlib.Path(a.resume) / name if a.resume else None
        end = tr.track_direct(inputs, config=cfg, plant=a.plant, batch=a.batch,
                              resume_dir=resume, progress=_progress if a.resume else None)  # fmt: skip
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        v = tr.track_verdict(end, inputs)
        np.savez(out / f"track_direct_{name}.npz", row=inputs["row"], **v,
                 **{f"end_{key}": val for key, val in end.items()})  # fmt: skip
        if j == 0:  # the first variant is the result that the experiment merges
            np.savez(out / "track_results.npz", row=inputs["row"], **v)
        med = lambda x: np.nanmedian(np.abs(x), axis=0).tolist()  # noqa: E731
        tol = [(v["pos_err"], (0.04, 0.02)), (v["vel_err"], (0.1, 0.12))]
        metrics["by_variant"][name] = {
            "config": overrides, "tracked": int(v["tracked"].sum()),
            "failed_by_reason": {r: int((v["reason"] == r).sum())
                                 for r in np.unique(v["reason"]) if r},
            "foot_err_median_m": float(np.nanmedian(v["foot_err"])),
            "pos_err_abs_median_m": med(v["pos_err"]), "vel_err_abs_median_mps": med(v["vel_err"]),
            "pos_err_median_m": np.nanmedian(v["pos_err"], 0).tolist(),
            "vel_err_median_mps": np.nanmedian(v["vel_err"], 0).tolist(),
            "inside_cell_pos_vel_xy": [int((np.abs(e[:, i]) <= t[i]).sum())
                                       for e, t in tol for i in (0, 1)],
            "td_time_err_median_s": float(np.nanmedian(end["td_time"] - inputs["durations"][:, 0])),
            "td_com_vel_err_median_mps": np.nanmedian(
                end["td_com_vel"][:, :2] - inputs["td_com_vel"][:, :2], axis=0).tolist(),
            "fell": int(end["fallen"].sum()), "wall_s": wall, "cpu_s": cpu,
        }  # fmt: skip
        print(name, json.dumps(metrics["by_variant"][name]), flush=True)
    metrics.update(device=str(jax.devices()[0]), inputs=str(a.inputs))
    (out / "track_direct_metrics.json").write_text(json.dumps(metrics, indent=1))
    return metrics


def _progress(done: int, total: int) -> None:
    print(f"  {done}/{total} ({time.process_time():.0f} CPU s)", flush=True)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--inputs", default="results/gait_library/full_s3/track_inputs.npz")
    ap.add_argument("--n", type=int, default=0, help="first n primitives only (0: all)")
    ap.add_argument("--batch", type=int, default=0, help="primitives per vmapped call (0: all)")
    ap.add_argument("--law", default="pd", choices=("pd", "passivity"))
    ap.add_argument(
        "--start-phase",
        type=float,
        nargs="+",
        default=[0.5],
        help="step phase(s) of the swing at the apex start; several: every "
        "primitive once per value, in one vmapped batch (one compile)",
    )
    ap.add_argument(
        "--hip-offset",
        type=float,
        nargs="+",
        default=[0.1],
        help="m added to the stance hip-height target; several: crossed with "
        "--start-phase, every primitive once per pair (one compile)",
    )
    ap.add_argument("--gait-height", action="store_true",
                    help="keep WalkingConfig's hip/CoM heights (default: the primitive's)")  # fmt: skip
    ap.add_argument("--direct", action="store_true",
                    help="the primitive-tracking controller (track_direct) instead of the "
                    "walking controller")  # fmt: skip
    ap.add_argument("--plant", default="mjx", choices=("c", "mjx"), help="--direct: physics")
    ap.add_argument("--variants", default='{"default": {}}',
                    help="--direct: JSON {name: PrimitiveConfig overrides}, one run each")  # fmt: skip
    ap.add_argument("--resume", default="",
                    help="--direct: a folder; every --batch is saved under FOLDER/<variant>/ "
                    "and a rerun skips the batches already there")  # fmt: skip
    ap.add_argument("--regen", default="",
                    help="host: a gait_library run folder; write --inputs from its library "
                    "and track_inputs.npz rows with the stage points, then exit")  # fmt: skip
    a = ap.parse_args(argv)
    if a.regen:
        _regenerate(a.regen, a.inputs)
        return {}
    import jax

    tr = _tracking()
    from bttamp.control import WalkingConfig

    with np.load(a.inputs) as z:
        inputs = {k: z[k] for k in z.files}
    if a.n:
        inputs = {k: v[: a.n] for k, v in inputs.items()}
    out = pathlib.Path(os.environ.get("OUT") or ROOT / "results" / "gait_library_track")
    out.mkdir(parents=True, exist_ok=True)
    if a.direct:
        return _direct(a, inputs, out)
    k = len(inputs["row"])
    variants = [(ph, dh) for ph in a.start_phase for dh in a.hip_offset]
    tiled = {key: np.concatenate([val] * len(variants)) for key, val in inputs.items()}
    s0 = np.repeat([ph for ph, _ in variants], k)
    dh = np.repeat([d for _, d in variants], k)
    t0, c0 = time.perf_counter(), time.process_time()
    end = tr.track_primitives(tiled, walking=WalkingConfig.for_law(a.law), batch=a.batch,
                              match_height=not a.gait_height, start_phase=s0,
                              hip_offset=dh)  # fmt: skip
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    np.savez(out / "track_variants.npz", start_phase=s0, hip_offset=dh, row=tiled["row"],
             **{f"end_{key}": val for key, val in end.items()})  # fmt: skip
    metrics = {"primitives": k, "variants": variants, "by_variant": {}}
    for j, (ph, off) in enumerate(variants):
        sl = slice(j * k, (j + 1) * k)
        e = {key: val[sl] for key, val in end.items()}
        v = tr.track_verdict(e, inputs)  # at the tracked step's apex (T1 after touch-down)
        vt = tr.track_verdict({key[2:]: val for key, val in e.items() if key[:2] == "t_"},
                              inputs)  # at the primitive's end time T0 + T1  # fmt: skip
        vx = tr.track_verdict(
            {key[2:]: val for key, val in e.items() if key[:2] == "x_"}, inputs
        )  # when the CoM is as far past the foot as at the apex
        if j == 0:  # the first variant is the result that the experiment merges
            np.savez(out / "track_results.npz", row=inputs["row"], **v,
                     **{f"end_{key}": val for key, val in e.items()},
                     **{f"inputs_{key}": val for key, val in inputs.items()})  # fmt: skip
        reasons = {r: int((v["reason"] == r).sum()) for r in np.unique(v["reason"]) if r}
        td = np.isfinite(e["td_time"])
        metrics["by_variant"][f"start_phase={ph:g} hip_offset={off:g}"] = {
            "tracked": int(v["tracked"].sum()), "failed_by_reason": reasons,
            "tracked_at_end_time": int(vt["tracked"].sum()),
            "tracked_at_crossing": int(vx["tracked"].sum()),
            "crossing_vel_err_abs_median_mps": np.nanmedian(np.abs(vx["vel_err"]), axis=0).tolist(),
            "crossing_time_minus_end_time_median_s": float(
                np.nanmedian(e["x_time"] - inputs["durations"].sum(axis=1))),
            "foot_err_median_m": float(np.nanmedian(v["foot_err"])),
            "pos_err_abs_median_m": np.nanmedian(np.abs(v["pos_err"]), axis=0).tolist(),
            "vel_err_abs_median_mps": np.nanmedian(np.abs(v["vel_err"]), axis=0).tolist(),
            "td_time_err_median_s": float(np.nanmedian(e["td_time"] - inputs["durations"][:, 0]))
            if td.any() else None,
            "td_com_vel_err_median_mps": np.nanmedian(
                e["td_com_vel"][:, :2] - inputs["td_com_vel"][:, :2], axis=0).tolist()
            if "td_com_vel" in inputs and td.any() else None,
        }  # fmt: skip
    metrics.update({
        "wall_s": wall, "cpu_s": cpu, "law": a.law, "batch": a.batch or len(s0),
        "match_height": not a.gait_height,
        "device": str(jax.devices()[0]), "inputs": str(a.inputs),
    })  # fmt: skip
    (out / "track_metrics.json").write_text(json.dumps(metrics, indent=1))
    print(json.dumps(metrics, indent=1))
    return metrics


if __name__ == "__main__":
    main()
