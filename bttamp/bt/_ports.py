"""Typed ports and blackboard key schemas.

A port is a named, typed input or output of a node. Its value in a tree is either a
literal (``"0.5"``) or a blackboard key in braces (``"{goal}"``), as in BehaviorTree.CPP
v4. Types are checked when a tree is built (:func:`bttamp.bt.build`), never mid-run.
"""

from __future__ import annotations

import dataclasses
import re
from typing import Any

import numpy as np

_KEY = re.compile(r"^\{([A-Za-z_@][\w@/.:\-]*|=)\}$")


@dataclasses.dataclass(frozen=True)
class PortType:
    """The type of a port or blackboard entry.

    Attributes:
      name: ``"float" | "int" | "bool" | "str" | "any"`` or ``"array"``.
      shape: array shape (``()`` for scalars).
      btcpp: the BehaviorTree.CPP type name written to ``<TreeNodesModel>``.
    """

    name: str
    shape: tuple[int, ...] = ()
    btcpp: str = ""

    @property
    def numeric_scalar(self) -> bool:
        """True for float/int/bool scalars (these literals become JAX node parameters)."""
        return self.name in ("float", "int", "bool")

    @property
    def jax_ok(self) -> bool:
        """True if a JAX blackboard can hold it (numbers and numeric arrays)."""
        return self.name in ("float", "int", "bool", "array")

    @property
    def dtype(self) -> np.dtype:
        """numpy dtype used in a JAX blackboard (float32 online, DESIGN.md)."""
        return np.dtype({"int": np.int32, "bool": np.bool_}.get(self.name, np.float32))

    def parse(self, text: str, where: str) -> Any:
        """Parse a literal port value; raise TypeError naming ``where`` if it does not fit."""
        t = text.strip()
        try:
            if self.name == "float":
                return float(t)
            if self.name == "int":
                return int(t)
            if self.name == "bool":
                low = t.lower()
                if low in ("true", "1"):
                    return True
                if low in ("false", "0"):
                    return False
                raise ValueError(t)
            if self.name == "array":
                values = np.array([float(v) for v in t.split(";") if v.strip()], np.float32)
                return values.reshape(self.shape)
        except ValueError:
            raise TypeError(f"{where}: {text!r} is not a valid {self}") from None
        return text

    def format(self, value: Any) -> str:
        """Inverse of :meth:`parse` (BehaviorTree.CPP spelling: ``true``, ``1;2;3``)."""
        if self.name == "bool":
            return "true" if value else "false"
        if self.name == "array":
            return ";".join(repr(float(v)) for v in np.ravel(value))
        return str(value)

    def __str__(self) -> str:
        return f"array{list(self.shape)}" if self.name == "array" else self.name


Float = PortType("float", btcpp="double")
Int = PortType("int", btcpp="int")
Bool = PortType("bool", btcpp="bool")
Str = PortType("str", btcpp="std::string")
Any_ = PortType("any", btcpp="")


def Array(*shape: int) -> PortType:  # noqa: N802 - reads like a type
    """A float32 array port of the given shape, written ``"1;2;3"`` as a literal."""
    return PortType("array", tuple(int(s) for s in shape), btcpp="std::vector<double>")


_BTCPP_TYPES = {
    "double": Float,
    "float": Float,
    "int": Int,
    "unsigned": Int,
    "unsigned int": Int,
    "long": Int,
    "bool": Bool,
    "std::string": Str,
    "string": Str,
}


def type_from_btcpp(name: str | None) -> PortType:
    """The PortType for a ``<TreeNodesModel>`` ``type=`` attribute (unknown -> ``any``)."""
    return _BTCPP_TYPES.get((name or "").strip(), Any_)


@dataclasses.dataclass(frozen=True)
class Port:
    """A node's port.

    Attributes:
      name: port name, as in the XML attribute.
      type: its :class:`PortType`.
      direction: ``"input" | "output" | "inout"``.
      default: raw default value (literal or ``{key}``); None means required.
      description: one line for ``<TreeNodesModel>`` and docs.
    """

    name: str
    type: PortType = Any_
    direction: str = "input"
    default: str | None = None
    description: str = ""

    @property
    def reads(self) -> bool:
        return self.direction in ("input", "inout")

    @property
    def writes(self) -> bool:
        return self.direction in ("output", "inout")


def Input(name: str, type: PortType = Any_, default: Any = None, description: str = "") -> Port:  # noqa: N802,A002
    """An input port; a non-string default is formatted with the port type."""
    if default is not None and not isinstance(default, str):
        default = type.format(default)
    return Port(name, type, "input", default, description)


def Output(
    name: str, type: PortType = Any_, default: str | None = None, description: str = ""
) -> Port:  # noqa: N802,A002
    """An output port; its value must be a blackboard key (``{key}``)."""
    return Port(name, type, "output", default, description)


def InOut(
    name: str, type: PortType = Any_, default: str | None = None, description: str = ""
) -> Port:  # noqa: N802,A002
    """A port that is read and written; its value must be a blackboard key."""
    return Port(name, type, "inout", default, description)


def blackboard_key(text: str) -> str | None:
    """``"{goal}" -> "goal"``, ``"{=}" -> "="``, a literal -> None."""
    m = _KEY.match(text.strip())
    return m.group(1) if m else None
