"""Arm kinematics: pinocchio's TCP agrees with pybullet's, IK reaches poses within the limits, the
reach bound never rejects a reachable pose."""

from __future__ import annotations

import numpy as np
import pytest
from motion_scenes import BASE_POSE, BulletScene

from caver_cli.motion import poses
from caver_cli.motion.ik import ArmKinematics
from caver_cli.robots.panda import panda_model

TOL = {"tolerance_m": 5e-4, "tolerance_rad": 2e-3, "max_iterations": 200}


@pytest.fixture(scope="module")
def kin():
    return ArmKinematics(panda_model(BASE_POSE))


@pytest.fixture(scope="module")
def bullet():
    scene = BulletScene([])
    yield scene
    scene.close()


def test_tcp_matches_pybullet(kin, bullet):
    rng = np.random.default_rng(0)
    for q in rng.uniform(kin.lower, kin.upper, (50, 7)):
        bullet.set_q(q)
        np.testing.assert_allclose(kin.tcp_pose(q), bullet.tcp_pose(), atol=1e-6)


def test_the_tcp_is_the_tool_tip(kin):
    """The tip is TOOL_TIP_BEYOND_GRASP_M past the grasp frame along the hand's approach axis."""
    kin.forward(np.zeros(7))
    grasp = kin.base_pose @ kin.data.oMf[kin.model.getFrameId("panda_grasptarget")].homogeneous
    tcp = kin.tcp_pose(np.zeros(7))
    np.testing.assert_allclose(tcp[:3, 3], grasp[:3, 3] + 0.10 * grasp[:3, 2], atol=1e-12)


@pytest.mark.parametrize("free_roll", [False, True])
def test_ik_reaches_poses_within_the_joint_limits(kin, free_roll):
    rng = np.random.default_rng(1)
    home = panda_model(BASE_POSE).home_q
    solved = 0
    targets = [kin.tcp_pose(q) for q in rng.uniform(kin.lower, kin.upper, (60, 7))]
    for target in targets:
        seeds = [home, *rng.uniform(kin.lower, kin.upper, (5, 7))]
        q = next((s for s in (kin.solve(target, seed, free_roll=free_roll, **TOL) for seed in seeds)
                  if s is not None), None)
        if q is None:
            continue
        solved += 1
        assert np.all(q >= kin.lower) and np.all(q <= kin.upper)
        reached = kin.tcp_pose(q)
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 5e-4
        assert np.degrees(np.arccos(np.clip(reached[:3, 2] @ target[:3, 2], -1, 1))) < 0.2
        if not free_roll:
            np.testing.assert_allclose(reached[:3, :3], target[:3, :3], atol=3e-3)
    assert solved >= 0.95 * len(targets)


def test_ik_fails_fast_on_an_unreachable_pose(kin):
    import time

    far = poses.impact_pose(np.array([1.2, 0.0, 0.7]), np.array([1.0, 0, 0]), 0.04, 0.0)
    t0 = time.perf_counter()
    assert kin.solve(far, np.zeros(7), free_roll=True, **TOL) is None
    assert time.perf_counter() - t0 < 0.1


def test_the_reach_bound_never_rejects_a_reachable_pose(kin):
    rng = np.random.default_rng(2)
    for q in rng.uniform(kin.lower, kin.upper, (2000, 7)):
        pose = kin.tcp_pose(q)
        assert kin.within_reach(pose)
        # any roll of a reachable tool axis passes too (the bound ignores the roll)
        spun = pose.copy()
        c, s = np.cos(1.0), np.sin(1.0)
        spun[:3, :3] = pose[:3, :3] @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        assert kin.within_reach(spun)


def test_the_reach_bound_rejects_the_far_side_of_the_table(kin):
    for x in (1.05, 1.2):
        assert not kin.within_reach(poses.impact_pose(np.array([x, 0.0, 0.65]), np.array([0, 0, 1.0]), 0.04, 0))
    assert kin.within_reach(poses.impact_pose(np.array([0.5, 0.0, 0.65]), np.array([0, 0, 1.0]), 0.04, 0))


def test_conditioning_prefers_mid_range(kin):
    home = panda_model(BASE_POSE).home_q
    assert kin.conditioning(home) > 0
    at_limit = home.copy()
    at_limit[3] = kin.upper[3]
    assert kin.conditioning(at_limit) == 0.0
