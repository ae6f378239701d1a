"""The Franka Panda with the impact tool held in its gripper, as both simulator and planner see it.

The impact tool is a rod gripped between the fingers along the hand's approach axis (+z of
``panda_grasptarget``). Its tip, ``TOOL_TIP_BEYOND_GRASP_M`` past the grasp frame, is the tool
centre point; the strike drives the tip further along that axis (the paper's spring-loaded rod).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from caver_cli.robots.base import RobotModel

ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
LOWER = np.array([-2.9671, -1.8326, -2.9671, -3.1416, -2.9671, -0.0873, -2.9671])
UPPER = np.array([2.9671, 1.8326, 2.9671, 0.0, 2.9671, 3.8223, 2.9671])
#: tool pointing straight down over the front of the table
HOME_Q = np.array([0.0, -0.35, 0.0, -2.1, 0.0, 1.75, 0.785])
FLANGE_FRAME = "panda_grasptarget"
#: pybullet link index of ``panda_grasptarget`` in pybullet_data's panda.urdf
FLANGE_LINK_INDEX = 11
FINGER_JOINT_INDICES = (9, 10)
#: finger opening that holds the rod (each finger, metres)
GRIP_Q = (0.008, 0.008)
TOOL_TIP_BEYOND_GRASP_M = 0.10
TOOL_RADIUS_M = 0.007
TOOL_LENGTH_M = 0.14


def panda_urdf() -> Path:
    """pybullet_data's Panda URDF (its meshes use ``package://`` paths relative to its folder)."""
    import pybullet_data

    return Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf"


def tcp_offset() -> np.ndarray:
    """The tool tip relative to the grasp frame (4x4)."""
    offset = np.eye(4)
    offset[2, 3] = TOOL_TIP_BEYOND_GRASP_M
    return offset


def panda_model(base_pose: np.ndarray) -> RobotModel:
    """The Panda-with-impact-tool description for a base standing at ``base_pose`` (4x4, world)."""
    urdf = panda_urdf()
    return RobotModel(urdf=urdf, package_dir=urdf.parent, base_pose=np.asarray(base_pose, float),
                      arm_joints=ARM_JOINTS, lower=LOWER.copy(), upper=UPPER.copy(), home_q=HOME_Q.copy(),
                      flange_frame=FLANGE_FRAME, tcp_offset=tcp_offset(), tool_radius_m=TOOL_RADIUS_M,
                      tool_length_m=TOOL_LENGTH_M, gripper_q=GRIP_Q)
