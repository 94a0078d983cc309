"""Classes generated from knowledge_cell.xsd by `_codegen.py`. Do not edit by hand."""

import dataclasses
import enum
from typing import ClassVar


class ConnectorType(enum.StrEnum):
    """The `ConnectorType` XSD type."""

    DSUB = "dsub"
    IEC = "iec"
    BNC = "bnc"
    ETHERNET = "ethernet"
    HDMI = "hdmi"
    USB = "usb"


class LockType(enum.StrEnum):
    """Locking mechanics of section 5.5."""

    SCREW = "screw"
    TWIST = "twist"
    TABBED = "tabbed"
    PUSH = "push"
    NULL = "null"


class GripperFunction(enum.StrEnum):
    """Also the PDDL type gripper_function; its values are PDDL constants."""

    GRASP = "grasp"
    DRIVE = "drive"
    SUCTION = "suction"


class TypeName(enum.StrEnum):
    """The PDDL types a predicate parameter may have."""

    OBJECT = "object"
    SOLID_OBJECT = "solid_object"
    ELECTRICAL_CONNECTOR = "electrical_connector"
    TOOL = "tool"
    GRIPPER = "gripper"
    FASTENER = "fastener"
    MODULE = "module"
    TOOL_RACK = "tool_rack"
    LOCATION = "location"
    PORT = "port"
    ROBOT = "robot"
    GRIPPER_FUNCTION = "gripper_function"


@dataclasses.dataclass(frozen=True, kw_only=True)
class Pose:
    """The `Pose` XSD type."""

    XSD_TYPE: ClassVar[str] = "Pose"
    ABSTRACT: ClassVar[bool] = False
    frame: str = "world"
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]


@dataclasses.dataclass(frozen=True, kw_only=True)
class Box:
    """The `Box` XSD type."""

    XSD_TYPE: ClassVar[str] = "Box"
    ABSTRACT: ClassVar[bool] = False
    size: tuple[float, float, float]


@dataclasses.dataclass(frozen=True, kw_only=True)
class Cylinder:
    """The `Cylinder` XSD type."""

    XSD_TYPE: ClassVar[str] = "Cylinder"
    ABSTRACT: ClassVar[bool] = False
    radius: float
    length: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class Sphere:
    """The `Sphere` XSD type."""

    XSD_TYPE: ClassVar[str] = "Sphere"
    ABSTRACT: ClassVar[bool] = False
    radius: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class Mesh:
    """The `Mesh` XSD type."""

    XSD_TYPE: ClassVar[str] = "Mesh"
    ABSTRACT: ClassVar[bool] = False
    file: str


@dataclasses.dataclass(frozen=True, kw_only=True)
class Shape:
    """The `Shape` XSD type."""

    XSD_TYPE: ClassVar[str] = "Shape"
    ABSTRACT: ClassVar[bool] = False
    box: Box | None = None
    cylinder: Cylinder | None = None
    sphere: Sphere | None = None
    mesh: Mesh | None = None


@dataclasses.dataclass(frozen=True, kw_only=True)
class Keypoint:
    """The `Keypoint` XSD type."""

    XSD_TYPE: ClassVar[str] = "Keypoint"
    ABSTRACT: ClassVar[bool] = False
    name: str
    position: tuple[float, float, float]


@dataclasses.dataclass(frozen=True, kw_only=True)
class InsertionParameters:
    """Meet/search/embed/lock parameters (section 5.5)."""

    XSD_TYPE: ClassVar[str] = "InsertionParameters"
    ABSTRACT: ClassVar[bool] = False
    search_radius: float
    meet_force: float
    embed_force: float
    embed_depth: float
    twist_angle: float | None = None


@dataclasses.dataclass(frozen=True, kw_only=True)
class SolidObject:
    """The `SolidObject` XSD type."""

    XSD_TYPE: ClassVar[str] = "SolidObject"
    ELEMENT: ClassVar[str] = "solid_object"
    ABSTRACT: ClassVar[bool] = True
    name: str
    shape: Shape | None = None
    pose: Pose | None = None


@dataclasses.dataclass(frozen=True, kw_only=True)
class ElectricalConnector(SolidObject):
    """The `ElectricalConnector` XSD type."""

    XSD_TYPE: ClassVar[str] = "ElectricalConnector"
    ELEMENT: ClassVar[str] = "electrical_connector"
    ABSTRACT: ClassVar[bool] = False
    connector_type: ConnectorType
    lock_type: LockType
    keypoint: tuple[Keypoint, ...] = ()
    insertion: InsertionParameters | None = None


@dataclasses.dataclass(frozen=True, kw_only=True)
class Tool(SolidObject):
    """The `Tool` XSD type."""

    XSD_TYPE: ClassVar[str] = "Tool"
    ELEMENT: ClassVar[str] = "tool"
    ABSTRACT: ClassVar[bool] = False
    rack: str | None = None
    changer_offset: Pose | None = None


@dataclasses.dataclass(frozen=True, kw_only=True)
class Gripper(Tool):
    """The `Gripper` XSD type."""

    XSD_TYPE: ClassVar[str] = "Gripper"
    ELEMENT: ClassVar[str] = "gripper"
    ABSTRACT: ClassVar[bool] = False
    gripper_function: GripperFunction
    stroke: float | None = None
    max_force: float | None = None


@dataclasses.dataclass(frozen=True, kw_only=True)
class Fastener(SolidObject):
    """The `Fastener` XSD type."""

    XSD_TYPE: ClassVar[str] = "Fastener"
    ELEMENT: ClassVar[str] = "fastener"
    ABSTRACT: ClassVar[bool] = False
    thread: str
    torque: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class Module(SolidObject):
    """The `Module` XSD type."""

    XSD_TYPE: ClassVar[str] = "Module"
    ELEMENT: ClassVar[str] = "module"
    ABSTRACT: ClassVar[bool] = False
    fastener: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True, kw_only=True)
class ToolRack(SolidObject):
    """The `ToolRack` XSD type."""

    XSD_TYPE: ClassVar[str] = "ToolRack"
    ELEMENT: ClassVar[str] = "tool_rack"
    ABSTRACT: ClassVar[bool] = False
    fiducial_id: int | None = None


@dataclasses.dataclass(frozen=True, kw_only=True)
class Location(SolidObject):
    """The `Location` XSD type."""

    XSD_TYPE: ClassVar[str] = "Location"
    ELEMENT: ClassVar[str] = "location"
    ABSTRACT: ClassVar[bool] = False


@dataclasses.dataclass(frozen=True, kw_only=True)
class Port(Location):
    """The `Port` XSD type."""

    XSD_TYPE: ClassVar[str] = "Port"
    ELEMENT: ClassVar[str] = "port"
    ABSTRACT: ClassVar[bool] = False
    accepts: ConnectorType


@dataclasses.dataclass(frozen=True, kw_only=True)
class Robot(SolidObject):
    """The `Robot` XSD type."""

    XSD_TYPE: ClassVar[str] = "Robot"
    ELEMENT: ClassVar[str] = "robot"
    ABSTRACT: ClassVar[bool] = False
    base_frame: str | None = None


@dataclasses.dataclass(frozen=True, kw_only=True)
class Parameter:
    """The `Parameter` XSD type."""

    XSD_TYPE: ClassVar[str] = "Parameter"
    ABSTRACT: ClassVar[bool] = False
    name: str
    type: TypeName


@dataclasses.dataclass(frozen=True, kw_only=True)
class PredicateDeclaration:
    """The `PredicateDeclaration` XSD type."""

    XSD_TYPE: ClassVar[str] = "PredicateDeclaration"
    ABSTRACT: ClassVar[bool] = False
    name: str
    parameter: tuple[Parameter, ...] = ()


@dataclasses.dataclass(frozen=True, kw_only=True)
class Fact:
    """The `Fact` XSD type."""

    XSD_TYPE: ClassVar[str] = "Fact"
    ABSTRACT: ClassVar[bool] = False
    predicate: str
    args: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True, kw_only=True)
class Predicates:
    """The `Predicates` XSD type."""

    XSD_TYPE: ClassVar[str] = "Predicates"
    ABSTRACT: ClassVar[bool] = False
    predicate: tuple[PredicateDeclaration, ...] = ()


@dataclasses.dataclass(frozen=True, kw_only=True)
class Instances:
    """The `Instances` XSD type."""

    XSD_TYPE: ClassVar[str] = "Instances"
    ABSTRACT: ClassVar[bool] = False
    solid_object: tuple[SolidObject, ...] = ()


@dataclasses.dataclass(frozen=True, kw_only=True)
class Facts:
    """The `Facts` XSD type."""

    XSD_TYPE: ClassVar[str] = "Facts"
    ABSTRACT: ClassVar[bool] = False
    fact: tuple[Fact, ...] = ()


CLASSES = {
    "Pose": Pose,
    "Box": Box,
    "Cylinder": Cylinder,
    "Sphere": Sphere,
    "Mesh": Mesh,
    "Shape": Shape,
    "Keypoint": Keypoint,
    "InsertionParameters": InsertionParameters,
    "SolidObject": SolidObject,
    "ElectricalConnector": ElectricalConnector,
    "Tool": Tool,
    "Gripper": Gripper,
    "Fastener": Fastener,
    "Module": Module,
    "ToolRack": ToolRack,
    "Location": Location,
    "Port": Port,
    "Robot": Robot,
    "Parameter": Parameter,
    "PredicateDeclaration": PredicateDeclaration,
    "Fact": Fact,
    "Predicates": Predicates,
    "Instances": Instances,
    "Facts": Facts,
}
ENUMS = {
    "ConnectorType": ConnectorType,
    "LockType": LockType,
    "GripperFunction": GripperFunction,
    "TypeName": TypeName,
}
