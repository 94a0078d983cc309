"""insertion_mjx's offline tables: Table 5.4 and the plant agreement recomputed from run folders
(``configs/insertion_mjx_offline.yaml``: a GPU run's ``mjx_trials.jsonl`` against the host
outcomes), checked against the definition of agreement (same removal outcome and same final
phase) on hand-made outcomes; a cut run (a last line cut mid-write, trials never ended); run
folders that drew other trials are refused. Nothing is simulated (no compile): ~1 CPU s.
"""

from __future__ import annotations

import csv
import json

import pytest

from bttamp.experiments import insertion_mjx as im
from bttamp.results import RunDir

PHASES = im.PHASES6


def _outcome(final: str, t0: float = 1.0) -> dict:
    """Every phase before ``final`` completed (cumulative times t0, t0 + 1, ...), none after."""
    k = PHASES.index(final) if final != "done" else len(PHASES)
    ok = {p: i < k for i, p in enumerate(PHASES)}
    return {"ok": ok, "time": {p: t0 + i for i, p in enumerate(PHASES)}, "removed": k == 6}


def _write(path, rows, cut: str = "") -> None:
    text = "".join(json.dumps({"category": c, "index": i, "outcome": o}) + "\n" for c, i, o in rows)
    path.write_text(text + cut)


def _cfg(tmp_path, dirs, **kw):
    return im.Config(categories=["dsub", "rj45"], trials=3, results_dir=str(tmp_path / "res"),
                     run="offline", host=False, phases_table="", cached_only=True,
                     import_dirs=[str(d) for d in dirs], **kw)  # fmt: skip


def _csv(path):
    return list(csv.DictReader(path.open()))


@pytest.fixture
def folders(tmp_path):
    host, gpu = tmp_path / "host", tmp_path / "gpu"
    host.mkdir()
    gpu.mkdir()
    finals = {("dsub", 0): "done", ("dsub", 1): "done", ("dsub", 2): "done",
              ("rj45", 0): "done", ("rj45", 1): "Lock", ("rj45", 2): "done"}  # fmt: skip
    _write(host / "host_trials.jsonl", [(c, i, _outcome(f)) for (c, i), f in finals.items()])
    # the MJX run: dsub 1 stops in Search (differs), rj45 1 also stops in Lock but with other
    # times (agrees), dsub 2 never ended, rj45 2's line was cut mid-write (not ended either)
    mjx = [("dsub", 0, _outcome("done", 1.5)), ("dsub", 1, _outcome("Search") | {"jams": 2}),
           ("rj45", 0, _outcome("done")), ("rj45", 1, _outcome("Lock", 3.0))]  # fmt: skip
    _write(gpu / "mjx_trials.jsonl", mjx, cut='{"category": "rj45", "index": 2, "outc')
    prog = [{"rollout": "dsub", "chunk": 0, "wall_s": 2.0, "total_s": 2.0, "ended": 1, "t_sim": 1.0},
            {"rollout": "dsub", "chunk": 1, "wall_s": 1.0, "total_s": 3.0, "ended": 2, "t_sim": 2.0}]  # fmt: skip
    (gpu / "mjx_progress.jsonl").write_text("".join(json.dumps(p) + "\n" for p in prog))
    return tmp_path, host, gpu


def test_offline_agreement_follows_its_definition_on_a_cut_run(folders):
    tmp_path, host, gpu = folders
    cfg = _cfg(tmp_path, [gpu, host])
    out = RunDir(cfg)
    m = im.run(cfg, out)
    agree = {(r["plants"], r["category"]): r for r in _csv(out.path / "agreement.csv")}
    assert set(agree) == {("host/mjx", "dsub"), ("host/mjx", "rj45"), ("host/mjx", "all")}
    d, r, a = agree["host/mjx", "dsub"], agree["host/mjx", "rj45"], agree["host/mjx", "all"]
    assert (d["n"], d["agree"], d["differ"]) == ("2", "1", "dsub1:done/Search")
    assert (r["n"], r["agree"], r["differ"]) == ("2", "2", "")
    assert (a["n"], a["agree"]) == ("4", "3")
    assert m["agreement/host_mjx/all"] == pytest.approx(0.75)
    table = {(r["category"], r["phase"]): r for r in _csv(out.path / "table_5_4.csv")}
    s = table["dsub", "Search"]
    assert (s["host_n"], s["mjx_n"]) == ("3", "2")  # the trial never ended counts nowhere
    assert float(s["mjx_success"]) == 0.5 and float(s["host_success"]) == 1.0
    # mean cumulative time over the trials that completed the phase: dsub 0 alone (1.5 + 1)
    assert float(s["mjx_time_s"]) == pytest.approx(2.5)
    assert float(table["rj45", "Lock"]["mjx_success"]) == 0.5  # rj45 1 stopped in Lock
    rows = {(r["category"], k % 3): r for k, r in enumerate(_csv(out.path / "trials.csv"))}
    assert rows["dsub", 1]["mjx_jams"] == "2" and rows["dsub", 0]["mjx_jams"] == ""  # kept if there
    assert rows["dsub", 2]["mjx_final"] == "" and rows["dsub", 2]["host_final"] == "done"
    assert m["imported/gpu/dsub/ended"] == 2 and m["imported/gpu/dsub/chunks"] == 2
    assert m["imported/gpu/dsub/t_sim"] == 2.0


def test_a_resumed_file_drops_its_cut_line_and_a_bad_middle_line_is_named(tmp_path):
    path = tmp_path / "mjx_trials.jsonl"
    _write(path, [("dsub", 0, _outcome("done"))], cut='{"category": "dsub", "ind')
    im._repair(path)
    with path.open("a") as f:
        f.write(json.dumps({"category": "dsub", "index": 1, "outcome": _outcome("Embed")}) + "\n")
    done = {}
    im._load(path, done)
    assert set(done) == {("dsub", 0), ("dsub", 1)} and not done["dsub", 1]["removed"]
    path.write_text('{"category": "dsub"\n' + path.read_text())
    with pytest.raises(ValueError, match=r"mjx_trials.jsonl:1: not a trial line"):
        im._load(path, {})


def test_import_folders_of_other_trials_or_missing_are_refused(folders):
    tmp_path, host, gpu = folders
    (gpu / "config.yaml").write_text("seed: 1\ntrials: 3\n")
    with pytest.raises(ValueError, match=r"gpu/config.yaml has seed = 1, this run 0"):
        im.check_import_dirs(_cfg(tmp_path, [gpu, host]))
    (gpu / "config.yaml").write_text("seed: 0\ntrials: 3\nt_max: 40.0\n")  # t_max: no matter
    im.check_import_dirs(_cfg(tmp_path, [gpu, host]))
    with pytest.raises(FileNotFoundError, match="nowhere is not a folder"):
        im.check_import_dirs(_cfg(tmp_path, [tmp_path / "nowhere"]))
