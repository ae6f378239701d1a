"""Impact poses: the tool axis along the inward normal, the stand-off, the roll convention."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from caver_cli.motion import poses

directions = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1)
angles = st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(directions, angles)
def test_impact_pose_points_the_tool_into_the_surface_at_the_standoff(normal, roll):
    point = np.array([0.5, -0.1, 0.7])
    n = np.asarray(normal) / np.linalg.norm(normal)
    pose = poses.impact_pose(point, np.asarray(normal), 0.04, roll)
    rotation = pose[:3, :3]
    np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-9)
    assert np.linalg.det(rotation) == pytest.approx(1.0)
    np.testing.assert_allclose(pose[:3, 2], -n, atol=1e-9)
    np.testing.assert_allclose(pose[:3, 3], point + 0.04 * n, atol=1e-12)
    np.testing.assert_array_equal(pose[3], [0, 0, 0, 1])


@settings(max_examples=200, deadline=None)
@given(directions, angles)
def test_roll_of_inverts_impact_pose(normal, roll):
    pose = poses.impact_pose(np.zeros(3), np.asarray(normal), 0.04, roll)
    assert math.remainder(poses.roll_of(pose) - roll, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_rolls_rotate_about_the_tool_axis_only():
    normal = np.array([0.3, -0.2, 0.9])
    a = poses.impact_pose(np.zeros(3), normal, 0.04, 0.0)
    b = poses.impact_pose(np.zeros(3), normal, 0.04, math.pi / 2)
    np.testing.assert_allclose(a[:3, 2], b[:3, 2])
    np.testing.assert_allclose(a[:3, 3], b[:3, 3])
    np.testing.assert_allclose(b[:3, 0], a[:3, 1], atol=1e-12)  # +90 deg: new x is old y


def test_tool_angle_from_down():
    assert poses.tool_angle_from_down_deg(np.array([0, 0, 1.0])) == pytest.approx(0.0)
    assert poses.tool_angle_from_down_deg(np.array([1.0, 0, 0])) == pytest.approx(90.0)
    assert poses.tool_angle_from_down_deg(np.array([0, 0, -2.0])) == pytest.approx(180.0)
    assert poses.tool_angle_from_down_deg(np.array([0, 1.0, 1.0])) == pytest.approx(45.0)


def test_roll_angles_and_retreat():
    np.testing.assert_allclose(poses.roll_angles(4), [0, math.pi / 2, math.pi, 3 * math.pi / 2])
    with pytest.raises(ValueError):
        poses.roll_angles(0)
    pose = poses.impact_pose(np.zeros(3), np.array([0, 0, 1.0]), 0.04, 0.3)
    back = poses.retreat(pose, 0.05)
    np.testing.assert_allclose(back[:3, 3], [0, 0, 0.09])
    np.testing.assert_allclose(back[:3, :3], pose[:3, :3])


@pytest.mark.parametrize("bad", [np.zeros(3), np.array([np.nan, 0, 1])])
def test_degenerate_normals_are_rejected(bad):
    with pytest.raises(ValueError, match="not a direction"):
        poses.impact_pose(np.zeros(3), bad, 0.04, 0.0)


def test_heading_from_robot():
    from caver_cli.motion.poses import heading_from_robot_deg

    base = np.zeros(3)
    point = np.array([0.5, 0.0, 0.7])
    assert heading_from_robot_deg(np.array([-1.0, 0, 0]), point, base) == pytest.approx(0.0)  # near face
    assert heading_from_robot_deg(np.array([1.0, 0, 0]), point, base) == pytest.approx(180.0)  # far face
    assert heading_from_robot_deg(np.array([0, 1.0, 0]), point, base) == pytest.approx(90.0)  # side face
    assert heading_from_robot_deg(np.array([0, 0, 1.0]), point, base) == 0.0  # top face: no heading
