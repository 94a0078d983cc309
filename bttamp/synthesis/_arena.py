"""Explicit game arenas: the one-step operators the GR(1) engine needs, over dense node arrays.

An arena is a turn-based game graph on nodes 0..n-1. `is_sys[v]` says who moves at v: the
system picks one successor (existential), the environment any (universal). A system node
without successors is a system safety violation (the system loses there); an environment node
without successors is an environment violation (the system wins there), which is the slugs
reading of `rho_e -> rho_s`.

The engine (`_solve.py`) only calls the methods below with boolean node sets, so an arena may
store its edges however it likes: `GraphArena` stores them as CSR arrays (any game, e.g. a
compiled `Spec`), `KeyframeArena` (`_keyframe.py`) as bit-packed dense relations.
"""

from __future__ import annotations

import abc

import numpy as np

BIG = np.iinfo(np.int64).max // 4  # "no rank": larger than any real key


class AbstractArena(abc.ABC):
    """Interface of a game arena (see module docstring).

    Attributes:
      n: number of nodes.
      is_sys: (n,) bool, True where the system moves.
      init: (m,) int, nodes that must all be winning for the spec to be realizable.
    """

    n: int
    is_sys: np.ndarray
    init: np.ndarray

    @abc.abstractmethod
    def cpre(self, z: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Controllable predecessors: nodes from which the system forces the next node into z.

        Args:
          z: (n,) bool target set.
          rows: optional (n,) bool; only these entries are computed, the others are False.

        Returns:
          (n,) bool: sys nodes with some successor in z, env nodes with all successors in z.
        """

    def epre(self, z: np.ndarray) -> np.ndarray:
        """Environment-forced predecessors, the dual `not cpre(not z)`."""
        return ~self.cpre(~z)

    @abc.abstractmethod
    def argmin_successor(self, key: np.ndarray, sys: bool, rows=None) -> np.ndarray:
        """For every node of one player, its successor of least key.

        Args:
          key: (n,) int64 node keys; `BIG` marks nodes never to be chosen.
          sys: choose for system nodes (True) or environment nodes (False).
          rows: optional (n,) bool; only these nodes are needed (the others may get -1).

        Returns:
          (n,) int64 successor index, -1 where the node belongs to the other player, has no
          successor, or all its successors have key `BIG`.
        """

    @abc.abstractmethod
    def csr(self) -> tuple[np.ndarray, np.ndarray]:
        """All edges as CSR `(indptr (n+1,), indices (e,))`; for checkers and small games."""


class GraphArena(AbstractArena):
    """An arena stored as CSR successor lists.

    Args:
      indptr: (n+1,) int, successors of v are indices[indptr[v]:indptr[v+1]].
      indices: (e,) int successor node indices.
      is_sys: (n,) bool.
      init: (m,) int nodes that must be winning.
    """

    def __init__(self, indptr, indices, is_sys, init):
        self.indptr = np.asarray(indptr, dtype=np.int64)
        self.indices = np.asarray(indices, dtype=np.int64)
        self.is_sys = np.asarray(is_sys, dtype=bool)
        self.n = self.is_sys.shape[0]
        self.init = np.atleast_1d(np.asarray(init, dtype=np.int64))
        if self.indptr.shape != (self.n + 1,) or self.indptr[-1] != self.indices.shape[0]:
            raise ValueError("GraphArena: indptr must have n+1 entries ending at len(indices)")
        if self.indices.size and (self.indices.min() < 0 or self.indices.max() >= self.n):
            raise ValueError("GraphArena: successor index out of range")
        self.deg = np.diff(self.indptr)
        self.src = np.repeat(np.arange(self.n), self.deg)

    def cpre(self, z, rows=None):
        c = np.concatenate([[0], np.cumsum(z[self.indices], dtype=np.int64)])
        cnt = c[self.indptr[1:]] - c[self.indptr[:-1]]
        out = np.where(self.is_sys, cnt > 0, cnt == self.deg)
        return out if rows is None else out & rows

    def argmin_successor(self, key, sys, rows=None):
        out = np.full(self.n, -1, dtype=np.int64)
        if not self.indices.size:
            return out
        ke = key[self.indices]
        order = np.lexsort((ke, self.src))
        nonempty = self.deg > 0
        first = order[self.indptr[:-1][nonempty]]
        rows = np.flatnonzero(nonempty)
        ok = (ke[first] < BIG) & (self.is_sys[rows] == sys)
        out[rows[ok]] = self.indices[first[ok]]
        return out

    def csr(self):
        return self.indptr, self.indices
