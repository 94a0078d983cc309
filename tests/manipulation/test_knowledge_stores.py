"""Logical and metric stores: semantics, concurrency, crash safety, online perception updates."""

import signal
import sqlite3
import subprocess
import sys
import textwrap
import threading

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bttamp.manipulation import knowledge as kb


@pytest.fixture
def cell():
    return kb.load_knowledge(kb.PREDICATES_PATH, kb.assembly_scene_xml(2, n_fasteners=2))


def test_logical_store_types_and_effects(cell):
    store = kb.LogicalStore.from_cell(cell)
    assert store.facts() == frozenset(cell.facts)
    assert store.holds("plugged", ("conn1", "storage_port1"))
    with pytest.raises(ValueError, match=r"\?t must be a tool, 'rack' is a tool_rack"):
        store.add_fact("tool_empty", ("rack",))
    with pytest.raises(ValueError, match="undeclared predicate 'held'"):
        store.add_fact("held", ("ur10e",))
    # PDDL effect order: deletes first, then adds, so a fact deleted and added stays true
    store.apply(
        add=[("free", ("module_a",))], delete=[("free", ("module_a",)), ("hand_free", ("ur10e",))]
    )
    assert store.holds("free", ("module_a",)) and not store.holds("hand_free", ("ur10e",))
    store.remove_instance("conn0")
    assert not any("conn0" in args for _, args in store.facts())


def test_metric_insert_query_update_history(tmp_path):
    with kb.SQLiteMetricStore(tmp_path / "m.db") as store:
        pose = kb.pose_value((0.6, -0.4, 0.0), (1, 0, 0, 0))
        store.insert("rack", "pose", pose, stamp=0.0)
        with pytest.raises(KeyError, match="exists"):
            store.insert("rack", "pose", pose, stamp=0.1)
        with pytest.raises(KeyError, match="does not exist"):
            store.update("nothing", {}, stamp=0.0)
        with pytest.raises(ValueError, match="unit quaternion"):
            kb.pose_value((0, 0, 0), (1, 1, 0, 0))
        store.update("rack", kb.pose_value((0.61, -0.4, 0.0), (1, 0, 0, 0)), stamp=0.5)
        rec = store.query("rack")
        assert rec.version == 2 and rec.stamp == 0.5 and rec.frame == "world"
        assert rec.value["position"] == [0.61, -0.4, 0.0]
        assert [r.version for r in store.history("rack")] == [1, 2]
        store.insert("conn0/insertion", "params", {"search_radius": 0.004}, stamp=0, frame="conn0")
        assert store.names() == ["conn0/insertion", "rack"]
        # a transaction that raises leaves nothing behind
        with pytest.raises(RuntimeError), store.transaction():
            store.update("rack", {"position": [9, 9, 9]}, stamp=1.0)
            store.insert("ghost", "frame", "tool0", stamp=1.0)
            raise RuntimeError("abort")
        assert store.query("rack").version == 2 and "ghost" not in store.names()
        store.delete("conn0/insertion")
        assert store.names() == ["rack"]
    assert sqlite3.connect(tmp_path / "m.db").execute("PRAGMA journal_mode").fetchone()[0] == "wal"


_HEADER = "import sys, time\nfrom bttamp.manipulation.knowledge._metric import SQLiteMetricStore\n"

_WRITER = _HEADER + textwrap.dedent("""
    store = SQLiteMetricStore(sys.argv[1])
    for i in range(int(sys.argv[2])):
        store.modify("counter", lambda v: {"n": v["n"] + 1}, stamp=float(i))
    """)

_READER = _HEADER + textwrap.dedent("""
    store = SQLiteMetricStore(sys.argv[1])
    last, reads = 0, 0
    while True:
        rec = store.query("counter")
        assert rec.value["n"] == rec.version - 1, rec  # value and version move together
        assert rec.version >= last, (rec.version, last)  # never goes back
        last, reads = rec.version, reads + 1
        if rec.value["n"] == int(sys.argv[2]):
            break
    print(reads)
    """)


def _spawn(code, *args):
    return subprocess.Popen(
        [sys.executable, "-c", code, *map(str, args)], stdout=subprocess.PIPE, text=True
    )


def test_two_writers_and_a_reader_lose_no_update(tmp_path):
    path, n = tmp_path / "m.db", 100
    kb.SQLiteMetricStore(path).insert("counter", "params", {"n": 0}, stamp=0.0)
    procs = [_spawn(_WRITER, path, n), _spawn(_WRITER, path, n), _spawn(_READER, path, 2 * n)]
    outs = [p.communicate(timeout=60)[0] for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0]
    assert int(outs[2]) >= 1
    store = kb.SQLiteMetricStore(path)
    assert store.query("counter").value == {"n": 2 * n}
    assert [r.version for r in store.history("counter")] == list(range(1, 2 * n + 2))


_CRASHER = _HEADER + textwrap.dedent("""
    store = SQLiteMetricStore(sys.argv[1])
    store.insert("a", "params", {"n": 1}, stamp=0.0)
    with store.transaction():
        store.update("a", {"n": 2}, stamp=1.0)
        for i in range(50):
            store.insert(f"b{i}", "frame", "tool0", stamp=1.0)
        print("inside", flush=True)
        time.sleep(60)
    """)


def test_crash_mid_transaction_leaves_store_consistent(tmp_path):
    path = tmp_path / "m.db"
    proc = _spawn(_CRASHER, path)
    assert proc.stdout.readline().strip() == "inside"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    store = kb.SQLiteMetricStore(path)
    assert store._db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    assert store.names() == ["a"]
    assert store.query("a").value == {"n": 1} and len(store.history("a")) == 1
    store.update("a", {"n": 5}, stamp=2.0)  # the write lock was released by the crash
    assert store.query("a").version == 2


def _random_pose(rng):
    q = rng.normal(size=4)
    return rng.normal(size=3), q / np.linalg.norm(q)


def _matrix(pose):
    p, q = pose
    m = np.eye(4)
    m[:3, :3] = Rotation.from_quat(q, scalar_first=True).as_matrix()
    m[:3, 3] = p
    return m


def test_pose_composition_matches_homogeneous_matrices():
    rng = np.random.default_rng(0)
    for _ in range(20):
        a, b = _random_pose(rng), _random_pose(rng)
        np.testing.assert_allclose(_matrix(kb.compose(a, b)), _matrix(a) @ _matrix(b), atol=1e-12)


def test_perception_updates_flow_in_online(tmp_path):
    """A fiducial thread pushes rack poses while a consumer queries; it always sees a complete,
    newest-so-far pose, and the history keeps every detection."""
    store = kb.SQLiteMetricStore(tmp_path / "m.db")
    rng = np.random.default_rng(1)
    camera = _random_pose(rng)
    tags = [_random_pose(rng) for _ in range(40)]
    done = threading.Event()

    def fiducial_thread():
        for k, tag in enumerate(tags):
            kb.push_fiducial_pose(store, "rack", camera, tag, stamp=0.1 * k)
        done.set()

    thread = threading.Thread(target=fiducial_thread)
    thread.start()
    seen = []
    while not done.is_set() or not seen:
        try:
            seen.append(store.query("rack").stamp)
        except KeyError:
            pass
    thread.join()
    assert seen == sorted(seen)
    hist = store.history("rack")
    assert [r.stamp for r in hist] == pytest.approx([0.1 * k for k in range(40)])
    want = _matrix(camera) @ _matrix(tags[-1])
    got = store.query("rack").value
    np.testing.assert_allclose(_matrix((got["position"], got["orientation"])), want, atol=1e-12)
