"""Manipulation skills: connector insertion and removal (thesis §5.5, Fig. 5.4-5.5, Table 5.4)."""

from bttamp.manipulation.skills.insertion_contact import (
    CONTACT_STATES,
    ConnectorParams,
    classify,
    connector_entry,
    contact_model,
    params_from_entry,
)
from bttamp.manipulation.skills.insertion_control import InsertionPlant
from bttamp.manipulation.skills.insertion_edge import EdgeBounds, EdgeSearch, edge_bounds
from bttamp.manipulation.skills.insertion_pbvs import (
    CameraSensor,
    NoisySensor,
    PbvsConfig,
    PbvsMeet,
    make_sensor,
)
from bttamp.manipulation.skills.insertion_phases import (
    PHASES,
    Command,
    InsertionMemory,
    SearchConfig,
)
from bttamp.manipulation.skills.insertion_world import BenchConfig, make_bench

__all__ = [
    "CONTACT_STATES",
    "PHASES",
    "BenchConfig",
    "Command",
    "ConnectorParams",
    "EdgeBounds",
    "EdgeSearch",
    "InsertionMemory",
    "InsertionPlant",
    "SearchConfig",
    "classify",
    "connector_entry",
    "contact_model",
    "edge_bounds",
    "make_bench",
    "params_from_entry",
    "CameraSensor",
    "NoisySensor",
    "PbvsConfig",
    "PbvsMeet",
    "make_sensor",
]
