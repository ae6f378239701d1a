"""Impact poses: where the tool tip waits before a strike and which way the tool points.

A candidate is a surface point with its outward normal (world frame). The tool strikes along the
inward normal, so its axis (the TCP's +z) is ``-normal``; the tip waits ``standoff_m`` out along
the normal (the spring-loaded rod covers that gap when it fires). The roll about the tool axis does
not change the strike, so it is a free parameter the planner searches over.

Pure numpy: nothing here needs the kinematics libraries.
"""

from __future__ import annotations

import math

import numpy as np

_DOWN = np.array([0.0, 0.0, -1.0])


def unit(vector: np.ndarray) -> np.ndarray:
    """``vector`` scaled to length 1; a ValueError for a zero or non-finite vector."""
    v = np.asarray(vector, dtype=float).reshape(3)
    norm = float(np.linalg.norm(v))
    if not np.isfinite(norm) or norm < 1e-9:
        raise ValueError(f"not a direction: {v.tolist()}")
    return v / norm


def tool_angle_from_down_deg(normal: np.ndarray) -> float:
    """Angle (degrees) between the tool axis a strike at ``normal`` needs and straight down.

    0 for a horizontal top face (the tool points down), 90 for a vertical side face, 180 for an
    underside. The planner rejects candidates beyond ``motion.max_normal_angle_deg``.
    """
    cos = float(np.clip(np.dot(-unit(normal), _DOWN), -1.0, 1.0))
    return math.degrees(math.acos(cos))


def heading_from_robot_deg(normal: np.ndarray, point: np.ndarray, base: np.ndarray) -> float:
    """Angle (degrees, 0..180) between the tool axis's horizontal heading (-normal, projected on the
    table) and the horizontal direction from the robot base to ``point``: 0 when the tool strikes away
    from the robot, 180 when it would have to point back at it. 0 for a vertical tool axis."""
    axis = -unit(normal)[:2]
    out = np.asarray(point, float)[:2] - np.asarray(base, float)[:2]
    if np.linalg.norm(axis) < 1e-9 or np.linalg.norm(out) < 1e-9:
        return 0.0
    cos = float(np.dot(axis, out) / (np.linalg.norm(axis) * np.linalg.norm(out)))
    return math.degrees(math.acos(np.clip(cos, -1.0, 1.0)))


def reference_x(axis: np.ndarray) -> np.ndarray:
    """The roll-zero x axis for a tool pointing along ``axis``: world +x projected off the axis
    (world +y when the axis is nearly along x), so roll angles mean the same for every candidate."""
    z = unit(axis)
    ref = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    return unit(ref - np.dot(ref, z) * z)


def impact_pose(point: np.ndarray, normal: np.ndarray, standoff_m: float, roll: float) -> np.ndarray:
    """The stand-off TCP pose (4x4, world) for striking ``point`` along ``-normal``.

    The origin is ``standoff_m`` out along the normal; +z is the inward normal; +x is
    :func:`reference_x` rotated by ``roll`` (radians) about +z.
    """
    n = unit(normal)
    z = -n
    x0 = reference_x(z)
    y0 = np.cross(z, x0)
    x = math.cos(roll) * x0 + math.sin(roll) * y0
    pose = np.eye(4)
    pose[:3, 0] = x
    pose[:3, 1] = np.cross(z, x)
    pose[:3, 2] = z
    pose[:3, 3] = np.asarray(point, dtype=float).reshape(3) + standoff_m * n
    return pose


def roll_of(pose: np.ndarray) -> float:
    """The roll (radians, in (-pi, pi]) of a TCP pose about its own +z, as :func:`impact_pose` defines it."""
    z = pose[:3, 2]
    x0 = reference_x(z)
    y0 = np.cross(unit(z), x0)
    return math.atan2(float(np.dot(pose[:3, 0], y0)), float(np.dot(pose[:3, 0], x0)))


def roll_angles(count: int) -> np.ndarray:
    """``count`` rolls evenly spaced over a full turn, starting at 0."""
    if count < 1:
        raise ValueError("at least one roll is needed")
    return 2.0 * math.pi * np.arange(count) / count


def retreat(pose: np.ndarray, distance_m: float) -> np.ndarray:
    """``pose`` moved ``distance_m`` back along its own tool axis (-z)."""
    out = np.array(pose, dtype=float)
    out[:3, 3] -= distance_m * out[:3, 2]
    return out
