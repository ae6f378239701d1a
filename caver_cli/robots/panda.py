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
#: the calibration bead on the rod: centre this far behind the tip along the tool axis, its size and colour
MARKER_ABOVE_TIP_M = 0.05
MARKER_RADIUS_M = 0.012
MARKER_RGB = (1.0, 0.0, 1.0)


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


def panda_with_tool_urdf(folder: Path) -> Path:
    """Write pybullet_data's Panda URDF with the impact tool added as links, into ``folder``.

    The rod (link ``impact_tool``) is gripped between the fingers; ``impact_tool_tip`` is the TCP. A
    magenta bead on the rod (``calibration_marker``, visual only, like a painted band) is what
    ``caver calibrate`` finds in the camera images. Mesh paths become absolute so the file works from
    any folder. Returns the written path.
    """
    source = panda_urdf()
    text = source.read_text().replace("package://", f"{source.parent}/")
    centre = TOOL_TIP_BEYOND_GRASP_M - TOOL_LENGTH_M / 2
    geometry = f'<geometry><cylinder radius="{TOOL_RADIUS_M}" length="{TOOL_LENGTH_M}"/></geometry>'
    tool = f"""
  <link name="impact_tool">
    <visual><origin xyz="0 0 {centre}"/>{geometry}
      <material name="tool"><color rgba="0.2 0.2 0.22 1"/></material></visual>
    <collision><origin xyz="0 0 {centre}"/>{geometry}</collision>
    <inertial><mass value="0.05"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-6"/></inertial>
  </link>
  <joint name="impact_tool_joint" type="fixed">
    <parent link="{FLANGE_FRAME}"/><child link="impact_tool"/><origin xyz="0 0 0"/>
  </joint>
  <link name="impact_tool_tip">
    <inertial><mass value="0.0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <joint name="impact_tool_tip_joint" type="fixed">
    <parent link="impact_tool"/><child link="impact_tool_tip"/><origin xyz="0 0 {TOOL_TIP_BEYOND_GRASP_M}"/>
  </joint>
  <link name="calibration_marker">
    <visual><geometry><sphere radius="{MARKER_RADIUS_M}"/></geometry>
      <material name="marker"><color rgba="{' '.join(map(str, MARKER_RGB))} 1"/></material></visual>
    <inertial><mass value="0.0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <joint name="calibration_marker_joint" type="fixed">
    <parent link="impact_tool_tip"/><child link="calibration_marker"/><origin xyz="0 0 {-MARKER_ABOVE_TIP_M}"/>
  </joint>
"""
    out = Path(folder) / "panda_impact_tool.urdf"
    out.write_text(text.replace("</robot>", tool + "</robot>"))
    return out


#: pybullet link indices of the tool links in the URDF written by :func:`panda_with_tool_urdf`
TOOL_LINK_INDEX = 12
TOOL_TIP_LINK_INDEX = 13
MARKER_LINK_INDEX = 14
