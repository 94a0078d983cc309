"""Scripted leaves for the tree tests: every leaf returns script[tick, id] (py_trees StatusQueue style).

The same script drives the three executors: the host interpreter (HostAction
subclasses), the JAX engine (a leaf reading the script from the blackboard) and the
reference implementation (a callback).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from bttamp import bt

T_MAX, L_MAX = 10, 16  # ticks and leaf ids a script holds

REGISTRY = bt.Registry()
_PORTS = (
    bt.Input("id", bt.Int),
    bt.Input("script", bt.Array(T_MAX, L_MAX)),
    bt.Input("step", bt.Int),
)
REGISTRY.action("A", *_PORTS)
REGISTRY.condition("C", *_PORTS)


def A(i: int, name: str | None = None) -> bt.Node:  # noqa: N802
    return bt.Leaf("A", name=name, id=i, script="{script}", step="{step}")


def C(i: int, name: str | None = None) -> bt.Node:  # noqa: N802
    return bt.Leaf("C", name=name, id=i, script="{script}", step="{step}")


def jax_leaf(inputs, ctx):
    return inputs["script"][inputs["step"], inputs["id"]].astype(jnp.int32)


JAX_LEAVES = {"A": jax_leaf, "C": jax_leaf}


class HostScripted(bt.HostAction):
    """Returns the scripted status; logs its life-cycle calls in the blackboard."""

    def on_start(self):
        self.blackboard.setdefault("log", []).append(("start", self.node.index))
        return self.on_running()

    def on_running(self):
        return int(self.get("script")[self.get("step"), self.get("id")])

    def on_halted(self):
        self.blackboard.setdefault("log", []).append(("halt", self.node.index))


class HostScriptedC(bt.HostCondition):
    def check(self):
        return int(self.get("script")[self.get("step"), self.get("id")])


HOST_LEAVES = {"A": HostScripted, "C": HostScriptedC}


def blank_script() -> np.ndarray:
    return np.full((T_MAX, L_MAX), int(bt.SUCCESS), np.float32)


def run_reference(tree: bt.Tree, script: np.ndarray, flags, ticks: int, dt: float = 1.0):
    """[(root, statuses, halted)] per tick by the reference implementation."""
    mem, out = bt.RefMemory(), []
    for t in range(ticks):
        leaf = lambda n, first, el, t=t: int(script[t, n.values["id"].value])
        cond = lambda n, t=t: n.params["cond"].evaluate(flags[t])
        root, st, halted, mem = bt.reference_tick(tree, mem, leaf, t * dt, cond)
        out.append((int(root), [int(s) for s in st], sorted(halted)))
    return out


def run_host(tree: bt.Tree, script: np.ndarray, flags, ticks: int, dt: float = 1.0):
    """[(root, statuses, halted)] per tick by the host interpreter, and its life-cycle log."""
    bb = {"script": script, "step": 0, "flag": bool(flags[0])}
    host = bt.HostTree(tree, HOST_LEAVES, bb, record=True)
    for t in range(ticks):
        bb["step"], bb["flag"] = t, bool(flags[t])
        host.tick(t * dt)
    out = [(int(s.root), [int(x) for x in s.statuses], sorted(s.halted)) for s in host.history]
    return out, bb.get("log", [])


def run_jax(
    compiled: bt.CompiledTree, tick_scan, table, script, flags, ticks: int, n: int, dt: float = 1.0
):
    """[(root, statuses, halted)] per tick by the JAX engine (``tick_scan`` from ``make_scan``)."""
    bb = compiled.init_blackboard({"script": script, "step": 0, "flag": False})
    state = compiled.init(bb, table=table)
    flags = jnp.asarray((list(flags) + [False] * T_MAX)[:T_MAX], bool)
    roots, statuses, halted, _ = tick_scan(state, bb, flags, jnp.arange(T_MAX) * dt)  # one compile
    roots, statuses, halted = np.asarray(roots), np.asarray(statuses), np.asarray(halted)
    return [
        (int(roots[t]), statuses[t, :n].tolist(), np.nonzero(halted[t, :n])[0].tolist())
        for t in range(ticks)
    ]


def make_scan(compiled: bt.CompiledTree):
    """A jitted scan of ``compiled.tick`` over ticks (one compile per table size)."""
    import jax

    def scan(state, bb, flags, times):
        def body(carry, x):
            state, bb = carry
            step, flag, time = x
            bb = {**bb, "step": step, "flag": flag}
            root, state, bb = compiled.tick(state, bb, time)
            return (state, bb), (root, state.status, state.halted, state.errors)

        steps = jnp.arange(times.shape[0], dtype=jnp.int32)
        _, out = jax.lax.scan(body, (state, bb), (steps, flags, times))
        return out

    return jax.jit(scan)
