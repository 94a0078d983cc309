"""Knowledge schema: XSD validation errors, generated classes, PDDL types (thesis section 5.3.2)."""

import ast
import dataclasses

import pytest

from bttamp.manipulation import knowledge as kb
from bttamp.manipulation.knowledge import _generated as gen

GOOD = """<knowledge_cell>
<instances>
  <electrical_connector name="bnc-obj">
    <pose frame="rack"><position>0 0 0.1</position><orientation>1 0 0 0</orientation></pose>
    <connector_type>bnc</connector_type>
    <lock_type>twist</lock_type>
    <keypoint name="tip"><position>0 0 0.01</position></keypoint>
    <keypoint name="tab"><position>0.002 0 0</position></keypoint>
  </electrical_connector>
  <tool_rack name="rack"/>
  <gripper name="g"><rack>rack</rack><gripper_function>grasp</gripper_function></gripper>
</instances>
<facts><fact predicate="gripper_type" args="g grasp"/></facts>
</knowledge_cell>
"""


def _errors(*docs):
    with pytest.raises(kb.KnowledgeValidationError) as info:
        kb.load_knowledge(kb.PREDICATES_PATH, *docs)
    return info.value.errors


def test_valid_document_decodes_into_generated_classes():
    cell = kb.load_knowledge(kb.PREDICATES_PATH, GOOD)
    conn = cell.instances["bnc-obj"]
    assert type(conn) is kb.ElectricalConnector and isinstance(conn, kb.SolidObject)
    assert conn.lock_type is kb.LockType.TWIST and conn.connector_type == "bnc"
    assert conn.pose == kb.Pose(frame="rack", position=(0, 0, 0.1), orientation=(1, 0, 0, 0))
    assert [k.name for k in conn.keypoint] == ["tip", "tab"]
    assert conn.keypoint[1].position == (0.002, 0.0, 0.0)
    assert cell.instances["g"].gripper_function is kb.GripperFunction.GRASP
    assert cell.facts == (("gripper_type", ("g", "grasp")),)
    assert cell.type_of("g") == "gripper" and cell.type_of("grasp") == "gripper_function"


@pytest.mark.parametrize(
    "bad, line, needle",
    [
        # (replacement in GOOD, expected line, expected words)
        (("<lock_type>twist", "<lock_type>twisty"), 6, "<lock_type> value must be one of"),
        (("0 0 0.1</position>", "0 0.1</position>"), 4, "<position>"),
        (("<connector_type>bnc</connector_type>", ""), 3, '<electrical_connector name="bnc-obj">'),
        (('<tool_rack name="rack"/>', '<tool_rack name="g"/>'), 11, "duplicated value"),
        (('name="bnc-obj"', 'name="Bnc"'), 3, "<electrical_connector"),
        (("<instances>", "<instances><solid_object name='x'/>"), 2, "abstract"),
    ],
)
def test_schema_errors_name_line_and_element(bad, line, needle):
    errors = _errors(GOOD.replace(*bad))
    assert any(e.startswith(f"<string>:{line}: ") and needle in e for e in errors), errors


@pytest.mark.parametrize(
    "fact, needle",
    [
        ('<fact predicate="held" args="g"/>', "undeclared predicate 'held'"),
        ('<fact predicate="tool_empty" args="g rack"/>', "takes 1 argument(s)"),
        ('<fact predicate="tool_empty" args="nobody"/>', "unknown instance 'nobody'"),
        ('<fact predicate="tool_empty" args="rack"/>', "?t must be a tool, 'rack' is a tool_rack"),
        ('<fact predicate="holding" args="g rack"/>', None),  # tool_rack is a solid_object: ok
    ],
)
def test_fact_semantics(fact, needle):
    doc = GOOD.replace("</facts>", f"\n{fact}</facts>")
    if needle is None:
        kb.load_knowledge(kb.PREDICATES_PATH, doc)
        return
    errors = _errors(doc)
    assert len(errors) == 1 and errors[0].startswith("<string>:14: <fact>") and needle in errors[0]


def test_reference_to_wrong_type_and_bad_xml_and_file_name(tmp_path):
    (err,) = _errors(GOOD.replace("<rack>rack</rack>", "<rack>g</rack>"))
    assert err.startswith("<string>:11: <gripper name=\"g\"> refers to 'g'")
    path = tmp_path / "scene.xml"
    path.write_text("<knowledge_cell>\n<instances>\n</knowledge_cell>")
    (err,) = _errors(path)
    assert err.startswith(f"{path}:3: not well-formed XML")


def test_generated_module_matches_schema():
    """The checked-in classes are what the generator makes of the current XSD."""
    fresh = ast.dump(ast.parse(kb.generate_source()))
    assert fresh == ast.dump(ast.parse(open(gen.__file__).read()))


def test_generated_classes_follow_xsd_inheritance():
    schema = kb.load_schema()
    for name, cls in gen.CLASSES.items():
        xsd = schema.types[name]
        base = xsd.base_type
        if base is not None and base.is_complex() and base.name:
            assert cls.__bases__ == (gen.CLASSES[base.local_name],), name
        fields = {f.name for f in dataclasses.fields(cls)}
        want = set(xsd.attributes) | {e.name for e in xsd.content.iter_elements()}
        assert fields == want, name
    with pytest.raises(TypeError):
        kb.ElectricalConnector(name="c")  # connector_type and lock_type are required


def test_pddl_types_mirror_schema():
    parents = kb.pddl_type_parents()
    assert parents["gripper"] == "tool" and parents["port"] == "location"
    assert parents["electrical_connector"] == "solid_object" and parents["solid_object"] == "object"
    # every solid-object element is a PDDL type, and each class's base is its PDDL parent
    for cls in gen.CLASSES.values():
        if issubclass(cls, gen.SolidObject) and cls is not gen.SolidObject:
            assert parents[cls.ELEMENT] == cls.__bases__[0].ELEMENT
    assert kb.is_subtype("gripper", "solid_object") and not kb.is_subtype("tool", "gripper")
    assert kb.pddl_constants() == {
        "grasp": "gripper_function",
        "drive": "gripper_function",
        "suction": "gripper_function",
    }
    assert "gripper - tool" in kb.pddl_types_text().splitlines()


def test_assembly_scene_is_valid_for_several_sizes():
    for n in (0, 1, 6):
        cell = kb.load_knowledge(kb.PREDICATES_PATH, kb.assembly_scene_xml(n, n_fasteners=2))
        conns = [o for o in cell.instances.values() if isinstance(o, kb.ElectricalConnector)]
        assert len(conns) == n and len(cell.goal) == 2 + n
