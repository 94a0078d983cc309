"""Benchmark trees shared by ``bt_host.py`` and ``bt_jax.py``: mixed composites of a given size.

Every leaf is a ``Bench`` action whose status at tick t is PATTERN[(7 t + 3 id) mod 5],
so all executors see the same leaf statuses and tick the same nodes.
"""

from __future__ import annotations

import numpy as np

from bttamp import bt

PATTERN = [int(bt.SUCCESS), int(bt.SUCCESS), int(bt.RUNNING), int(bt.FAILURE), int(bt.SUCCESS)]
REGISTRY = bt.Registry()
REGISTRY.action("Bench", bt.Input("id", bt.Int), bt.Input("step", bt.Int))
COMPOSITES = ["ReactiveSequence", "ReactiveFallback", "Sequence", "Fallback", "Parallel"]


def leaf_status(step: int, leaf_id: int) -> int:
    return PATTERN[(7 * step + 3 * leaf_id) % 5]


def mixed_tree(n_nodes: int, seed: int = 0) -> bt.Node:
    """A tree of exactly ``n_nodes`` nodes under a Parallel root (all subtrees are ticked): composites
    (2-4 children, cycling through COMPOSITES; Parallel needs all successes and fails on
    one failure, as py_trees' SuccessOnAll), a few Inverters, and Bench leaves."""
    rng = np.random.default_rng(seed)
    count, leaves = [1], [0]

    def child(depth: int) -> bt.Node:  # the caller has counted this node
        room = n_nodes - count[0]
        if room >= 2 and depth < 12 and rng.random() < 0.35:
            kind = COMPOSITES[int(rng.integers(0, len(COMPOSITES)))]
            kids = []
            for _ in range(int(rng.integers(2, 5))):
                if count[0] >= n_nodes:
                    break
                count[0] += 1
                kids.append(child(depth + 1))
            if kind == "Parallel":
                return bt.Parallel(*kids, success_count=-1, failure_count=1)
            return bt.Node(kind, tuple(kids))
        if room >= 1 and rng.random() < 0.08:
            count[0] += 1
            return bt.Inverter(_leaf(leaves))
        return _leaf(leaves)

    kids = []
    while count[0] < n_nodes:
        count[0] += 1
        kids.append(child(1))
    return bt.Parallel(*kids, success_count=-1, failure_count=1)


def _leaf(leaves: list[int]) -> bt.Node:
    leaves[0] += 1
    return bt.Leaf("Bench", id=leaves[0] - 1, step="{step}")


def built(n_nodes: int) -> bt.Tree:
    return bt.build(mixed_tree(n_nodes), REGISTRY)
