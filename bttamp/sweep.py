"""Sweeps: config axes become the batch axis of one ``jit(vmap(...))`` call.

The Cartesian product of the axes is flattened into one batch, split into fixed-size
chunks (the last one padded, so there is one compilation), and each finished chunk is
saved atomically. Re-running a sweep loads finished chunks instead of recomputing them.
"""

from __future__ import annotations

import hashlib
import io
import itertools
import json
import math
import pathlib
from collections.abc import Callable, Mapping, Sequence

import numpy as np
from tqdm.auto import tqdm

from bttamp.results import atomic_write_bytes

__all__ = ["SweepError", "grid", "run_sweep", "wilson_interval"]

ChunkFn = Callable[[dict[str, np.ndarray]], Mapping[str, np.ndarray]]


class SweepError(RuntimeError):
    """A sweep folder does not match the sweep being run."""


def grid(axes: Mapping[str, Sequence]) -> dict[str, np.ndarray]:
    """Flattens the Cartesian product of named axes: one array per axis, same length.

    The last axis varies fastest, as in ``itertools.product``.
    """
    if not axes:
        raise ValueError("a sweep needs at least one axis")
    for name, values in axes.items():
        if len(values) == 0:
            raise ValueError(f"sweep axis {name!r} is empty")
    names = list(axes)
    rows = list(itertools.product(*(axes[n] for n in names)))
    return {n: np.asarray([r[i] for r in rows]) for i, n in enumerate(names)}


def _fingerprint(points: Mapping[str, np.ndarray], chunk_size: int, tag: str) -> str:
    h = hashlib.sha256(f"{tag}|{chunk_size}".encode())
    for name in sorted(points):
        h.update(name.encode())
        h.update(np.ascontiguousarray(points[name]).tobytes())
    return h.hexdigest()


def _save_chunk(path: pathlib.Path, result: Mapping[str, np.ndarray]) -> None:
    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in result.items()})
    atomic_write_bytes(path, buf.getvalue())


def run_sweep(
    fn: ChunkFn,
    points: Mapping[str, np.ndarray],
    chunk_size: int,
    folder: str | pathlib.Path,
    tag: str = "",
    progress: bool = True,
) -> dict[str, np.ndarray]:
    """Evaluates ``fn`` on every sweep point, ``chunk_size`` points per call.

    Args:
      fn: maps a dict of arrays with leading axis ``chunk_size`` to a dict of arrays with
        the same leading axis (typically a ``jax.jit(jax.vmap(...))``).
      points: the flattened sweep, e.g. from :func:`grid`.
      chunk_size: points per call; choose it to fit device memory.
      folder: where finished chunks are kept; re-running resumes from them.
      tag: anything else the results depend on (e.g. the resolved config), so a changed
        sweep never resumes from stale chunks.

    Returns:
      The points and ``fn``'s outputs, concatenated over chunks, one row per point.

    Raises:
      SweepError: ``folder`` holds chunks of a different sweep.
    """
    lengths = {len(v) for v in points.values()}
    if len(lengths) != 1:
        raise ValueError(f"sweep axes differ in length: { {k: len(v) for k, v in points.items()} }")
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
    (total,) = lengths
    folder = pathlib.Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    manifest = folder / "manifest.json"
    fingerprint = _fingerprint(points, chunk_size, tag)
    if manifest.is_file():
        if json.loads(manifest.read_text())["fingerprint"] != fingerprint:
            raise SweepError(
                f"{folder} holds chunks of a different sweep (axes, chunk size or config "
                "changed); use another run name or delete the folder"
            )
    else:
        meta = {"fingerprint": fingerprint, "points": total, "chunk_size": chunk_size}
        atomic_write_bytes(manifest, json.dumps(meta).encode())

    n_chunks = -(-total // chunk_size)
    results = []
    bar = tqdm(total=total, desc=f"sweep {folder}", unit="pt", disable=not progress)
    for c in range(n_chunks):
        path = folder / f"chunk_{c:05d}.npz"
        lo, hi = c * chunk_size, min((c + 1) * chunk_size, total)
        if path.is_file():
            with np.load(path) as f:
                results.append({k: f[k] for k in f.files})
        else:
            idx = np.minimum(np.arange(lo, lo + chunk_size), total - 1)  # pad with the last point
            out = fn({k: v[idx] for k, v in points.items()})
            out = {k: np.asarray(v)[: hi - lo] for k, v in out.items()}
            _save_chunk(path, out)
            results.append(out)
        bar.update(hi - lo)
    bar.close()
    table = {k: np.asarray(v) for k, v in points.items()}
    for key in results[0]:
        if key in table:
            raise ValueError(f"sweep output {key!r} clashes with an axis name")
        table[key] = np.concatenate([r[key] for r in results])
    return table


def wilson_interval(
    successes: int, trials: int, z: float = 1.959963984540054
) -> tuple[float, float]:
    """Wilson score interval of a binomial rate, e.g. the survival rate of a push sweep.

    ``(c - h, c + h)`` with ``c = (p + z^2 / 2n) / (1 + z^2 / n)`` and
    ``h = z / (1 + z^2 / n) * sqrt(p (1 - p) / n + z^2 / 4n^2)``, ``p = successes / trials``
    (Wilson 1927); ``z`` defaults to the two-sided 95 % normal quantile. Unlike the normal
    approximation it stays inside [0, 1] and is not empty at 0 or n successes (at 60 / 60 it
    is (0.94, 1)). No trials: (0, 1).
    """
    if trials < 0 or not 0 <= successes <= max(trials, 0):
        raise ValueError(
            f"wilson_interval: need 0 <= successes <= trials, got {successes}/{trials}"
        )
    if trials == 0:
        return 0.0, 1.0
    n, p = float(trials), successes / trials
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1.0 - p) / n + z * z / (4 * n * n))
    lo = 0.0 if successes == 0 else max(0.0, centre - half)  # exact ends, not round-off
    hi = 1.0 if successes == trials else min(1.0, centre + half)
    return lo, hi
