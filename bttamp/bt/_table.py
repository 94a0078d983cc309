"""Lowering a built tree to the flat node table the JAX engine runs (DESIGN.md, "trees are data").

Rows are nodes in pre-order, so every subtree is a contiguous block of rows; a
``SubTreeSlot`` reserves ``capacity`` rows after itself. The tick walks a fixed list of
*events*, the Euler tour of the tree: a leaf is one event, a control node two (enter,
exit). Padding rows have kind ``NOP`` and padding events code ``EV_NOP``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import numpy as np

from bttamp.bt import _model as M
from bttamp.bt._build import FlatNode, Key, Lit, Tree

EV_NOP, EV_LEAF, EV_ENTER, EV_EXIT, EV_ENTER_COND = 0, 1, 2, 3, 4


class NodeTable(NamedTuple):
    """A tree as arrays; N rows (nodes), E events, P parameters, S slots.

    kind: (N,) int32 node kind (``bttamp.bt._model``); NOP for padding.
    depth: (N,) int32 root = 1 (the engine's stack slot).
    pos: (N,) int32 position among its parent's children.
    nchild: (N,) int32 number of children (0 or 1 for a slot: empty or filled).
    size: (N,) int32 rows in its subtree, itself and reserved slot rows included.
    branch: (N,) int32 leaf branch (``lax.switch`` index) of a leaf or Precondition.
    param: (N, P) float32 parameters: K, F (Parallel); M, N (Repeat, Retry); T s
      (Timeout, Sleep); a Status code (Precondition ``else``, slot ``empty``);
      numeric literal ports of leaves, in port order.
    ev_node: (E,) int32 row of each event.
    ev_code: (E,) int32 ``EV_*`` code.
    ev_first: (E,) int32 row an enter event reports "ticked" and start time for; N = none.
    ev_final: (E,) int32 row an event reports the status and memory for; N = none.
    slot_row: (S,) int32 row of each slot; -1 padding.
    slot_ev: (S,) int32 first event of each slot's reserved events.
    """

    kind: np.ndarray
    depth: np.ndarray
    pos: np.ndarray
    nchild: np.ndarray
    size: np.ndarray
    branch: np.ndarray
    param: np.ndarray
    ev_node: np.ndarray
    ev_code: np.ndarray
    ev_first: np.ndarray
    ev_final: np.ndarray
    slot_row: np.ndarray
    slot_ev: np.ndarray


class Template(NamedTuple):
    """A slot template: ``cap`` rows and ``2 cap`` events, relative to the slot.

    Rows as in :class:`NodeTable` with ``depth`` counted from the template root (1);
    ``arg``: (cap, P) int32 template argument index feeding each parameter, -1 = none;
    ``ev_node``, ``ev_first``, ``ev_final``: row offsets from the template root, -1 = none.
    """

    kind: np.ndarray
    depth: np.ndarray
    pos: np.ndarray
    nchild: np.ndarray
    size: np.ndarray
    branch: np.ndarray
    param: np.ndarray
    arg: np.ndarray
    ev_node: np.ndarray
    ev_code: np.ndarray
    ev_first: np.ndarray
    ev_final: np.ndarray


def branch_key(node: FlatNode) -> tuple:
    """What makes two leaves the same ``lax.switch`` branch: type and non-parameter ports."""
    if node.kind == M.PRECONDITION:
        return ("<Precondition>", node.params["cond"])
    items = []
    for name, v in node.values.items():
        port = node.model.ports[name]
        if isinstance(v, Key):
            items.append((name, "key", v.name))
        elif port.type.numeric_scalar:
            items.append((name, "param", port.type.name))
        else:
            items.append((name, "static", v.text))
    return (node.type, tuple(items))


def _raw_params(node: FlatNode, args: tuple[str, ...]) -> tuple[list, list]:
    p = node.params
    k = node.kind
    if k == M.PARALLEL:
        vals = [p["K"], p["F"]]
    elif k == M.REPEAT:
        vals = [p["M"]]
    elif k == M.RETRY:
        vals = [p["N"]]
    elif k == M.TIMEOUT:
        vals = [p["T"]]
    elif k == M.PRECONDITION:
        vals = [int(p["else"])]
    elif k == M.SLOT:
        vals = [int(p["empty"])]
    else:
        vals = []
    argi = [-1] * len(vals)
    if node.model.is_leaf:
        for name, v in node.values.items():
            if isinstance(v, Lit) and node.model.ports[name].type.numeric_scalar:
                vals.append(float(v.value))
                argi.append(args.index(v.arg) if v.arg is not None else -1)
    return vals, argi


def _row_params(node: FlatNode, width: int, args: tuple[str, ...]) -> tuple[list, list]:
    vals, argi = _raw_params(node, args)
    if len(vals) > width:
        raise ValueError(f"{node.where}: {len(vals)} parameters, table width is {width}")
    pad = width - len(vals)
    return vals + [0.0] * pad, argi + [-1] * pad


def num_params(trees: list[Tree]) -> int:
    """Parameter width P that fits every node of ``trees`` (at least 2)."""
    return max([2] + [len(_raw_params(n, t.args)[0]) for t in trees for n in t.nodes])


class _Layout:
    """Rows and events of one tree (slots expanded to their capacity)."""

    def __init__(self, tree: Tree, branch_of: Callable[[FlatNode], int], width: int):
        self.tree, self.branch_of, self.width = tree, branch_of, width
        self.rows: list[dict] = []
        self.events: list[tuple[int, int, int, int]] = []  # (row, code, first, final)
        self.slots: list[tuple[int, int]] = []
        self.row_of: dict[int, int] = {}
        self.place(0, depth=1, pos=0)

    def place(self, i: int, depth: int, pos: int) -> int:
        node = self.tree.nodes[i]
        row = len(self.rows)
        self.row_of[i] = row
        vals, argi = _row_params(node, self.width, self.tree.args)
        br = self.branch_of(node) if (node.model.is_leaf or node.kind == M.PRECONDITION) else 0
        self.rows.append(
            dict(
                kind=node.kind,
                depth=depth,
                pos=pos,
                nchild=len(node.children),
                branch=br,
                param=vals,
                arg=argi,
            )
        )
        if node.model.is_leaf:
            self.events.append((row, EV_LEAF, row, row))
        else:
            self.events.append(
                (row, EV_ENTER_COND if node.kind == M.PRECONDITION else EV_ENTER, row, -1)
            )
            if node.kind == M.SLOT:
                self.place_slot(node, row, depth)
            else:
                for j, c in enumerate(node.children):
                    self.place(c, depth + 1, j)
            self.events.append((row, EV_EXIT, -1, row))
        self.rows[row]["size"] = len(self.rows) - row
        return row

    def place_slot(self, node: FlatNode, row: int, depth: int) -> None:
        cap = node.params["capacity"]
        self.slots.append((row, len(self.events)))
        first_row, first_ev = len(self.rows), len(self.events)
        for c in node.children:
            self.place(c, depth + 1, 0)
        used_rows, used_ev = len(self.rows) - first_row, len(self.events) - first_ev
        if used_rows > cap:
            raise ValueError(
                f"{node.where}: the subtree in it has {used_rows} nodes, capacity {cap}"
            )
        for _ in range(cap - used_rows):
            self.rows.append(
                dict(
                    kind=M.NOP,
                    depth=depth + 1,
                    pos=0,
                    nchild=0,
                    branch=0,
                    param=[0.0] * self.width,
                    arg=[-1] * self.width,
                    size=1,
                )
            )
        self.events.extend([(0, EV_NOP, -1, -1)] * (2 * cap - used_ev))


def rows_of(tree: Tree) -> list[int]:
    """Table row of each node of ``tree`` (rows differ from node indices after a slot)."""
    lay = _Layout(tree, lambda n: 0, 99)
    return [lay.row_of[i] for i in range(len(tree.nodes))]


def layout_size(tree: Tree) -> tuple[int, int, int]:
    """(rows, events, max depth) that ``tree`` needs."""
    lay = _Layout(tree, lambda n: 0, 99)
    depth = max(r["depth"] for r in lay.rows)
    return len(lay.rows), len(lay.events), depth


def lower(
    tree: Tree, branch_of, num_nodes: int, num_events: int, width: int, num_slots: int
) -> NodeTable:
    """The :class:`NodeTable` of ``tree``, padded to ``num_nodes`` rows and ``num_events`` events."""
    lay = _Layout(tree, branch_of, width)
    n, e = len(lay.rows), len(lay.events)
    if n > num_nodes or e > num_events or len(lay.slots) > num_slots:
        raise ValueError(
            f"tree {tree.main!r} needs {n} rows, {e} events, {len(lay.slots)} slots; "
            f"the engine has {num_nodes}, {num_events}, {num_slots}"
        )

    def col(name, dtype, fill=0):
        out = np.full((num_nodes,), fill, dtype)
        out[:n] = [r[name] for r in lay.rows]
        return out

    param = np.zeros((num_nodes, width), np.float32)
    param[:n] = [r["param"] for r in lay.rows]
    ev = np.zeros((num_events, 4), np.int32)
    ev[:, 2:] = -1
    ev[:e] = lay.events
    slot_row = np.full((num_slots,), -1, np.int32)
    slot_ev = np.zeros((num_slots,), np.int32)
    for s, (r, v) in enumerate(lay.slots):
        slot_row[s], slot_ev[s] = r, v
    drop = lambda a: np.where(a < 0, num_nodes, a).astype(np.int32)
    return NodeTable(
        kind=col("kind", np.int32, M.NOP),
        depth=col("depth", np.int32, 1),
        pos=col("pos", np.int32),
        nchild=col("nchild", np.int32),
        size=col("size", np.int32, 1),
        branch=col("branch", np.int32),
        param=param,
        ev_node=ev[:, 0].copy(),
        ev_code=ev[:, 1].copy(),
        ev_first=drop(ev[:, 2]),
        ev_final=drop(ev[:, 3]),
        slot_row=slot_row,
        slot_ev=slot_ev,
    )


def lower_template(tree: Tree, branch_of, cap: int, width: int) -> Template:
    """A slot template of ``tree`` (its rows and events relative to its root), padded to ``cap``."""
    lay = _Layout(tree, branch_of, width)
    n, e = len(lay.rows), len(lay.events)
    if n > cap or lay.slots:
        raise ValueError(
            f"template {tree.main!r}: {n} nodes for capacity {cap} (slots inside templates are not supported)"
        )
    rows = lay.rows + [
        dict(
            kind=M.NOP,
            depth=1,
            pos=0,
            nchild=0,
            branch=0,
            param=[0.0] * width,
            arg=[-1] * width,
            size=1,
        )
    ] * (cap - n)
    events = lay.events + [(0, EV_NOP, -1, -1)] * (2 * cap - e)
    ev = np.array(events, np.int32)
    return Template(
        kind=np.array([r["kind"] for r in rows], np.int32),
        depth=np.array([r["depth"] for r in rows], np.int32),
        pos=np.array([r["pos"] for r in rows], np.int32),
        nchild=np.array([r["nchild"] for r in rows], np.int32),
        size=np.array([r["size"] for r in rows], np.int32),
        branch=np.array([r["branch"] for r in rows], np.int32),
        param=np.array([r["param"] for r in rows], np.float32),
        arg=np.array([r["arg"] for r in rows], np.int32),
        ev_node=np.where(ev[:, 1] == EV_NOP, -1, ev[:, 0]).astype(np.int32),
        ev_code=ev[:, 1].copy(),
        ev_first=ev[:, 2].copy(),
        ev_final=ev[:, 3].copy(),
    )


def stack_templates(templates: list[Template]) -> Template:
    """Templates stacked on a leading axis (for a data-dependent template index)."""
    return jax.tree.map(lambda *a: np.stack(a), *templates)
