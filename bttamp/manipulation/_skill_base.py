"""Skills as behavior-tree action leaves on ``bttamp.bt``'s host interpreter (thesis §5.5).

A skill is a ``bt.HostAction`` whose body is a generator ``run()``: it yields while the arm
works (the leaf returns RUNNING) and returns when done (SUCCESS). Expected failures (an
unknown frame, an unreachable pose, a collision, a force limit, a lost marker) raise
``SkillError`` inside ``run``; the leaf turns them into FAILURE, writes the reason to its
``reason`` output port and to ``world.log``, and stops the arm. Halting closes the generator
and stops the arm (``ArmWorld.stop``).

The world is read from the blackboard entry ``world`` (or ``kb``, the planning executor's
context key). ``SKILLS`` maps each registered type name to its class; ``skill_registry()``
gives the ``bt.Registry`` that ``bt.build`` / the XML loader check trees against.
"""

from __future__ import annotations

from bttamp import bt
from bttamp.bt import FAILURE, RUNNING, SUCCESS

__all__ = [
    "SKILLS",
    "PathCollision",
    "Skill",
    "SkillError",
    "make_host_tree",
    "register",
    "skill_registry",
]

REASON = bt.Output("reason", bt.Str, "{reason}", "why the skill failed ('' on success)")
SKILLS: dict[str, type[Skill]] = {}


class SkillError(Exception):
    """An expected failure of a skill; its message is the stated reason."""


class PathCollision(SkillError):
    """A planned path collides (a planner may try another path)."""


def register(cls):
    """Class decorator: adds a skill class to ``SKILLS`` under ``cls.NAME``."""
    if cls.NAME in SKILLS:
        raise ValueError(f"skill {cls.NAME!r} is already registered by {SKILLS[cls.NAME]}")
    SKILLS[cls.NAME] = cls
    return cls


class Skill(bt.HostAction):
    """Base of the skills. Subclasses set ``NAME``, ``PORTS``, ``DESCRIPTION`` and ``run``."""

    NAME = ""
    PORTS: tuple[bt.Port, ...] = ()
    DESCRIPTION = ""
    reason = ""

    @property
    def world(self):
        bb = self.blackboard
        w = bb.get("world", bb.get("kb"))
        if w is None:
            raise SkillError("no ArmWorld on the blackboard (key 'world' or 'kb')")
        return w

    def run(self):
        raise NotImplementedError
        yield

    def get(self, port: str):
        """The port's value; a port this skill declares but the tree's node model lacks (a
        registry with fewer ports, e.g. the planning executor's string-only models) reads
        the skill's own default."""
        if port in self.node.values or port not in self._declared():
            return super().get(port)
        p = self._declared()[port]
        if p.default is None:
            raise SkillError(f"{self.node.where}: required port {port!r} is not in the model")
        return p.type.parse(p.default, f"{self.NAME} default of {port!r}")

    @classmethod
    def _declared(cls) -> dict:
        return {p.name: p for p in cls.PORTS}

    def on_start(self):
        self.reason = ""
        self._gen = self.run()
        return self._advance()

    def on_running(self):
        return self._advance()

    def on_halted(self):
        self._gen.close()
        self.world.stop()
        self.world.note(self.node.path, "halted: arm stopped")

    def _advance(self):
        try:
            next(self._gen)
            return RUNNING
        except StopIteration:
            self._out("")
            return SUCCESS
        except (SkillError, KeyError, ValueError) as e:
            self.reason = str(e.args[0]) if e.args else type(e).__name__
            try:
                w = self.world
            except SkillError:
                return FAILURE
            w.stop()
            w.note(self.node.path, f"FAILURE: {self.reason}")
            self._out(self.reason)
            return FAILURE

    def _out(self, text: str) -> None:
        if "reason" in self.node.values:
            self.set("reason", text)

    # helpers for run()
    def motion(self, m):
        """Runs a ``Motion`` to its end (yields while RUNNING); raises SkillError on failure."""
        w = self.world
        w.run(m)
        while m.status == RUNNING:
            yield
        if m.status == FAILURE:
            raise SkillError(m.reason)

    def wait(self, seconds: float):
        t_end = self.world.time + seconds
        while self.world.time < t_end - 1e-9:
            yield


def skill_registry(extra=()) -> bt.Registry:
    """A ``bt.Registry`` with every skill in ``SKILLS`` (plus ``extra`` models)."""
    reg = bt.Registry(extra)
    for name, cls in SKILLS.items():
        reg.action(name, *cls.PORTS, REASON, description=cls.DESCRIPTION)
    return reg


def make_host_tree(source, world, record: bool = False, **build_kwargs) -> bt.HostTree:
    """Builds ``source`` (XML text or a ``bt.Document``/node) against the skill registry and
    returns a ``bt.HostTree`` with ``world`` on its blackboard."""
    if isinstance(source, str):
        source = bt.parse_xml(source)
    tree = bt.build(source, skill_registry(), **build_kwargs)
    return bt.HostTree(tree, SKILLS, blackboard={"world": world}, record=record)
