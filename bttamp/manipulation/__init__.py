"""bttamp.manipulation: arm kinematics, control and skills for the UR10e assembly scene."""

from bttamp.manipulation._fiducials import MarkerDetection, detect_markers
from bttamp.manipulation._kinematics import ArmKinematics, IKResult, pose_error, se3

__all__ = [
    "ArmKinematics",
    "IKResult",
    "MarkerDetection",
    "detect_markers",
    "pose_error",
    "se3",
]
