"""Generates typed Python classes from the knowledge-cell XSD (thesis section 5.3.2).

The thesis generated C++ classes from its schema; bttamp generates frozen dataclasses into
`_generated.py`, which is checked in (so editors and type checkers see it) and compared with a
fresh generation by the tests. Regenerate after editing the XSD:

    python -m bttamp.manipulation.knowledge._codegen

Mapping (the subset of XSD the generator accepts; anything else raises naming the type):

| XSD | Python |
| --- | --- |
| simpleType with enumeration | `enum.StrEnum` subclass |
| xs:string, xs:anyURI and restrictions | `str` |
| xs:double and restrictions | `float` |
| xs:integer family | `int` |
| list type, fixed length n | `tuple[float, ...]` of n items |
| complexType (sequence or choice) | `@dataclass(frozen=True, kw_only=True)` class |
| xs:extension of a complex type | subclass |
| element minOccurs=0 / attribute optional | `X | None = None` (or the attribute's default) |
| element maxOccurs>1 | `tuple[X, ...] = ()` |
"""

import pathlib
import sys

import xmlschema

from bttamp.manipulation.knowledge._schema import load_schema

_XSD_NS = "http://www.w3.org/2001/XMLSchema"
GENERATED_PATH = pathlib.Path(__file__).with_name("_generated.py")

_ATOMIC = {
    "string": "str",
    "anyURI": "str",
    "double": "float",
    "float": "float",
    "decimal": "float",
    "integer": "int",
    "nonNegativeInteger": "int",
    "positiveInteger": "int",
    "int": "int",
    "boolean": "bool",
}


def _pascal(name: str) -> str:
    return "".join(part.capitalize() for part in name.split("_"))


def _atomic(xsd_type) -> str:
    """Walks restriction bases to the first XSD built-in that `_ATOMIC` knows."""
    t = xsd_type
    while t is not None:
        if t.local_name in _ATOMIC and t.target_namespace == _XSD_NS:
            return _ATOMIC[t.local_name]
        t = t.base_type
    raise TypeError(f"knowledge schema: simple type {xsd_type.name!r} has no supported base")


def _list_length(xsd_type) -> int | None:
    for facet in ("length",):
        t = xsd_type
        while t is not None and getattr(t, "facets", None) is not None:
            f = t.facets.get(f"{{{_XSD_NS}}}{facet}")
            if f is not None:
                return int(f.value)
            t = t.base_type
    return None


def _list_item(xsd_type):
    t = xsd_type
    while getattr(t, "item_type", None) is None:
        t = t.base_type
    return t.item_type


def _simple_annotation(xsd_type) -> str:
    if xsd_type.is_list():
        item = _simple_annotation(_list_item(xsd_type))
        n = _list_length(xsd_type)
        return f"tuple[{', '.join([item] * n)}]" if n else f"tuple[{item}, ...]"
    if xsd_type.enumeration and xsd_type.name:
        return xsd_type.local_name
    return _atomic(xsd_type)


def _annotation(xsd_type) -> str:
    if xsd_type.is_simple():
        return _simple_annotation(xsd_type)
    if not xsd_type.name:
        raise TypeError("knowledge schema: anonymous complex types are not generated")
    return xsd_type.local_name


def _own_fields(xsd_type) -> list[str]:
    """Field lines for the attributes and elements `xsd_type` adds to its base."""
    base = xsd_type.base_type if xsd_type.base_type is not None and xsd_type.is_complex() else None
    inherited_el = (
        {e.name for e in base.content.iter_elements()}
        if base is not None and base.is_complex()
        else set()
    )
    inherited_at = set(base.attributes) if base is not None and base.is_complex() else set()
    lines = []
    for name, attr in xsd_type.attributes.items():
        if name in inherited_at or name is None:
            continue
        ann = _annotation(attr.type)
        if attr.use == "required":
            lines.append(f"    {name}: {ann}")
        elif attr.default is not None:
            lines.append(f"    {name}: {ann} = {_default_literal(attr.type, attr.default)}")
        else:
            lines.append(f"    {name}: {ann} | None = None")
    choice = xsd_type.content.model == "choice"
    for el in xsd_type.content.iter_elements():
        if el.name in inherited_el:
            continue
        ann = _annotation(el.type)
        if el.max_occurs is None or el.max_occurs > 1:
            lines.append(f"    {el.name}: tuple[{ann}, ...] = ()")
        elif el.min_occurs == 0 or choice:
            lines.append(f"    {el.name}: {ann} | None = None")
        else:
            lines.append(f"    {el.name}: {ann}")
    return lines


def _default_literal(xsd_type, default: str) -> str:
    if xsd_type.is_list():
        return repr(tuple(default.split()))
    return repr(default) if _atomic(xsd_type) == "str" else default


def _doc(xsd_type) -> str:
    ann = xsd_type.annotation
    text = " ".join(" ".join(str(d.text or "").split()) for d in ann.documentation) if ann else ""
    return text or f"The `{xsd_type.local_name}` XSD type."


def _complex_order(schema) -> list:
    """Complex types, each after its base, in document order otherwise."""
    done: list = []
    pending = [t for t in schema.types.values() if t.is_complex()]
    while pending:
        for t in pending:
            base = t.base_type
            if base is None or not base.is_complex() or base in done or base.name is None:
                done.append(t)
                pending.remove(t)
                break
    return done


def generate_source(schema: xmlschema.XMLSchema | None = None) -> str:
    """Returns the Python source of the classes for `schema` (default: the knowledge cell)."""
    schema = schema or load_schema()
    out = [
        '"""Classes generated from knowledge_cell.xsd by `_codegen.py`. Do not edit by hand."""',
        "",
        "import dataclasses",
        "import enum",
        "from typing import ClassVar",
        "",
    ]
    for t in schema.types.values():
        if t.is_simple() and t.enumeration:
            out += ["", f"class {t.local_name}(enum.StrEnum):", f'    """{_doc(t)}"""', ""]
            out += [f"    {v.upper()} = {v!r}" for v in t.enumeration]
            out.append("")
    element_of = {e.type.local_name: n for n, e in schema.elements.items()}
    for t in _complex_order(schema):
        base = (
            t.base_type.local_name
            if t.base_type is not None and t.base_type.is_complex() and t.base_type.name
            else None
        )
        out += ["", "@dataclasses.dataclass(frozen=True, kw_only=True)"]
        out += [f"class {t.local_name}({base or ''}):", f'    """{_doc(t)}"""', ""]
        out.append(f"    XSD_TYPE: ClassVar[str] = {t.local_name!r}")
        if t.local_name in element_of:
            out.append(f"    ELEMENT: ClassVar[str] = {element_of[t.local_name]!r}")
        out.append(f"    ABSTRACT: ClassVar[bool] = {bool(t.abstract)}")
        out += _own_fields(t)
        out.append("")
    classes = ", ".join(f"{t.local_name!r}: {t.local_name}" for t in _complex_order(schema))
    enums = ", ".join(
        f"{t.local_name!r}: {t.local_name}"
        for t in schema.types.values()
        if t.is_simple() and t.enumeration
    )
    out += ["", f"CLASSES = {{{classes}}}", f"ENUMS = {{{enums}}}", ""]
    return "\n".join(out)


def main(argv: list[str] | None = None) -> None:
    """Writes `_generated.py` (or the path given as the only argument)."""
    argv = sys.argv[1:] if argv is None else argv
    path = pathlib.Path(argv[0]) if argv else GENERATED_PATH
    path.write_text(generate_source())
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
