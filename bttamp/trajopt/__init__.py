"""bttamp.trajopt: whole-body trajectory optimisation for Cassie (thesis §3.3.6, eq. 3.5-3.7).

Stages: casadi RNEA/CRBA of the rigid TO model (_dynamics, _cassie_model, _cassie_functions);
Hermite-Simpson tables (_collocation); the OWS NLP of eq. 3.5 (_ows, _nlp); MuJoCo re-checks
(_verify); candidate keyframe transitions from T_SE (_candidates); the parallel, resumable gait
library and its TO-feasibility table (_library); online interpolation of primitives
(_interpolate); left-right mirroring of coordinates, transitions and NLP vectors (_mirror);
the second refinement stage, primitives tracked by the walking controller in MJX (_tracking,
casadi-free so that it runs on GPU nodes).
"""

from bttamp.trajopt._candidates import Candidate as Candidate
from bttamp.trajopt._candidates import CandidateSpec as CandidateSpec
from bttamp.trajopt._candidates import crossed_leg_cells as crossed_leg_cells
from bttamp.trajopt._candidates import make_candidates as make_candidates
from bttamp.trajopt._candidates import wide_step_cells as wide_step_cells
from bttamp.trajopt._cassie_functions import DEFAULT_COLLISION_PAIRS as DEFAULT_COLLISION_PAIRS
from bttamp.trajopt._cassie_functions import CassieFunctions as CassieFunctions
from bttamp.trajopt._cassie_functions import CollisionPair as CollisionPair
from bttamp.trajopt._cassie_functions import cassie_functions as cassie_functions
from bttamp.trajopt._cassie_model import CassieTOModel as CassieTOModel
from bttamp.trajopt._cassie_model import LoopConstraint as LoopConstraint
from bttamp.trajopt._cassie_model import cassie_to_model as cassie_to_model
from bttamp.trajopt._cassie_model import cassie_to_spec as cassie_to_spec
from bttamp.trajopt._cassie_model import home_configuration as home_configuration
from bttamp.trajopt._collocation import HERMITE_SIMPSON as HERMITE_SIMPSON
from bttamp.trajopt._collocation import TRAPEZOIDAL as TRAPEZOIDAL
from bttamp.trajopt._collocation import CollocationTable as CollocationTable
from bttamp.trajopt._collocation import collocation_defects as collocation_defects
from bttamp.trajopt._collocation import hermite_interpolate as hermite_interpolate
from bttamp.trajopt._collocation import interval_slices as interval_slices
from bttamp.trajopt._collocation import mesh_size as mesh_size
from bttamp.trajopt._collocation import mesh_times as mesh_times
from bttamp.trajopt._collocation import quadrature_weights as quadrature_weights
from bttamp.trajopt._dynamics import Kinematics as Kinematics
from bttamp.trajopt._dynamics import com_position_velocity as com_position_velocity
from bttamp.trajopt._dynamics import crba as crba
from bttamp.trajopt._dynamics import kinematics as kinematics
from bttamp.trajopt._dynamics import passive_force as passive_force
from bttamp.trajopt._dynamics import point_jacobian as point_jacobian
from bttamp.trajopt._dynamics import point_position as point_position
from bttamp.trajopt._dynamics import point_velocity_acceleration as point_velocity_acceleration
from bttamp.trajopt._dynamics import quat_to_mat as quat_to_mat
from bttamp.trajopt._dynamics import rnea as rnea
from bttamp.trajopt._interpolate import interpolate_primitives as interpolate_primitives
from bttamp.trajopt._interpolate import primitive_state as primitive_state
from bttamp.trajopt._library import LIBRARY_VERSION as LIBRARY_VERSION
from bttamp.trajopt._library import RECHECKS as RECHECKS
from bttamp.trajopt._library import GaitLibrary as GaitLibrary
from bttamp.trajopt._library import LibraryError as LibraryError
from bttamp.trajopt._library import feasibility_table as feasibility_table
from bttamp.trajopt._library import load_library as load_library
from bttamp.trajopt._library import order_candidates as order_candidates
from bttamp.trajopt._library import recheck_library as recheck_library
from bttamp.trajopt._library import save_library as save_library
from bttamp.trajopt._library import solve_chunk as solve_chunk
from bttamp.trajopt._library import solve_library as solve_library
from bttamp.trajopt._mirror import mirror_coordinates as mirror_coordinates
from bttamp.trajopt._mirror import mirror_transition as mirror_transition
from bttamp.trajopt._mirror import mirror_vector as mirror_vector
from bttamp.trajopt._ows import TABLES as TABLES
from bttamp.trajopt._ows import Keyframe as Keyframe
from bttamp.trajopt._ows import OWSConfig as OWSConfig
from bttamp.trajopt._ows import OWSProblem as OWSProblem
from bttamp.trajopt._ows import OWSSolution as OWSSolution
from bttamp.trajopt._ows import Transition as Transition
from bttamp.trajopt._tracking import TrackConfig as TrackConfig
from bttamp.trajopt._tracking import euler_zyx_quat as euler_zyx_quat
from bttamp.trajopt._tracking import to_full_state as to_full_state
from bttamp.trajopt._tracking import track_primitives as track_primitives
from bttamp.trajopt._tracking import track_verdict as track_verdict
from bttamp.trajopt._tracking import tracking_inputs as tracking_inputs
from bttamp.trajopt._tree import JOINT_BALL as JOINT_BALL
from bttamp.trajopt._tree import JOINT_FREE as JOINT_FREE
from bttamp.trajopt._tree import JOINT_HINGE as JOINT_HINGE
from bttamp.trajopt._tree import JOINT_SLIDE as JOINT_SLIDE
from bttamp.trajopt._tree import KinematicTree as KinematicTree
from bttamp.trajopt._tree import tree_from_mujoco as tree_from_mujoco
from bttamp.trajopt._verify import verify_solution as verify_solution

__all__ = [
    "Candidate",
    "CandidateSpec",
    "crossed_leg_cells",
    "make_candidates",
    "wide_step_cells",
    "LIBRARY_VERSION",
    "GaitLibrary",
    "LibraryError",
    "feasibility_table",
    "load_library",
    "save_library",
    "solve_chunk",
    "solve_library",
    "order_candidates",
    "recheck_library",
    "RECHECKS",
    "interpolate_primitives",
    "primitive_state",
    "OWSConfig",
    "Keyframe",
    "Transition",
    "OWSSolution",
    "OWSProblem",
    "TABLES",
    "verify_solution",
    "TrackConfig",
    "euler_zyx_quat",
    "to_full_state",
    "track_primitives",
    "track_verdict",
    "tracking_inputs",
    "mirror_coordinates",
    "mirror_transition",
    "mirror_vector",
    "CassieFunctions",
    "CollisionPair",
    "DEFAULT_COLLISION_PAIRS",
    "cassie_functions",
    "CollocationTable",
    "HERMITE_SIMPSON",
    "TRAPEZOIDAL",
    "collocation_defects",
    "hermite_interpolate",
    "interval_slices",
    "mesh_size",
    "mesh_times",
    "quadrature_weights",
    "CassieTOModel",
    "LoopConstraint",
    "cassie_to_model",
    "cassie_to_spec",
    "home_configuration",
    "Kinematics",
    "com_position_velocity",
    "crba",
    "kinematics",
    "passive_force",
    "point_jacobian",
    "point_position",
    "point_velocity_acceleration",
    "quat_to_mat",
    "rnea",
    "JOINT_BALL",
    "JOINT_FREE",
    "JOINT_HINGE",
    "JOINT_SLIDE",
    "KinematicTree",
    "tree_from_mujoco",
]
