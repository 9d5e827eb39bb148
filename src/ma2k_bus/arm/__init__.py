"""The MA2000 arm: model file, unit mapping, forward and inverse kinematics."""

from ma2k_bus.arm.kinematics import (IkSolution, Pose, fk_frames, gripper_pose, ik, ik_candidates,
                                     ik_nearest, orientation_angles, orientation_matrix, pose_of,
                                     wrist_centre)
from ma2k_bus.arm.model import JOINT_NAMES, ArmModel, Joint, arm_from_dict, load_arm

__all__ = ["JOINT_NAMES", "ArmModel", "IkSolution", "Joint", "Pose", "arm_from_dict", "fk_frames",
           "gripper_pose", "ik", "ik_candidates", "ik_nearest", "load_arm", "orientation_angles",
           "orientation_matrix", "pose_of", "wrist_centre"]
