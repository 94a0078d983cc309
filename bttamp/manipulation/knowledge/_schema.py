"""The knowledge-cell XSD (thesis section 5.3.2): loading it and validating instance documents.

Validation is done by `xmlschema` on an ElementTree whose elements remember the line they came
from, so that every error names the file, the line and the element at fault (the standard
library's ElementTree does not keep lines, and lxml is not a dependency).
"""

import functools
import os
import pathlib
import xml.etree.ElementTree as ET
from xml.parsers import expat

import xmlschema

SCHEMA_PATH = pathlib.Path(__file__).with_name("knowledge_cell.xsd")

Source = str | os.PathLike


class KnowledgeValidationError(ValueError):
    """An instance document does not conform to the knowledge schema.

    Attributes:
      errors: tuple of `file:line: <element> reason` strings, one per problem found.
    """

    def __init__(self, errors: tuple[str, ...]):
        self.errors = errors
        super().__init__(f"{len(errors)} knowledge-schema error(s):\n  " + "\n  ".join(errors))


@functools.cache
def load_schema() -> xmlschema.XMLSchema:
    """Returns the compiled knowledge-cell schema (cached)."""
    return xmlschema.XMLSchema(str(SCHEMA_PATH))


class LinedTree:
    """A parsed XML document with the source line of each element.

    Attributes:
      root: the root ElementTree element.
      name: the file name (or "<string>") used in messages.
    """

    def __init__(self, root: ET.Element, lines: dict[int, int], name: str):
        self.root = root
        self._lines = lines
        self.name = name
        self._keep = list(root.iter())  # keeps ids in `lines` valid while the tree lives

    def line(self, elem: ET.Element | None) -> int | None:
        """Returns the 1-based source line of `elem`, or None if unknown."""
        return None if elem is None else self._lines.get(id(elem))

    def where(self, elem: ET.Element | None) -> str:
        """Returns `file:line: <tag name="...">` for messages."""
        if elem is None:
            return f"{self.name}:?:"
        label = f"<{elem.tag}" + (f' name="{elem.get("name")}"' if elem.get("name") else "") + ">"
        return f"{self.name}:{self.line(elem)}: {label}"


def parse_lined(source: Source) -> LinedTree:
    """Parses an XML file path or XML text, remembering each element's line.

    Args:
      source: a path to an XML file, or the XML text itself (a str starting with '<').

    Raises:
      KnowledgeValidationError: the text is not well-formed XML (with its line).
    """
    is_text = isinstance(source, str) and source.lstrip().startswith("<")
    name = "<string>" if is_text else str(source)
    text = source if is_text else pathlib.Path(source).read_text()
    builder = ET.TreeBuilder()
    lines: dict[int, int] = {}
    parser = expat.ParserCreate()

    def start(tag, attrs):
        lines[id(builder.start(tag, attrs))] = parser.CurrentLineNumber

    parser.StartElementHandler = start
    parser.EndElementHandler = builder.end
    parser.CharacterDataHandler = builder.data
    try:
        parser.Parse(text, True)
    except expat.ExpatError as err:
        msg = f"{name}:{err.lineno}: not well-formed XML: {expat.ErrorString(err.code)}"
        raise KnowledgeValidationError((msg,)) from None
    return LinedTree(builder.close(), lines, name)


def validate(source: Source | LinedTree) -> LinedTree:
    """Validates an instance document against the knowledge schema.

    Args:
      source: a path, XML text, or an already parsed `LinedTree`.

    Returns:
      The parsed document, for decoding.

    Raises:
      KnowledgeValidationError: listing every schema violation as `file:line: <element> reason`.
    """
    tree = source if isinstance(source, LinedTree) else parse_lined(source)
    errors = tuple(
        f"{tree.where(err.elem)} {err.reason}" for err in load_schema().iter_errors(tree.root)
    )
    if errors:
        raise KnowledgeValidationError(errors)
    return tree
