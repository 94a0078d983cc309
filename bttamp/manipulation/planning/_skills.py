"""The skill node models that the action trees use (thesis Table 5.1).

Each skill is a BehaviorTree.CPP-style Action leaf whose ports are string keys into the
knowledge base (section 5.3.1: the blackboard passes instance names, and the skill pulls the
structured data from the database). The models fix the names and ports only; implementations
(host leaves driving MuJoCo) are supplied to the `Executor` by the skills module, and the tests
supply scripted ones.

Leaves added to Table 5.1: `GripperCommand` (open/close the attached gripper), `NutDriver`
(one nut on a stud, the ports of `manipulation._skills_nut.NutDriver`) and `DriveNuts` (every
stud of a location, `manipulation._assembly.DriveNuts`; the thesis' nut driver "affords a
robot to fasten/unfasten nuts", section 5.1).
"""

from bttamp import bt

_S = bt.Str

SKILLS: dict[str, tuple[bt.Port, ...]] = {
    "CartesianMove": (bt.Input("target", _S), bt.Input("offset", _S, "none")),
    "CompliantMove": (bt.Input("target", _S), bt.Input("offset", _S, "none")),
    "JointMove": (bt.Input("robot", _S), bt.Input("configuration", _S)),
    "ReplayMove": (bt.Input("reference", _S), bt.Input("trajectory", _S)),
    "ToolChanger": (bt.Input("robot", _S), bt.Input("state", _S)),
    "AddFrame": (bt.Input("frame", _S), bt.Input("parent", _S)),
    "RemoveFrame": (bt.Input("frame", _S),),
    "ZeroForceTorque": (bt.Input("robot", _S),),
    "VisualServo": (bt.Input("target", _S),),
    "Insert": (bt.Input("object", _S), bt.Input("target", _S)),
    "Unplug": (bt.Input("object", _S), bt.Input("target", _S)),
    "DetectKeypoints": (bt.Input("object", _S),),
    "KeypointGrasp": (bt.Input("object", _S),),
    "KeypointMove": (bt.Input("object", _S), bt.Input("target", _S)),
    "GripperCommand": (bt.Input("gripper", _S), bt.Input("command", _S)),
    "NutDriver": (bt.Input("stud", _S), bt.Input("direction", _S)),
    "DriveNuts": (bt.Input("location", _S), bt.Input("direction", _S)),
}


def skill_registry() -> bt.Registry:
    """Returns a registry with every skill of `SKILLS` as an Action type."""
    reg = bt.Registry()
    for name, ports in SKILLS.items():
        reg.action(name, *ports)
    return reg
