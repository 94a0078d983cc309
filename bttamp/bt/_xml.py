"""BehaviorTree.CPP v4 XML: read (with file/line for every node) and write.

Supported: ``<root BTCPP_format="4" main_tree_to_execute>``, several ``<BehaviorTree ID>``,
compact (``<MoveTo/>``) and explicit (``<Action ID="MoveTo"/>``) node forms, ``<SubTree>``
with ``{key}``/literal remapping, ``{=}`` and ``_autoremap``, ``<TreeNodesModel>``
(kept, and used by :func:`registry_from_models`), ``_description``/``_uid`` attributes.
Not supported (an error names the line): ``<include>``, scripting attributes
(``_skipIf``, ``_while``, ...). Node types are checked by :func:`bttamp.bt.build`.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from xml.parsers import expat
from xml.sax.saxutils import escape, quoteattr

from bttamp.bt._build import Tree
from bttamp.bt._model import BUILTINS, Registry
from bttamp.bt._ports import Port, type_from_btcpp
from bttamp.bt._tree import Document, Loc, Node

_EXPLICIT = ("Action", "Condition", "Control", "Decorator")
_META = ("_description", "_uid", "_fullpath")


@dataclasses.dataclass(frozen=True)
class ModelDecl:
    """One ``<TreeNodesModel>`` entry: category tag, ID and ports."""

    category: str
    id: str
    ports: tuple[Port, ...]
    description: str = ""


@dataclasses.dataclass
class _El:
    tag: str
    attrib: dict
    line: int
    children: list = dataclasses.field(default_factory=list)
    text: str = ""


def _parse(text: str, file: str) -> _El:
    parser = expat.ParserCreate()
    top = _El("<document>", {}, 0)
    stack = [top]

    def start(tag, attrs):
        el = _El(tag, dict(attrs), parser.CurrentLineNumber)
        stack[-1].children.append(el)
        stack.append(el)

    def end(tag):
        stack.pop()

    def chars(data):
        stack[-1].text += data

    parser.StartElementHandler, parser.EndElementHandler, parser.CharacterDataHandler = (
        start,
        end,
        chars,
    )
    try:
        parser.Parse(text, True)
    except expat.ExpatError as e:
        raise ValueError(f"{file}:{e.lineno}: malformed XML: {expat.ErrorString(e.code)}") from None
    if len(top.children) != 1:
        raise ValueError(f"{file}: expected one <root> element")
    return top.children[0]


def parse_xml(text: str, file: str = "<string>") -> Document:
    """A :class:`Document` from BehaviorTree.CPP v4 XML text; errors name ``file`` and the line."""
    root = _parse(text, file)
    at = lambda el: f"{file}:{el.line}"
    if root.tag != "root":
        raise ValueError(f"{at(root)}: the top element must be <root>, got <{root.tag}>")
    fmt = root.attrib.get("BTCPP_format")
    if fmt != "4":
        raise ValueError(
            f'{at(root)}: BTCPP_format="{fmt}"; only BehaviorTree.CPP v4 files (BTCPP_format="4") are read'
        )
    trees: dict[str, Node] = {}
    models: list[ModelDecl] = []
    for el in root.children:
        if el.tag == "BehaviorTree":
            tid = el.attrib.get("ID")
            if not tid:
                raise ValueError(f"{at(el)}: <BehaviorTree> needs an ID")
            if tid in trees:
                raise ValueError(f"{at(el)}: BehaviorTree {tid!r} is defined twice")
            if len(el.children) != 1:
                raise ValueError(
                    f"{at(el)}: BehaviorTree {tid!r}: wrong child count {len(el.children)}; it takes exactly 1 root node"
                )
            trees[tid] = _node(el.children[0], file)
        elif el.tag == "TreeNodesModel":
            models.extend(_model(m, file) for m in el.children)
        elif el.tag == "include":
            raise ValueError(
                f"{at(el)}: <include> is not supported; merge the files or read them separately"
            )
        else:
            raise ValueError(f"{at(el)}: unexpected <{el.tag}> under <root>")
    if not trees:
        raise ValueError(f"{at(root)}: no <BehaviorTree>")
    return Document(trees, root.attrib.get("main_tree_to_execute"), file, tuple(models))


def read_xml(path: str | os.PathLike) -> Document:
    """Read a BehaviorTree.CPP v4 XML file."""
    path = Path(path)
    return parse_xml(path.read_text(), str(path))


def _node(el: _El, file: str) -> Node:
    attrs = dict(el.attrib)
    type_ = el.tag
    if el.tag in _EXPLICIT:
        type_ = attrs.pop("ID", None)
        if not type_:
            raise ValueError(f"{file}:{el.line}: <{el.tag}> needs an ID")
    name = attrs.pop("name", None)
    meta = {k: attrs.pop(k) for k in list(attrs) if k in _META}
    children = tuple(_node(c, file) for c in el.children)
    return Node(type_, children, attrs, name, Loc(file, el.line), meta)


def _model(el: _El, file: str) -> ModelDecl:
    if el.tag not in (*_EXPLICIT, "SubTree"):
        raise ValueError(f"{file}:{el.line}: unexpected <{el.tag}> in <TreeNodesModel>")
    ports = []
    desc = ""
    for p in el.children:
        if p.tag == "description":
            desc = p.text.strip()
            continue
        direction = {"input_port": "input", "output_port": "output", "inout_port": "inout"}.get(
            p.tag
        )
        if direction is None:
            raise ValueError(
                f"{file}:{p.line}: unexpected <{p.tag}> in model {el.attrib.get('ID')!r}"
            )
        ptype = type_from_btcpp(p.attrib.get("type"))
        ports.append(
            Port(p.attrib["name"], ptype, direction, p.attrib.get("default"), p.text.strip())
        )
    return ModelDecl(el.tag, el.attrib.get("ID", ""), tuple(ports), desc)


def registry_from_models(doc: Document, registry: Registry | None = None) -> Registry:
    """Register the Action/Condition entries of a file's ``<TreeNodesModel>`` (types from
    their BT.CPP names; unknown C++ types become ``any``) in ``registry`` (default: new)."""
    registry = registry or Registry()
    for m in doc.models:
        if m.category in ("Action", "Condition") and m.id not in registry:
            (registry.action if m.category == "Action" else registry.condition)(
                m.id, *m.ports, description=m.description
            )
    return registry


# ------------------------------------------------------------------------ writing
def _write_node(node: Node, indent: int, out: list[str]) -> None:
    pad = "  " * indent
    attrs = {}
    if node.name is not None:
        attrs["name"] = node.name
    attrs.update(node.ports)
    attrs.update(node.meta)
    text = "".join(f" {k}={quoteattr(str(v))}" for k, v in attrs.items())
    if not node.children:
        out.append(f"{pad}<{node.type}{text}/>")
        return
    out.append(f"{pad}<{node.type}{text}>")
    for c in node.children:
        _write_node(c, indent + 1, out)
    out.append(f"{pad}</{node.type}>")


def _used_types(doc: Document) -> list[str]:
    seen: dict[str, None] = {}

    def walk(n: Node):
        seen.setdefault(n.type)
        for c in n.children:
            walk(c)

    for root in doc.trees.values():
        walk(root)
    return list(seen)


def _write_model(category: str, id_: str, ports, description: str, out: list[str]) -> None:
    out.append(f"    <{category} ID={quoteattr(id_)}>")
    if description:
        out.append(f"      <description>{escape(description)}</description>")
    for p in ports:
        tag = {"input": "input_port", "output": "output_port", "inout": "inout_port"}[p.direction]
        attrs = f" name={quoteattr(p.name)}"
        if p.type.btcpp:
            attrs += f" type={quoteattr(p.type.btcpp)}"
        if p.default is not None:
            attrs += f" default={quoteattr(p.default)}"
        body = escape(p.description)
        out.append(f"      <{tag}{attrs}>{body}</{tag}>" if body else f"      <{tag}{attrs}/>")
    out.append(f"    </{category}>")


def to_xml(source: Document | Tree | Node, registry: Registry | None = None) -> str:
    """BehaviorTree.CPP v4 XML for a document (or a built tree's document, or one root node).

    ``<TreeNodesModel>`` lists the file's own model entries plus, from ``registry`` (a
    built tree's registry by default), every used leaf type that is not a built-in.
    """
    if isinstance(source, Tree):
        registry = registry or source.registry
        source = source.document
    doc = source if isinstance(source, Document) else Document({"MainTree": source})
    head = (
        '<root BTCPP_format="4"'
        + (f" main_tree_to_execute={quoteattr(doc.main)}" if doc.main else "")
        + ">"
    )
    out = ['<?xml version="1.0" encoding="UTF-8"?>', head]
    for tid, root in doc.trees.items():
        out.append(f"  <BehaviorTree ID={quoteattr(tid)}>")
        _write_node(root, 2, out)
        out.append("  </BehaviorTree>")
    models = []
    declared = {m.id for m in doc.models}
    for m in doc.models:
        models.append((m.category, m.id, m.ports, m.description))
    if registry is not None:
        for t in _used_types(doc):
            if t in BUILTINS or t == "SubTree" or t in declared or t not in registry:
                continue
            m = registry.get(t)
            models.append((m.category, m.name, tuple(m.ports.values()), m.description))
    if models:
        out.append("  <TreeNodesModel>")
        for m in models:
            _write_model(*m, out)
        out.append("  </TreeNodesModel>")
    out.append("</root>")
    return "\n".join(out) + "\n"


def write_xml(
    path: str | os.PathLike, source: Document | Tree | Node, registry: Registry | None = None
) -> None:
    """Write :func:`to_xml` output to ``path``."""
    Path(path).write_text(to_xml(source, registry))
