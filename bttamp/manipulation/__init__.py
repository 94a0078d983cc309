"""bttamp.manipulation: arm kinematics, control and skills for the UR10e assembly scene."""

from bttamp.manipulation._arm_control import CompliantController, dls
from bttamp.manipulation._compliance import (
    ComplianceGains,
    compliance_twist,
    payload_gravity_wrench,
    pose_error6,
    wrench_to_object,
)
from bttamp.manipulation._fiducials import MarkerDetection, detect_markers
from bttamp.manipulation._kinematics import ArmKinematics, IKResult, pose_error, se3

__all__ = [
    "ArmKinematics",
    "ComplianceGains",
    "CompliantController",
    "IKResult",
    "MarkerDetection",
    "compliance_twist",
    "detect_markers",
    "dls",
    "payload_gravity_wrench",
    "pose_error",
    "pose_error6",
    "se3",
    "wrench_to_object",
]
