"""bttamp.templates: reduced-order locomotion models (thesis §3.2.1, §3.3.1, §3.3.5, §4.2).

Pure JAX, elementwise over broadcastable arrays, jit/vmap friendly; imports nothing else of bttamp.
float32-safe for the online loop; the tests check float64 against scipy solve_ivp.

Conventions (SI units throughout):
- one PIPM axis is (delta, v): delta = CoM minus stance foot on that axis (m), v the CoM velocity;
  omega = sqrt(g / h_apex) (1/s). Sagittal apex: delta = 0; lateral apex: v = 0.
- partitions are per axis, in the nominal direction's frame: sagittal along the walking direction,
  lateral positive toward the side of the stance foot the CoM is on, i.e. world
  y = stance_sign(stance) * lateral (RIGHT stance: +1). Cell index = pos_index * n_vel + vel_index.
- keyframes: Keyframe(sagittal cell, lateral cell, stance); flat index keyframe_index; actions
  Action(sagittal target, lateral target, length class, width class); p_env = (-1, -1) for none.
- ALIP footstep functions return foot minus CoM at touchdown (the thesis's p_foot in eq. 4.4-4.8
  is CoM minus foot); 2D momenta are (L^x, L^y) about the contact; momentum_aligned gives the
  (L^y, -L^x) pairing with the (x, y) position axes.
- results that can fail carry a flag or an int32 result code (RECOVERABLE, ...), never NaN.

PIPM (eq. 3.2), one horizontal axis as (delta = CoM - foot, v):
  pipm_omega, pipm_acceleration, pipm_flow, pipm_flow_3d, surface_height, orbital_energy,
  divergent_components, sagittal_apex, lateral_apex, Apex, time_between_states, time_to_position
Manifolds and Riemannian distance (§3.3.5):
  tangent_manifold, cotangent_manifold, riemannian_distance, SAGITTAL, LATERAL
Recalculation (eq. 3.4), result codes instead of NaN:
  recalculate_apex, Recalculation, apex_speed_eq34, eq34_root, manifold_product_form,
  RECOVERABLE, SWITCH_NOT_REACHED, NEGATIVE_DISCRIMINANT, APEX_NOT_REACHED
One walking step (§3.3.1, eq. 3.3):
  sagittal_switch, Switch, segment_time, segment_feasible, lateral_match, lateral_step,
  LateralMatch, lateral_foot_placement, lateral_foot_placement_eq33, periodic_gait, PeriodicGait
Riemannian partitions (definition 3.3.1):
  PartitionSpec, make_partition, sagittal_partition, lateral_partition, coordinates,
  state_from_coordinates, cell_of, cell_indices, cell_centre, cell_bounds, cell_margin,
  nominal_cell, POSITION_NAMES, VELOCITY_NAMES
Keyframes and T_SE (definitions 3.3.2-3.3.3):
  Keyframe, Action, TransitionConfig, Transition, transition, transition_table,
  keyframe_index, keyframe_from_index, action_index, action_from_index, is_steady_state,
  steady_state_keyframe, apply_perturbation, stance_sign, LEFT, RIGHT, LENGTH_NAMES, WIDTH_NAMES
ALIP (eq. 4.1-4.8):
  alip_omega, alip_dynamics, alip_propagate, momentum_transfer, end_of_step_momentum,
  foot_placement, foot_placement_vz, lateral_momentum_desired, sagittal_momentum_desired,
  momentum_aligned, footstep_2d
Capturability (Koolen et al. 2012):
  capture_radius, max_push_dv, CaptureParams, capture_envelope, lip_orbit_state
"""

from bttamp.templates._alip import alip_dynamics as alip_dynamics
from bttamp.templates._alip import alip_omega as alip_omega
from bttamp.templates._alip import alip_propagate as alip_propagate
from bttamp.templates._alip import end_of_step_momentum as end_of_step_momentum
from bttamp.templates._alip import foot_placement as foot_placement
from bttamp.templates._alip import foot_placement_vz as foot_placement_vz
from bttamp.templates._alip import footstep_2d as footstep_2d
from bttamp.templates._alip import lateral_momentum_desired as lateral_momentum_desired
from bttamp.templates._alip import momentum_aligned as momentum_aligned
from bttamp.templates._alip import momentum_transfer as momentum_transfer
from bttamp.templates._alip import sagittal_momentum_desired as sagittal_momentum_desired
from bttamp.templates._capture import CaptureParams as CaptureParams
from bttamp.templates._capture import capture_envelope as capture_envelope
from bttamp.templates._capture import capture_radius as capture_radius
from bttamp.templates._capture import lip_orbit_state as lip_orbit_state
from bttamp.templates._capture import max_push_dv as max_push_dv
from bttamp.templates._keyframe import LENGTH_NAMES as LENGTH_NAMES
from bttamp.templates._keyframe import WIDTH_NAMES as WIDTH_NAMES
from bttamp.templates._keyframe import Action as Action
from bttamp.templates._keyframe import Keyframe as Keyframe
from bttamp.templates._keyframe import Transition as Transition
from bttamp.templates._keyframe import TransitionConfig as TransitionConfig
from bttamp.templates._keyframe import action_from_index as action_from_index
from bttamp.templates._keyframe import action_index as action_index
from bttamp.templates._keyframe import apply_perturbation as apply_perturbation
from bttamp.templates._keyframe import is_steady_state as is_steady_state
from bttamp.templates._keyframe import keyframe_from_index as keyframe_from_index
from bttamp.templates._keyframe import keyframe_index as keyframe_index
from bttamp.templates._keyframe import steady_state_keyframe as steady_state_keyframe
from bttamp.templates._keyframe import transition as transition
from bttamp.templates._keyframe import transition_table as transition_table
from bttamp.templates._manifold import LATERAL as LATERAL
from bttamp.templates._manifold import SAGITTAL as SAGITTAL
from bttamp.templates._manifold import cotangent_manifold as cotangent_manifold
from bttamp.templates._manifold import riemannian_distance as riemannian_distance
from bttamp.templates._manifold import tangent_manifold as tangent_manifold
from bttamp.templates._partition import POSITION_NAMES as POSITION_NAMES
from bttamp.templates._partition import VELOCITY_NAMES as VELOCITY_NAMES
from bttamp.templates._partition import PartitionSpec as PartitionSpec
from bttamp.templates._partition import cell_bounds as cell_bounds
from bttamp.templates._partition import cell_centre as cell_centre
from bttamp.templates._partition import cell_indices as cell_indices
from bttamp.templates._partition import cell_margin as cell_margin
from bttamp.templates._partition import cell_of as cell_of
from bttamp.templates._partition import coordinates as coordinates
from bttamp.templates._partition import lateral_partition as lateral_partition
from bttamp.templates._partition import make_partition as make_partition
from bttamp.templates._partition import nominal_cell as nominal_cell
from bttamp.templates._partition import sagittal_partition as sagittal_partition
from bttamp.templates._partition import state_from_coordinates as state_from_coordinates
from bttamp.templates._pipm import Apex as Apex
from bttamp.templates._pipm import divergent_components as divergent_components
from bttamp.templates._pipm import lateral_apex as lateral_apex
from bttamp.templates._pipm import orbital_energy as orbital_energy
from bttamp.templates._pipm import pipm_acceleration as pipm_acceleration
from bttamp.templates._pipm import pipm_flow as pipm_flow
from bttamp.templates._pipm import pipm_flow_3d as pipm_flow_3d
from bttamp.templates._pipm import pipm_omega as pipm_omega
from bttamp.templates._pipm import sagittal_apex as sagittal_apex
from bttamp.templates._pipm import surface_height as surface_height
from bttamp.templates._pipm import time_between_states as time_between_states
from bttamp.templates._pipm import time_to_position as time_to_position
from bttamp.templates._recalculation import APEX_NOT_REACHED as APEX_NOT_REACHED
from bttamp.templates._recalculation import NEGATIVE_DISCRIMINANT as NEGATIVE_DISCRIMINANT
from bttamp.templates._recalculation import RECOVERABLE as RECOVERABLE
from bttamp.templates._recalculation import SWITCH_NOT_REACHED as SWITCH_NOT_REACHED
from bttamp.templates._recalculation import Recalculation as Recalculation
from bttamp.templates._recalculation import apex_speed_eq34 as apex_speed_eq34
from bttamp.templates._recalculation import eq34_root as eq34_root
from bttamp.templates._recalculation import manifold_product_form as manifold_product_form
from bttamp.templates._recalculation import recalculate_apex as recalculate_apex
from bttamp.templates._stance import LEFT as LEFT
from bttamp.templates._stance import RIGHT as RIGHT
from bttamp.templates._stance import stance_sign as stance_sign
from bttamp.templates._switching import LateralMatch as LateralMatch
from bttamp.templates._switching import PeriodicGait as PeriodicGait
from bttamp.templates._switching import Switch as Switch
from bttamp.templates._switching import lateral_foot_placement as lateral_foot_placement
from bttamp.templates._switching import lateral_foot_placement_eq33 as lateral_foot_placement_eq33
from bttamp.templates._switching import lateral_match as lateral_match
from bttamp.templates._switching import lateral_step as lateral_step
from bttamp.templates._switching import periodic_gait as periodic_gait
from bttamp.templates._switching import sagittal_switch as sagittal_switch
from bttamp.templates._switching import segment_feasible as segment_feasible
from bttamp.templates._switching import segment_time as segment_time

__all__ = [
    "APEX_NOT_REACHED",
    "LATERAL",
    "LEFT",
    "LENGTH_NAMES",
    "NEGATIVE_DISCRIMINANT",
    "POSITION_NAMES",
    "RECOVERABLE",
    "RIGHT",
    "SAGITTAL",
    "SWITCH_NOT_REACHED",
    "VELOCITY_NAMES",
    "WIDTH_NAMES",
    "Action",
    "Apex",
    "CaptureParams",
    "Keyframe",
    "LateralMatch",
    "PartitionSpec",
    "PeriodicGait",
    "Recalculation",
    "Switch",
    "Transition",
    "TransitionConfig",
    "action_from_index",
    "action_index",
    "alip_dynamics",
    "alip_omega",
    "alip_propagate",
    "apex_speed_eq34",
    "apply_perturbation",
    "capture_envelope",
    "capture_radius",
    "cell_bounds",
    "cell_centre",
    "cell_indices",
    "cell_margin",
    "cell_of",
    "coordinates",
    "cotangent_manifold",
    "divergent_components",
    "end_of_step_momentum",
    "eq34_root",
    "foot_placement",
    "foot_placement_vz",
    "footstep_2d",
    "is_steady_state",
    "keyframe_from_index",
    "keyframe_index",
    "lateral_apex",
    "lateral_foot_placement",
    "lateral_foot_placement_eq33",
    "lateral_match",
    "lateral_momentum_desired",
    "lateral_partition",
    "lateral_step",
    "lip_orbit_state",
    "make_partition",
    "manifold_product_form",
    "max_push_dv",
    "momentum_aligned",
    "momentum_transfer",
    "nominal_cell",
    "orbital_energy",
    "periodic_gait",
    "pipm_acceleration",
    "pipm_flow",
    "pipm_flow_3d",
    "pipm_omega",
    "recalculate_apex",
    "riemannian_distance",
    "sagittal_apex",
    "sagittal_momentum_desired",
    "sagittal_partition",
    "sagittal_switch",
    "segment_feasible",
    "segment_time",
    "stance_sign",
    "state_from_coordinates",
    "steady_state_keyframe",
    "surface_height",
    "tangent_manifold",
    "time_between_states",
    "time_to_position",
    "transition",
    "transition_table",
]
