"""The results folder of one run: ``results/<experiment>/<run>/``.

=================  =============================================
``config.yaml``    the resolved config (every default filled in)
``metrics.json``   scalar metrics
``<name>.csv``     tables (one row per sweep element or sample)
``<name>.png``     plots
``<name>.rrd``     rerun recordings, where the config asks for one
``sweep/``         finished sweep chunks, for resuming
=================  =============================================
"""

from __future__ import annotations

import csv
import io
import json
import os
import pathlib
import shutil
from collections.abc import Mapping

import numpy as np

from bttamp.config import ExperimentConfig, to_yaml

__all__ = ["RunDir", "RunExistsError", "atomic_write_bytes"]


class RunExistsError(RuntimeError):
    """The run folder holds results of a different config."""


def atomic_write_bytes(path: pathlib.Path, payload: bytes) -> None:
    """Writes a file so that a crash leaves either the old file or the new one."""
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_bytes(payload)
    os.replace(tmp, path)


def _jsonable(value):
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic) or (isinstance(value, np.ndarray) and value.ndim == 0):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if hasattr(value, "__array__"):
        return _jsonable(np.asarray(value))
    return value


class RunDir:
    """Creates (or re-opens, for resuming) the folder of one run.

    Re-opening a folder whose ``config.yaml`` differs raises :class:`RunExistsError`
    unless ``overwrite`` is set, so results of two configs never mix.
    """

    def __init__(self, config: ExperimentConfig, overwrite: bool = False):
        self.config = config
        self.path = pathlib.Path(config.results_dir) / config.experiment / config.run
        resolved = to_yaml(config)
        existing = self.path / "config.yaml"
        if existing.is_file() and existing.read_text() != resolved:
            if not overwrite:
                raise RunExistsError(
                    f"{self.path} holds results of a different config; pass run=NEW_NAME or "
                    f"--overwrite (which deletes {self.path})"
                )
            shutil.rmtree(self.path)
        self.path.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(self.path / "config.yaml", resolved.encode())

    @property
    def sweep_dir(self) -> pathlib.Path:
        return self.path / "sweep"

    def save_metrics(self, metrics: Mapping) -> pathlib.Path:
        path = self.path / "metrics.json"
        atomic_write_bytes(path, json.dumps(_jsonable(metrics), indent=2).encode())
        return path

    def save_table(self, name: str, columns: Mapping[str, np.ndarray]) -> pathlib.Path:
        """Writes equal-length 1-D columns as ``<name>.csv`` (a header row, then one row each).

        CSV rather than Parquet: no binary dependency on offline GPU nodes, and every
        dataframe library reads it.
        """
        arrays = {k: np.asarray(v) for k, v in columns.items()}
        lengths = {k: len(v) for k, v in arrays.items()}
        if len(set(lengths.values())) > 1:
            raise ValueError(f"table {name!r}: columns differ in length: {lengths}")
        bad = [k for k, v in arrays.items() if v.ndim != 1]
        if bad:
            raise ValueError(f"table {name!r}: columns {bad} are not 1-D")
        buf = io.StringIO()
        writer = csv.writer(buf)
        writer.writerow(arrays)
        writer.writerows(zip(*(v.tolist() for v in arrays.values()), strict=True))
        path = self.path / f"{name}.csv"
        atomic_write_bytes(path, buf.getvalue().encode())
        return path

    def save_figure(self, name: str, fig) -> pathlib.Path:
        import matplotlib.pyplot as plt

        path = self.path / f"{name}.png"
        fig.savefig(path, dpi=120, bbox_inches="tight")
        plt.close(fig)
        return path

    def rerun_path(self, name: str) -> pathlib.Path:
        return self.path / f"{name}.rrd"
