"""The insertion state machine as a behavior tree on the host interpreter (thesis Fig. 5.4-5.5).

Each phase of ``insertion_phases`` is an action leaf; the state machine's transitions are the
tree's composition, driven by the classified contact state inside the leaves:

    Insert = Sequence(Meet | PbvsMeet,
                      RetryUntilSuccessful(Sequence(Recover, Search,
                          RetryUntilSuccessful(Fallback(Embed, ForceFailure(Deconflict)), E)),
                          S),
                      Lock, PullTest)
    Unplug = Sequence(Unlock, Extract)

so a jam ends Embed with FAILURE, Deconflict zeroes the wrench and Embed runs again (at most
E = ``PhaseParams.embed_attempts`` attempts). A miss (the tip slid off the outside of the port
after Search saw it drop) ends Embed with MISSED and Deconflict fails at once, so the outer
retry (S = ``PhaseParams.search_attempts``) runs Recover - lift, re-centre on the pattern - and
Search resumes past the missed spot. On the first attempt Recover succeeds at once. The component skills Meet/Search/Embed/Lock/Unlock are the leaves
themselves. The blackboard holds ``plant`` (``InsertionPlant``), ``params``
(``ConnectorParams``), ``memory`` (``InsertionMemory``) and ``search`` (``SearchConfig``).
``run_tree`` ticks a tree every ``control_steps`` physics steps of simulated time.
"""

from __future__ import annotations

from bttamp import bt
from bttamp.bt import FAILURE, RUNNING
from bttamp.manipulation.skills import insertion_phases as ph

__all__ = [
    "INSERTION_LEAVES",
    "PhaseLeaf",
    "embed_tree",
    "insert_tree",
    "insertion_registry",
    "make_tree",
    "run_tree",
    "unplug_tree",
]

_DESCRIPTIONS = {
    "Meet": "linear move until the meet force trips (eq. 5.11)",
    "Recover": "after a failed attempt: lift above the mouth, re-centre on the search pattern",
    "Search": "blind search: spiral (eq. 5.12-5.14), Lissajous (eq. 5.15) or tilt",
    "Embed": "force ramp until the travel and force thresholds (d_kappa, f_embed)",
    "Deconflict": "zero the contact wrench, holding the pose (after a jam)",
    "Lock": "lock by lock type: screw, twist, push; tabbed and null pass",
    "PullTest": "pull to verify the lock",
    "Unlock": "unlock by lock type: screw, twist, tab press, push; null passes",
    "Extract": "pull the plug out of the port (unplug motion)",
    "PbvsMeet": "PBVS to the visually estimated hole, then the linear meet (eq. 5.11)",
}
_STRATEGY = bt.Input("strategy", bt.Str, "spiral", "'spiral', 'lissajous', 'tilt' or 'edge'")


class PhaseLeaf(bt.HostAction):
    """Host action running one phase policy; ``PHASE`` names it in ``insertion_phases.PHASES``."""

    PHASE = ""

    def _make(self, bb):
        if self.PHASE == "PbvsMeet":
            from bttamp.manipulation.skills.insertion_pbvs import PbvsMeet

            if bb.get("sensor") is None:
                raise ValueError("PbvsMeet needs a hole sensor on the blackboard ('sensor': "
                                 "insertion_pbvs.make_sensor(bench, PbvsConfig()))")  # fmt: skip
            return PbvsMeet(bb["params"], bb["memory"], bb["sensor"], bb.get("pbvs"))
        cls = ph.PHASES[self.PHASE]
        if cls is ph.Search:
            import dataclasses

            cfg = bb.get("search") or ph.SearchConfig()
            if "strategy" in self.node.values:
                cfg = dataclasses.replace(cfg, strategy=self.get("strategy"))
            if cfg.strategy == "edge":  # rectangular ports; BNC (no bounds): the spiral
                if bb["params"].bounds is not None:
                    from bttamp.manipulation.skills.insertion_edge import EdgeSearch

                    return EdgeSearch(bb["params"], bb["memory"], cfg)
                cfg = dataclasses.replace(cfg, strategy="spiral")
            return cls(bb["params"], bb["memory"], cfg)
        return cls(bb["params"], bb["memory"])

    def on_start(self):
        bb = self.blackboard
        self.plant = bb["plant"]
        self.phase = self._make(bb)
        self.phase.start(self.plant.obs())
        return self.on_running()

    def on_running(self):
        cmd, status = self.phase.step(self.plant.obs())
        self.plant.command = cmd
        return status

    def on_halted(self):
        self.plant.command = ph.hold(self.plant.obs().x, self.blackboard["memory"].pressing)


_LEAF_NAMES = (*ph.PHASES, "PbvsMeet")
INSERTION_LEAVES: dict[str, type[PhaseLeaf]] = {
    name: type(name, (PhaseLeaf,), {"PHASE": name}) for name in _LEAF_NAMES
}


def insertion_registry() -> bt.Registry:
    """``bt.Registry`` of the phase leaves (``Search`` takes a ``strategy`` port)."""
    reg = bt.Registry()
    for name in _LEAF_NAMES:
        ports = (_STRATEGY,) if name == "Search" else ()
        reg.action(name, *ports, description=_DESCRIPTIONS[name])
    return reg


def embed_tree(attempts: int = 3) -> bt.Node:
    """Embed with Deconflict on jams: ``RetryUntilSuccessful(Fallback(Embed,
    ForceFailure(Deconflict)), attempts)``."""
    return bt.RetryUntilSuccessful(
        bt.Fallback(bt.Leaf("Embed"), bt.ForceFailure(bt.Leaf("Deconflict"))), attempts
    )


def insert_tree(strategy: str = "spiral", attempts: int | None = None,
                search_attempts: int | None = None, meet: str = "Meet") -> bt.Node:  # fmt: skip
    """The Insert skill (module docstring); attempts default to ``PhaseParams``; ``meet``:
    ``"Meet"`` (linear) or ``"PbvsMeet"`` (``insertion_pbvs``: needs ``sensor`` on the
    blackboard)."""
    if meet not in ("Meet", "PbvsMeet"):
        raise ValueError(f"insert_tree: meet={meet!r}; expected 'Meet' or 'PbvsMeet'")
    d = ph.PhaseParams()
    attempts = d.embed_attempts if attempts is None else attempts
    search_attempts = d.search_attempts if search_attempts is None else search_attempts
    attempt = bt.Sequence(bt.Leaf("Recover"), bt.Leaf("Search", strategy=strategy),
                          embed_tree(attempts))  # fmt: skip
    return bt.Sequence(bt.Leaf(meet), bt.RetryUntilSuccessful(attempt, search_attempts),
                       bt.Leaf("Lock"), bt.Leaf("PullTest"), name="Insert")  # fmt: skip


def unplug_tree() -> bt.Node:
    """The Unplug skill: Unlock then Extract."""
    return bt.Sequence(bt.Leaf("Unlock"), bt.Leaf("Extract"), name="Unplug")


def make_tree(source, plant, params, memory, search=None, record: bool = False,
              sensor=None, pbvs=None) -> bt.HostTree:  # fmt: skip
    """Builds ``source`` (a node, document or XML text) against ``insertion_registry`` into a
    ``bt.HostTree`` whose blackboard holds the plant, params, memory and search config (and
    for ``PbvsMeet`` the hole ``sensor`` and its ``PbvsConfig``)."""
    if isinstance(source, str):
        source = bt.parse_xml(source)
    tree = bt.build(source, insertion_registry())
    bb = {"plant": plant, "params": params, "memory": memory, "search": search,
          "sensor": sensor, "pbvs": pbvs}  # fmt: skip
    return bt.HostTree(tree, INSERTION_LEAVES, blackboard=bb, record=record)


def run_tree(tree: bt.HostTree, plant, timeout: float, control_steps: int = 5):
    """Ticks ``tree`` at the plant's simulated time every ``control_steps`` physics steps until
    it is not RUNNING or ``timeout`` s pass (then it is halted). Returns the root status."""
    t_end = plant.time + timeout
    while True:
        s = tree.tick(plant.time)
        if s != RUNNING:
            return s
        if plant.time >= t_end:
            tree.halt()
            return FAILURE
        plant.step(control_steps)
