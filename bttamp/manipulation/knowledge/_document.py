"""Knowledge-cell documents decoded into the generated classes, with semantic checks.

A document (or several merged: the domain's predicate declarations, then a scene's instances,
facts and goal) becomes a `KnowledgeCell`. Beyond the XSD, the checks are those the schema
language cannot state: every fact names a declared predicate with the right arity, its
arguments are known instances or constants of compatible types, and references (a module's
fasteners, a tool's rack) name instances of the right type. Errors name file, line, element.
"""

import dataclasses
from collections.abc import Mapping
from xml.etree.ElementTree import Element

from bttamp.manipulation.knowledge import _generated as gen
from bttamp.manipulation.knowledge._pddl_types import is_subtype, pddl_constants
from bttamp.manipulation.knowledge._schema import (
    KnowledgeValidationError,
    LinedTree,
    Source,
    load_schema,
    validate,
)


@dataclasses.dataclass(frozen=True)
class PredicateSignature:
    """A declared predicate: name and (parameter name, PDDL type) pairs."""

    name: str
    parameters: tuple[tuple[str, str], ...]

    @property
    def types(self) -> tuple[str, ...]:
        return tuple(t for _, t in self.parameters)


@dataclasses.dataclass(frozen=True)
class KnowledgeCell:
    """A decoded, checked knowledge document.

    Attributes:
      predicates: {name: signature} of declared predicates.
      instances: {name: instance} of generated `SolidObject` subclasses.
      facts: ground facts of the initial state, as (predicate, args) tuples.
      goal: ground facts of the goal.
    """

    predicates: Mapping[str, PredicateSignature]
    instances: Mapping[str, gen.SolidObject]
    facts: tuple[tuple[str, tuple[str, ...]], ...]
    goal: tuple[tuple[str, tuple[str, ...]], ...]

    def type_of(self, name: str) -> str:
        """Returns the PDDL type of an instance or constant.

        Raises:
          KeyError: `name` is neither (the message lists the instances).
        """
        if name in self.instances:
            return self.instances[name].ELEMENT
        if name in pddl_constants():
            return pddl_constants()[name]
        raise KeyError(f"unknown instance {name!r}; instances: {sorted(self.instances)}")


def _convert_simple(xsd_type, text: str | None):
    value = xsd_type.decode(text if text is not None else "")
    if xsd_type.is_list():
        return tuple(value)
    if xsd_type.enumeration and xsd_type.local_name in gen.ENUMS:
        return gen.ENUMS[xsd_type.local_name](value)
    return value


def _decode(elem: Element, xsd_type):
    """Builds the generated class of complex `xsd_type` from a validated element."""
    schema = load_schema()
    cls = gen.CLASSES[xsd_type.local_name]
    kwargs = {}
    for name, attr in xsd_type.attributes.items():
        raw = elem.get(name, attr.default)
        if raw is not None:
            kwargs[name] = _convert_simple(attr.type, raw)
    decls = {d.name: d for d in xsd_type.content.iter_elements()}
    for child in elem:
        decl = decls.get(child.tag)
        if decl is None:  # a member of a substitution group (instances/*)
            decl = schema.elements[child.tag]
            field = next(d.name for d in decls.values() if d.name == decl.substitution_group)
        else:
            field = decl.name
        if decl.type.is_simple():
            value = _convert_simple(decl.type, child.text)
        else:
            value = _decode(child, decl.type)
        if decl.max_occurs is None or decl.max_occurs > 1 or field != decl.name:
            kwargs[field] = kwargs.get(field, ()) + (value,)
        else:
            kwargs[field] = value
    return cls(**kwargs)


class _Collector:
    def __init__(self) -> None:
        self.predicates: dict[str, PredicateSignature] = {}
        self.instances: dict[str, gen.SolidObject] = {}
        self.facts: list[tuple[str, tuple[str, ...], str]] = []  # + where
        self.goal: list[tuple[str, tuple[str, ...], str]] = []
        self.refs: list[tuple[str, str, str]] = []  # (name, required type, where)
        self.errors: list[str] = []

    def add(self, tree: LinedTree) -> None:
        schema = load_schema()
        for section in tree.root:
            for elem in section:
                where = tree.where(elem)
                if section.tag == "predicates":
                    params = tuple((p.get("name"), p.get("type")) for p in elem)
                    sig = PredicateSignature(elem.get("name"), params)
                    old = self.predicates.get(sig.name)
                    if old is not None and old != sig:
                        self.errors.append(f"{where} predicate declared twice, differently")
                    self.predicates[sig.name] = sig
                elif section.tag == "instances":
                    obj = _decode(elem, schema.elements[elem.tag].type)
                    if obj.name in self.instances:
                        self.errors.append(f"{where} instance {obj.name!r} defined twice")
                    self.instances[obj.name] = obj
                    self._collect_refs(obj, where)
                else:
                    fact = (elem.get("predicate"), tuple(elem.get("args", "").split()), where)
                    (self.facts if section.tag == "facts" else self.goal).append(fact)

    def _collect_refs(self, obj: gen.SolidObject, where: str) -> None:
        if isinstance(obj, gen.Module):
            self.refs += [(f, "fastener", where) for f in obj.fastener]
        if isinstance(obj, gen.Tool) and obj.rack is not None:
            self.refs.append((obj.rack, "tool_rack", where))

    def _type(self, name: str) -> str | None:
        if name in self.instances:
            return self.instances[name].ELEMENT
        return pddl_constants().get(name)

    def check(self) -> None:
        for name, want, where in self.refs:
            got = self._type(name)
            if got is None or not is_subtype(got, want):
                self.errors.append(f"{where} refers to {name!r}, which is not a {want} instance")
        for pred, args, where in self.facts + self.goal:
            sig = self.predicates.get(pred)
            if sig is None:
                self.errors.append(
                    f"{where} undeclared predicate {pred!r}; declared: {sorted(self.predicates)}"
                )
                continue
            if len(args) != len(sig.parameters):
                self.errors.append(
                    f"{where} ({pred} ...) takes {len(sig.parameters)} argument(s) "
                    f"{sig.types}, got {len(args)}"
                )
                continue
            for arg, (pname, ptype) in zip(args, sig.parameters, strict=True):
                got = self._type(arg)
                if got is None:
                    self.errors.append(f"{where} ({pred} ...): unknown instance {arg!r}")
                elif not is_subtype(got, ptype):
                    self.errors.append(
                        f"{where} ({pred} ...): ?{pname} must be a {ptype}, {arg!r} is a {got}"
                    )
        if self.errors:
            raise KnowledgeValidationError(tuple(self.errors))


def load_knowledge(*sources: Source | LinedTree) -> KnowledgeCell:
    """Validates, decodes and merges knowledge-cell documents.

    Args:
      *sources: paths or XML texts, merged in order (e.g. predicate declarations, then a scene).

    Returns:
      The merged `KnowledgeCell`.

    Raises:
      KnowledgeValidationError: schema violations or semantic errors, each as
        `file:line: <element> reason`.
    """
    col = _Collector()
    for source in sources:
        col.add(validate(source))
    col.check()
    strip = lambda facts: tuple((p, a) for p, a, _ in facts)
    return KnowledgeCell(col.predicates, col.instances, strip(col.facts), strip(col.goal))
