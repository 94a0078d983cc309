"""BehaviorTree.CPP v4 XML: reading a Groot2-style file, round trips, and every build error."""

import pathlib
import re

import pytest
from bt_scripted import REGISTRY, A, C

from bttamp import bt

DATA = pathlib.Path(__file__).parent / "data"
FILE = DATA / "attach_end_effector.xml"


def line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


def signature(tree: bt.Tree):
    """Everything that decides how a built tree runs (locations excluded)."""

    def value(v):
        return ("key", v.name) if isinstance(v, bt.Key) else ("lit", repr(v.value))

    return [
        (
            n.type,
            n.parent,
            n.name,
            tuple((k, value(v)) for k, v in n.values.items()),
            repr(sorted(n.params.items())),
        )
        for n in tree.nodes
    ]


def test_reads_a_groot_style_file():
    doc = bt.read_xml(FILE)
    reg = bt.registry_from_models(doc)
    tree = bt.build(doc, reg)
    text = FILE.read_text()
    assert tree.main == "AttachEndEffector" and list(doc.trees) == [
        "AttachEndEffector",
        "MoveToRack",
    ]
    by_type = {}
    for n in tree.nodes:
        by_type.setdefault(n.type, []).append(n)
    move = by_type["CartesianMove"][0]
    assert move.values["goal"] == bt.Key("tool_rack")  # rack="{tool_rack}" at the SubTree
    assert move.values["speed"] == bt.Key("speed")  # _autoremap: same name in the parent
    assert move.source.meta == {"_uid": "7"} and move.source.loc.line == line_of(
        text, "CartesianMove goal"
    )
    assert dict(by_type["Parallel"][0].params) == {"K": 1, "F": 1}  # BT.CPP default failure_count
    assert by_type["Timeout"][0].params["T"] == 4.0
    assert by_type["ToolChanger"][0].values["lock"].value is True
    insert = by_type["Insert"][0]
    assert insert.model.category == "Action" and insert.values["depth"].value == 0.015
    assert insert.source.loc == bt.Loc(str(FILE), line_of(text, 'ID="Insert"'))
    assert tree.schema["wrench"] == bt.Float and tree.schema["tool_rack"] == bt.Str
    assert [n.type for n in tree.nodes[:3]] == ["Sequence", "SubTree", "ReactiveFallback"]


def test_round_trip_keeps_meaning():
    doc = bt.read_xml(FILE)
    reg = bt.registry_from_models(doc)
    once = bt.to_xml(doc)
    again = bt.parse_xml(once, "once.xml")
    assert signature(bt.build(again, reg)) == signature(bt.build(doc, reg))
    assert bt.to_xml(again) == once  # writing is a fixpoint
    assert again.trees["AttachEndEffector"].children[0].ports["_autoremap"] == "true"


def test_python_tree_round_trip():
    desc = bt.ReactiveFallback(
        bt.Sequence(C(12), bt.RetryUntilSuccessful(A(0), 3), bt.Repeat(A(1), -1)),
        bt.Parallel(A(2), bt.Timeout(A(3), 1.5), bt.ForceSuccess(A(4)), success_count=2),
        bt.SequenceWithMemory(
            bt.Inverter(A(5)), bt.KeepRunningUntilFailure(A(6)), bt.ForceFailure(A(7))
        ),
        bt.Fallback(
            bt.RunOnce(A(8)), bt.Precondition(bt.Leaf("Sleep", msec=250), "flag != 0", "RUNNING")
        ),
        bt.Slot(4, name="slot"),
        name="root",
    )
    tree = bt.build(desc, REGISTRY)
    xml = bt.to_xml(tree)
    assert '<A id="0" script="{script}" step="{step}"/>' in xml and "<TreeNodesModel>" in xml
    back = bt.parse_xml(xml)
    assert signature(bt.build(back, REGISTRY)) == signature(tree)
    reg = bt.registry_from_models(back)  # the written models are enough to build it again
    assert [n.type for n in bt.build(back, reg).nodes] == [n.type for n in tree.nodes]


def test_subtree_literals_and_private_keys():
    xml = """<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main">
    <Sequence>
      <SubTree ID="Step" k="3" out="{result}"/>
      <SubTree ID="Step" k="{kk}" out="{=}"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="Step">
    <Sequence>
      <SetK k="{k}" out="{out}" scratch="{tmp}"/>
    </Sequence>
  </BehaviorTree>
</root>"""
    reg = bt.Registry()
    reg.action(
        "SetK", bt.Input("k", bt.Int), bt.Output("out", bt.Int), bt.Output("scratch", bt.Float)
    )
    tree = bt.build(bt.parse_xml(xml), reg)
    first, second = [n for n in tree.nodes if n.type == "SetK"]
    assert first.values["k"] == bt.Lit(3, "3") and first.values["out"] == bt.Key("result")
    assert second.values["k"] == bt.Key("kk") and second.values["out"] == bt.Key("out")
    assert (
        first.values["scratch"].name.startswith("Step@")
        and first.values["scratch"] != second.values["scratch"]
    )


ERRORS = [
    ("<Sequence>\n<Foo/>\n</Sequence>", 4, r"unknown node type 'Foo'.*known:"),
    (
        "<Repeat>\n<AlwaysSuccess/>\n</Repeat>",
        3,
        r"node Repeat .*'num_cycles'.*missing required port",
    ),
    (
        '<Timeout msec="soon">\n<AlwaysSuccess/>\n</Timeout>',
        3,
        r"node Timeout.*'soon' is not a valid float",
    ),
    (
        '<Sequence>\n<SetX x="{x}"/>\n<IsX x="{x}"/>\n</Sequence>',
        5,
        r"bad port type.*'x' is float here but int at t.xml:4",
    ),
    ('<SubTree ID="Nope"/>', 3, r"unknown subtree 'Nope'"),
    (
        "<Inverter>\n<AlwaysSuccess/>\n<AlwaysSuccess/>\n</Inverter>",
        3,
        r"node Inverter.*wrong child count 2",
    ),
    ("<Sequence/>", 3, r"wrong child count 0"),
    ('<AlwaysSuccess speed="1"/>', 3, r"unknown port 'speed'"),
    ('<SetX x="4"/>', 3, r"output port needs a blackboard key"),
    ("<RunOnce>\n<AlwaysSuccess/>\n</RunOnce>", 3, r"then_skip"),
    ('<Sequence _skipIf="a==1">\n<AlwaysSuccess/>\n</Sequence>', 3, r"_skipIf.*not supported"),
]


@pytest.mark.parametrize("body,line,pattern", ERRORS)
def test_build_errors_name_file_line_and_node(body, line, pattern):
    xml = f'<root BTCPP_format="4">\n<BehaviorTree ID="Main">\n{body}\n</BehaviorTree>\n</root>'
    reg = bt.Registry()
    reg.action("SetX", bt.Output("x", bt.Int))
    reg.condition("IsX", bt.Input("x", bt.Float))
    with pytest.raises((ValueError, TypeError)) as err:
        bt.build(bt.parse_xml(xml, "t.xml"), reg)
    msg = str(err.value)
    assert msg.startswith(f"t.xml:{line}:"), msg
    assert re.search(pattern, msg), msg


def test_recursive_subtrees():
    xml = """<root BTCPP_format="4" main_tree_to_execute="Main">
<BehaviorTree ID="Main"><Sequence><SubTree ID="B"/></Sequence></BehaviorTree>
<BehaviorTree ID="B"><Inverter><SubTree ID="Main"/></Inverter></BehaviorTree>
</root>"""
    with pytest.raises(
        ValueError, match=r"^r.xml:3: node SubTree.*recursive subtrees Main -> B -> Main"
    ):
        bt.build(bt.parse_xml(xml, "r.xml"))


@pytest.mark.parametrize(
    "xml,pattern",
    [
        (
            '<root BTCPP_format="4">\n<BehaviorTree ID="M">\n<Sequence>\n</root>',
            r"^m.xml:4: malformed XML",
        ),
        (
            '<root BTCPP_format="3">\n<BehaviorTree ID="M"><AlwaysSuccess/></BehaviorTree></root>',
            r"^m.xml:1: .*only BehaviorTree.CPP v4",
        ),
        (
            '<root BTCPP_format="4">\n<BehaviorTree ID="M"><AlwaysSuccess/><AlwaysSuccess/></BehaviorTree></root>',
            r"^m.xml:2: .*wrong child count 2",
        ),
        (
            '<root BTCPP_format="4">\n<include path="x.xml"/></root>',
            r"^m.xml:2: <include> is not supported",
        ),
    ],
)
def test_file_errors(xml, pattern):
    with pytest.raises(ValueError, match=pattern):
        bt.parse_xml(xml, "m.xml")
