"""bttamp.synthesis: GR(1) reactive synthesis and the keyframe push-recovery game.

Thesis §3.2.2, §3.3.2, §3.3.3. See docs/synthesis.md.
"""

from bttamp.synthesis._arena import BIG as BIG
from bttamp.synthesis._arena import AbstractArena as AbstractArena
from bttamp.synthesis._arena import GraphArena as GraphArena
from bttamp.synthesis._check import CheckError as CheckError
from bttamp.synthesis._check import check_counterstrategy as check_counterstrategy
from bttamp.synthesis._check import check_spec_strategy as check_spec_strategy
from bttamp.synthesis._check import check_strategy as check_strategy
from bttamp.synthesis._compile import CompiledSpec as CompiledSpec
from bttamp.synthesis._compile import compile_spec as compile_spec
from bttamp.synthesis._decide import KeyframeMemory as KeyframeMemory
from bttamp.synthesis._decide import KeyframeSynthesis as KeyframeSynthesis
from bttamp.synthesis._decide import KeyframeTables as KeyframeTables
from bttamp.synthesis._decide import decision_maker as decision_maker
from bttamp.synthesis._decide import explain_counterstrategy as explain_counterstrategy
from bttamp.synthesis._decide import export_tables as export_tables
from bttamp.synthesis._decide import initial_memory as initial_memory
from bttamp.synthesis._decide import keyframe_name as keyframe_name
from bttamp.synthesis._decide import keyframe_step as keyframe_step
from bttamp.synthesis._decide import synthesize_keyframe as synthesize_keyframe
from bttamp.synthesis._expr import Const as Const
from bttamp.synthesis._expr import Expr as Expr
from bttamp.synthesis._expr import Op as Op
from bttamp.synthesis._expr import Table as Table
from bttamp.synthesis._expr import Var as Var
from bttamp.synthesis._expr import conj as conj
from bttamp.synthesis._expr import disj as disj
from bttamp.synthesis._keyframe import VARIANTS as VARIANTS
from bttamp.synthesis._keyframe import KeyframeArena as KeyframeArena
from bttamp.synthesis._keyframe import KeyframeGameConfig as KeyframeGameConfig
from bttamp.synthesis._keyframe import keyframe_spec as keyframe_spec
from bttamp.synthesis._keyframe import random_feasibility as random_feasibility
from bttamp.synthesis._keyframe import steady_cells as steady_cells
from bttamp.synthesis._keyframe import velocity_rule as velocity_rule
from bttamp.synthesis._slugs import SlugsSyntaxError as SlugsSyntaxError
from bttamp.synthesis._slugs import parse_slugs as parse_slugs
from bttamp.synthesis._slugs import read_slugs as read_slugs
from bttamp.synthesis._slugs import write_slugs as write_slugs
from bttamp.synthesis._solve import CounterStrategy as CounterStrategy
from bttamp.synthesis._solve import Solution as Solution
from bttamp.synthesis._solve import Strategy as Strategy
from bttamp.synthesis._solve import solve as solve
from bttamp.synthesis._spec import Spec as Spec
from bttamp.synthesis._spec import Variable as Variable

__all__ = [
    "BIG",
    "AbstractArena",
    "CheckError",
    "CompiledSpec",
    "Const",
    "CounterStrategy",
    "Expr",
    "GraphArena",
    "KeyframeArena",
    "KeyframeGameConfig",
    "KeyframeMemory",
    "KeyframeSynthesis",
    "KeyframeTables",
    "Op",
    "SlugsSyntaxError",
    "Solution",
    "Spec",
    "Strategy",
    "Table",
    "VARIANTS",
    "Var",
    "Variable",
    "check_counterstrategy",
    "check_spec_strategy",
    "check_strategy",
    "compile_spec",
    "conj",
    "decision_maker",
    "disj",
    "explain_counterstrategy",
    "export_tables",
    "initial_memory",
    "keyframe_name",
    "keyframe_spec",
    "keyframe_step",
    "parse_slugs",
    "random_feasibility",
    "read_slugs",
    "solve",
    "steady_cells",
    "synthesize_keyframe",
    "velocity_rule",
    "write_slugs",
]
