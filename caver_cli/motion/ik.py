"""Arm kinematics with pinocchio: the TCP frame, forward kinematics, damped least-squares IK.

The URDF is reduced to the arm joints (the fingers are locked where they hold the rod) and a
``caver_tcp`` frame is added at the tool tip. Everything pinocchio computes is in the robot base
frame; this class converts to and from the world frame at its boundary, so callers only ever see
world poses. pinocchio is imported when an :class:`ArmKinematics` is built, never at package import.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from caver_cli.robots.base import RobotModel

#: damped least squares: squared damping and the largest joint step per iteration (rad)
_DAMPING = 1e-4
_MAX_STEP_RAD = 0.4
#: stop a solve whose error has not shrunk by 1 % over this many iterations (it is stuck at a limit)
_STALL_ITERATIONS = 12


class ArmKinematics:
    """The arm of ``robot`` as pinocchio sees it, with the TCP frame ``caver_tcp``."""

    TCP_FRAME = "caver_tcp"

    def __init__(self, robot: RobotModel) -> None:
        import pinocchio as pin

        self._pin = pin
        full = pin.buildModelFromUrdf(str(robot.urdf))
        geometry = pin.buildGeomFromUrdf(full, str(robot.urdf), pin.GeometryType.COLLISION,
                                         package_dirs=[str(robot.package_dir)])
        missing = [name for name in robot.arm_joints if not full.existJointName(name)]
        if missing:
            raise ValueError(f"{robot.urdf} has no joint(s) {missing}")
        locked = [j for j in range(1, full.njoints) if full.names[j] not in robot.arm_joints]
        if len(locked) != len(robot.gripper_q):
            raise ValueError(f"{len(locked)} non-arm joints in {robot.urdf} but {len(robot.gripper_q)} "
                             "gripper_q values to lock them at")
        q_ref = pin.neutral(full)
        for joint, value in zip(locked, robot.gripper_q):
            q_ref[full.joints[joint].idx_q] = value
        self.model, self.geometry = pin.buildReducedModel(full, geometry, locked, q_ref)
        names = tuple(self.model.names[j] for j in range(1, self.model.njoints))
        if names != tuple(robot.arm_joints) or self.model.nq != len(robot.arm_joints):
            raise ValueError(f"reduced model joints {names} differ from the arm joints {robot.arm_joints}")
        if not self.model.existFrame(robot.flange_frame):
            raise ValueError(f"{robot.urdf} has no frame '{robot.flange_frame}'")
        flange_id = self.model.getFrameId(robot.flange_frame)
        flange = self.model.frames[flange_id]
        tcp_in_joint = flange.placement * pin.SE3(np.asarray(robot.tcp_offset, float))
        self.tcp_id = self.model.addFrame(pin.Frame(self.TCP_FRAME, flange.parentJoint, flange_id,
                                                    tcp_in_joint, pin.FrameType.OP_FRAME))
        self.tcp_joint = flange.parentJoint
        self.data = self.model.createData()
        self.nq = self.model.nq
        self.lower = np.asarray(robot.lower, float).copy()
        self.upper = np.asarray(robot.upper, float).copy()
        self.base_pose = np.asarray(robot.base_pose, float).copy()
        self.base_inv = np.linalg.inv(self.base_pose)
        # reach bound: by the triangle inequality the last joint's origin is never further from the
        # first joint's origin than the sum of the distances between consecutive joint origins
        self.shoulder = self.model.jointPlacements[1].translation.copy()
        self.reach_m = float(sum(np.linalg.norm(self.model.jointPlacements[j].translation)
                                 for j in range(2, self.model.njoints)))
        self._last_joint_in_tcp = tcp_in_joint.inverse().translation.copy()
        #: distance from the last joint's origin to the tool tip
        self.tool_reach_m = float(np.linalg.norm(self._last_joint_in_tcp))

    # frames ------------------------------------------------------------------------------
    def to_base(self, world: np.ndarray) -> np.ndarray:
        """A world pose (4x4) or points (N,3) in the robot base frame."""
        return _transform(self.base_inv, world)

    def to_world(self, base: np.ndarray) -> np.ndarray:
        """A base-frame pose (4x4) or points (N,3) in the world frame."""
        return _transform(self.base_pose, base)

    def forward(self, q: np.ndarray) -> None:
        """Forward kinematics of every joint and frame at ``q`` into ``self.data``."""
        self._pin.framesForwardKinematics(self.model, self.data, np.asarray(q, float))

    def tcp_pose(self, q: np.ndarray) -> np.ndarray:
        """The tool tip pose (4x4, world) at joint angles ``q``."""
        self.forward(q)
        return self.base_pose @ self.data.oMf[self.tcp_id].homogeneous

    def within_reach(self, tcp_world: np.ndarray) -> bool:
        """False when no roll of ``tcp_world`` puts the last joint within the arm's reach bound.

        A necessary condition only (cheap and never wrong in rejecting): the roll about the tool
        axis moves the last joint's origin on a circle; its closest point to the shoulder must be
        within :attr:`reach_m`.
        """
        pose = self.to_base(tcp_world)
        z = pose[:3, 2]
        offset = self._last_joint_in_tcp
        centre = pose[:3, 3] + offset[2] * z
        radius = math.hypot(offset[0], offset[1])
        d = self.shoulder - centre
        along = float(np.dot(d, z))
        across = float(np.linalg.norm(d - along * z))
        return math.hypot(along, across - radius) <= self.reach_m + 1e-6

    # inverse kinematics --------------------------------------------------------------------
    def solve(self, tcp_world: np.ndarray, seed: np.ndarray, *, free_roll: bool, tolerance_m: float,
              tolerance_rad: float, max_iterations: int) -> np.ndarray | None:
        """Joint angles within the limits that put the TCP at ``tcp_world``, or None.

        Damped least squares on the SE(3) log error in the TCP frame (pinocchio's own IK pattern),
        clipped to the joint limits after every step. ``free_roll`` drops the rotation about the
        tool axis from the task, so any roll is accepted (a 5-D task).
        """
        pin = self._pin
        target = pin.SE3(self.to_base(tcp_world))
        q = np.clip(np.asarray(seed, float), self.lower, self.upper)
        rows = [0, 1, 2, 3, 4] if free_roll else [0, 1, 2, 3, 4, 5]
        damping = _DAMPING * np.eye(len(rows))
        best = math.inf
        since_best = 0
        for _ in range(max_iterations):
            pin.computeJointJacobians(self.model, self.data, q)
            pin.updateFramePlacement(self.model, self.data, self.tcp_id)
            error_pose = self.data.oMf[self.tcp_id].actInv(target)
            err = pin.log6(error_pose).vector
            pos_err = float(np.linalg.norm(err[:3]))
            rot_err = float(np.linalg.norm(err[3:5] if free_roll else err[3:]))
            if pos_err < tolerance_m and rot_err < tolerance_rad:
                return q
            total = pos_err + 0.1 * rot_err
            if total < 0.99 * best:
                best, since_best = total, 0
            else:
                since_best += 1
                if since_best >= _STALL_ITERATIONS:
                    return None
            jac = pin.getFrameJacobian(self.model, self.data, self.tcp_id, pin.ReferenceFrame.LOCAL)
            jac = (pin.Jlog6(error_pose) @ jac)[rows]
            e = err[rows]
            step = jac.T @ np.linalg.solve(jac @ jac.T + damping, e)
            largest = float(np.max(np.abs(step)))
            if largest > _MAX_STEP_RAD:
                step *= _MAX_STEP_RAD / largest
            q = np.clip(q + step, self.lower, self.upper)
        return None

    def conditioning(self, q: np.ndarray) -> float:
        """How well the arm can move the tool tip at ``q``: translational manipulability
        ``sqrt(det(J J^T))`` times the normalised margin ``4 (q-l)(u-q)/(u-l)^2`` of the joint
        closest to a limit (1 at mid-range, 0 at a limit). Larger is better."""
        pin = self._pin
        q = np.asarray(q, float)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacement(self.model, self.data, self.tcp_id)
        jac = pin.getFrameJacobian(self.model, self.data, self.tcp_id,
                                   pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
        manipulability = math.sqrt(max(float(np.linalg.det(jac @ jac.T)), 0.0))
        span = self.upper - self.lower
        margin = float(np.min(4.0 * (q - self.lower) * (self.upper - q) / span**2))
        return manipulability * max(margin, 0.0)

    def link_placements(self, q: np.ndarray) -> Any:
        """pinocchio joint placements (base frame) at ``q``, for the collision model."""
        self.forward(q)
        return self.data.oMi


def _transform(matrix: np.ndarray, value: np.ndarray) -> np.ndarray:
    """``matrix`` applied to a pose (4x4) or to points (N,3)."""
    value = np.asarray(value, float)
    if value.shape == (4, 4):
        return matrix @ value
    return value @ matrix[:3, :3].T + matrix[:3, 3]
