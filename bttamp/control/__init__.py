"""Tracking controllers for Cassie: virtual-constraint PD, passivity-based, swing feet.

Thesis §3.4.1 (Table 3.1, eq. 3.8-3.10) and §4.2-§4.3 (eq. 4.1-4.17).
"""

from bttamp.control._env import (
    WalkingEnv,
    WalkLog,
    command_policy,
    ramp_command,
    stand_walk_stand_command,
    step_command,
    turn_command,
    walk_record,
)
from bttamp.control._footstep import (
    alip_desired_momentum,
    alip_footstep,
    alip_footstep_curve,
    alip_step_time,
    heuristic_footstep,
)
from bttamp.control._indices import CassieIndices, cassie_indices
from bttamp.control._kinematics import CassieKinematics, cassie_kinematics
from bttamp.control._metrics import (
    fall_time,
    footstep_errors,
    lip_orbit_velocity,
    peak_to_valley,
    walk_summary,
)
from bttamp.control._outputs import (
    OUTPUT_NAMES,
    Outputs,
    controlled_actuators,
    controlled_dofs,
    virtual_outputs,
)
from bttamp.control._passivity import (
    closed_loop_residual,
    measured_base_output_rates,
    passivity_torque,
    position_data,
    qpos_rate_fn,
    reduced_model_rate,
    state_data,
)
from bttamp.control._primitive import (
    PrimitiveConfig,
    PrimitiveController,
    PrimitiveReference,
    PrimitiveState,
    com_clock,
    make_primitive_controller,
    outputs_of_data,
    primitive_outputs,
    reference_at,
    reference_at_com,
)
from bttamp.control._reduced import ReducedModel, constraint_map, dof_partition, reduced_model
from bttamp.control._swing import SwingReference, bezier, swing_reference
from bttamp.control._walking import (
    LAW_DEFAULTS,
    WalkCommand,
    WalkingConfig,
    WalkingController,
    WalkingState,
    foot_in_contact,
    make_walking_controller,
    pelvis_yaw_rate,
)

__all__ = [
    "LAW_DEFAULTS",
    "OUTPUT_NAMES",
    "CassieIndices",
    "CassieKinematics",
    "Outputs",
    "ReducedModel",
    "SwingReference",
    "WalkCommand",
    "WalkingConfig",
    "WalkingController",
    "WalkingState",
    "WalkLog",
    "WalkingEnv",
    "alip_desired_momentum",
    "alip_footstep",
    "alip_footstep_curve",
    "alip_step_time",
    "command_policy",
    "ramp_command",
    "stand_walk_stand_command",
    "step_command",
    "turn_command",
    "walk_record",
    "walk_summary",
    "bezier",
    "closed_loop_residual",
    "cassie_indices",
    "cassie_kinematics",
    "constraint_map",
    "controlled_actuators",
    "controlled_dofs",
    "dof_partition",
    "fall_time",
    "footstep_errors",
    "foot_in_contact",
    "heuristic_footstep",
    "lip_orbit_velocity",
    "make_walking_controller",
    "pelvis_yaw_rate",
    "measured_base_output_rates",
    "peak_to_valley",
    "passivity_torque",
    "position_data",
    "state_data",
    "qpos_rate_fn",
    "reduced_model",
    "reduced_model_rate",
    "swing_reference",
    "virtual_outputs",
    "PrimitiveConfig",
    "PrimitiveReference",
    "PrimitiveState",
    "PrimitiveController",
    "primitive_outputs",
    "outputs_of_data",
    "reference_at",
    "reference_at_com",
    "com_clock",
    "make_primitive_controller",
]
