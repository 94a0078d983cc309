"""The knowledge-cell types as PDDL types (thesis section 5.3.2: the same types serve the schema,
the code and the planner).

Every element of the `solid_object` substitution group is a PDDL type named after the element;
its parent is the element of its XSD base type (`gripper - tool`, `port - location`,
`tool - solid_object`, `solid_object - object`). Each XSD enumeration used as a PDDL type
(`GripperFunction` -> `gripper_function`) is a PDDL type whose values are constants.
"""

import functools

from bttamp.manipulation.knowledge._schema import load_schema

#: XSD enumerations that are PDDL types, with the PDDL type name.
ENUM_PDDL_TYPES = {"GripperFunction": "gripper_function"}


@functools.cache
def pddl_type_parents() -> dict[str, str]:
    """Returns {pddl type: parent pddl type} for the knowledge cell, `object` being the root."""
    schema = load_schema()
    element_of = {e.type.local_name: name for name, e in schema.elements.items()}
    parents = {"solid_object": "object"}
    for name, elem in schema.elements.items():
        if elem.substitution_group is None:
            continue
        base = elem.type.base_type
        parents[name] = element_of[base.local_name]
    for enum_type in ENUM_PDDL_TYPES.values():
        parents[enum_type] = "object"
    return parents


@functools.cache
def pddl_constants() -> dict[str, str]:
    """Returns {constant: pddl type} for the enumeration values that are PDDL constants."""
    schema = load_schema()
    return {
        value: pddl_type
        for xsd_name, pddl_type in ENUM_PDDL_TYPES.items()
        for value in schema.types[xsd_name].enumeration
    }


def is_subtype(child: str, ancestor: str) -> bool:
    """True if PDDL type `child` is `ancestor` or inherits from it.

    Raises:
      KeyError: `child` is not a knowledge-cell type (the message lists the known ones).
    """
    parents = pddl_type_parents()
    if child not in parents and child != "object":
        raise KeyError(f"unknown PDDL type {child!r}; known: {sorted(parents)}")
    t = child
    while True:
        if t == ancestor:
            return True
        if t == "object":
            return False
        t = parents[t]


def pddl_types_text() -> str:
    """Returns the body of a PDDL `(:types ...)` block, one `children - parent` line per parent."""
    by_parent: dict[str, list[str]] = {}
    for child, parent in pddl_type_parents().items():
        by_parent.setdefault(parent, []).append(child)
    return "\n".join(f"{' '.join(kids)} - {parent}" for parent, kids in by_parent.items())
