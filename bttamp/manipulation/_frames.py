"""Named frames, joint configurations and recorded trajectories for the skills (thesis §5.3.2).

``FrameStore`` is the small interface the skills use ("Add/Remove Frame", targets of moves);
it keeps its data in a knowledge-base metric store (``AbstractMetricStore``), by default an
in-memory ``SQLiteMetricStore(":memory:")``, so the planning side can hand it the shared
database. Frames form a tree: each has a parent frame ("world" is the root) and a pose in it.

| kind in the metric store | value |
| --- | --- |
| ``frame`` | ``pose_value`` (position m, quaternion w x y z) in the record's ``frame`` (parent) |
| ``params`` with ``{"q": [...]}`` | a joint configuration, rad |
| ``params`` with ``{"times", "poses"}`` | a recorded ``CartesianPath`` (poses in ``frame``) |
"""

from __future__ import annotations

import mujoco
import numpy as np

from bttamp.manipulation._trajectory import CartesianPath

__all__ = ["FrameStore", "pose_to_T", "T_to_pose7"]

WORLD = "world"


def pose_to_T(pose7) -> np.ndarray:
    """(4, 4) from (7,) = position (3,) m + quaternion (4,) w x y z (normalised here)."""
    p = np.asarray(pose7, float)
    q = p[3:] / np.linalg.norm(p[3:])
    T = np.eye(4)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, q)
    T[:3, :3], T[:3, 3] = R.reshape(3, 3), p[:3]
    return T


def T_to_pose7(T) -> np.ndarray:  # noqa: N802
    """(7,) position + quaternion (w >= 0) of a (4, 4) transform."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(T[:3, :3]).ravel())
    q = q if q[0] >= 0 else -q
    return np.concatenate([T[:3, 3], q])


class FrameStore:
    """Frames, configurations and trajectories by name, kept in a metric store.

    Args:
      store: an ``AbstractMetricStore``; default an in-memory ``SQLiteMetricStore``.
    """

    def __init__(self, store=None):
        if store is None:  # the knowledge package (xmlschema & co.) only when used
            from bttamp.manipulation.knowledge import SQLiteMetricStore

            store = SQLiteMetricStore(":memory:")
        self.store = store

    def add_frame(self, name: str, T, parent: str = WORLD, stamp: float = 0.0) -> None:
        """Adds or updates frame ``name`` at pose ``T`` (4, 4) in ``parent``.

        Raises:
          KeyError: unknown parent; ValueError: a frame that would be its own ancestor.
        """
        if name == WORLD:
            raise ValueError("frame 'world' is the root and cannot be set")
        if parent != WORLD:
            self._record(parent, "frame")
            if name in self.ancestors(parent) or parent == name:
                raise ValueError(f"frame {name!r} cannot have {parent!r} as parent (a cycle)")
        from bttamp.manipulation.knowledge import pose_value

        p = T_to_pose7(np.asarray(T, float))
        self.store.upsert(name, "frame", pose_value(p[:3], p[3:]), stamp=stamp, frame=parent)

    def remove_frame(self, name: str) -> None:
        """Removes ``name``. Raises KeyError if unknown, ValueError if other frames hang on it."""
        self._record(name, "frame")
        kids = [n for n in self.frames() if self.store.query(n).frame == name]
        if kids:
            raise ValueError(f"frame {name!r} has child frames {kids}; remove them first")
        self.store.delete(name)

    def frames(self) -> list[str]:
        return [n for n in self.store.names() if self.store.query(n).kind == "frame"]

    def has_frame(self, name: str) -> bool:
        return name == WORLD or name in self.frames()

    def parent(self, name: str) -> str:
        return self._record(name, "frame").frame

    def ancestors(self, name: str) -> list[str]:
        out = []
        while name != WORLD:
            name = self.parent(name)
            out.append(name)
        return out

    def local(self, name: str) -> np.ndarray:
        """(4, 4) pose of ``name`` in its parent."""
        v = self._record(name, "frame").value
        return pose_to_T(np.r_[v["position"], v["orientation"]])

    def world(self, name: str) -> np.ndarray:
        """(4, 4) world pose of ``name`` (composed up the parent chain)."""
        T = np.eye(4)
        while name != WORLD:
            T = self.local(name) @ T
            name = self.parent(name)
        return T

    def set_configuration(self, name: str, q, stamp: float = 0.0) -> None:
        self.store.upsert(name, "params", {"q": [float(x) for x in q]}, stamp=stamp)

    def configuration(self, name: str) -> np.ndarray:
        v = self._record(name, "params").value
        if "q" not in v:
            raise KeyError(f"{name!r} is not a joint configuration (keys {sorted(v)})")
        return np.asarray(v["q"], float)

    def set_trajectory(self, name: str, path: CartesianPath, frame: str = WORLD,
                       stamp: float = 0.0) -> None:  # fmt: skip
        """Stores a recorded path with its poses expressed in ``frame``."""
        value = {"times": [float(t) for t in path.times],
                 "poses": [T_to_pose7(T).tolist() for T in path.poses]}  # fmt: skip
        self.store.upsert(name, "params", value, stamp=stamp, frame=frame)

    def trajectory(self, name: str) -> tuple[CartesianPath, str]:
        """(path, frame its poses are in)."""
        rec = self._record(name, "params")
        if "poses" not in rec.value:
            raise KeyError(f"{name!r} is not a recorded trajectory")
        poses = np.stack([pose_to_T(p) for p in rec.value["poses"]])
        return CartesianPath(np.asarray(rec.value["times"], float), poses), rec.frame

    def _record(self, name: str, kind: str):
        try:
            rec = self.store.query(name)
        except KeyError:
            known = self.frames() if kind == "frame" else self.store.names()
            raise KeyError(f"no {kind} named {name!r} in the frame store; known: {known}") from None
        if rec.kind != kind:
            raise KeyError(f"{name!r} is a {rec.kind}, not a {kind}")
        return rec
