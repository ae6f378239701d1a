"""Strike planning end to end on rendered captures of table-top scenes, judged by pybullet.

The planner sees only the RGB-D observation (octree from the depth image); pybullet checks every
state of every returned path against the real geometry (table, objects, the arm itself, the rod).
"""

from __future__ import annotations

import time
from collections import Counter

import numpy as np
import pytest
from motion_scenes import BulletScene, Candidate, random_shapes, reachable

from caver_cli.config import load_config
from caver_cli.motion import FAILURE_REASONS, MotionPlan, MotionPlanner, PlanFailure, StrikePlan

CFG = load_config()
M = CFG.motion


def check_plan(scene: BulletScene, planner: MotionPlanner, plan: StrikePlan, candidate, start: np.ndarray):
    """Everything a strike plan promises, checked independently."""
    path = plan.path
    np.testing.assert_array_equal(path[0], start)
    np.testing.assert_array_equal(path[-1], plan.goal_q)
    assert np.max(np.abs(np.diff(path, axis=0))) <= M.path_check_step_rad + 1e-9
    assert np.all(path >= planner.kinematics.lower) and np.all(path <= planner.kinematics.upper)
    assert scene.path_collisions(path) == [], "pybullet finds a collision on the path"
    scene.set_q(plan.goal_q)
    tcp = scene.tcp_pose()
    n = candidate.normal / np.linalg.norm(candidate.normal)
    assert np.linalg.norm(tcp[:3, 3] - (candidate.point + M.standoff_m * n)) < 5e-3
    assert np.degrees(np.arccos(np.clip(tcp[:3, 2] @ -n, -1, 1))) < 1.0
    np.testing.assert_allclose(plan.standoff_pose, tcp, atol=1e-5)
    # the final approach runs along the tool axis onto the stand-off
    tips = []
    for q in path[plan.approach_start:]:
        scene.set_q(q)
        tips.append(scene.tcp_pose()[:3, 3])
    tips = np.array(tips)
    off_axis = (tips - tcp[:3, 3]) - np.outer((tips - tcp[:3, 3]) @ tcp[:3, 2], tcp[:3, 2])
    assert np.max(np.linalg.norm(off_axis, axis=1)) < 2e-3


@pytest.mark.slow
def test_reachable_candidates_get_collision_free_plans():
    """>= 95 % of the candidates the brute-force judge can reach get a plan; every plan is
    collision-free in pybullet and ends within 5 mm of the stand-off; failures name a known reason."""
    tally: Counter[str] = Counter()
    missed = []
    for index in range(5):
        rng = np.random.default_rng(200 + index)
        scene = BulletScene(random_shapes(rng, int(rng.integers(3, 7))))
        try:
            home = scene.model.home_q
            observation = scene.capture(CFG.camera, home, rng)
            planner = MotionPlanner(scene.model, M, seed=index)
            for candidate in scene.candidates(observation, rng, 30):
                result = planner.plan_strike(observation, candidate, home)
                if isinstance(result, StrikePlan):
                    check_plan(scene, planner, result, candidate, home)
                    tally["planned"] += 1
                    continue
                assert result.reason in FAILURE_REASONS and len(result.reason.encode()) <= 64
                assert result.message
                # "unreachable" is a proof (the reach bound); the judge double-checks the other reasons
                if result.reason != "unreachable" and reachable(scene.collides, planner.kinematics, candidate, M, rng):
                    tally["missed"] += 1
                    missed.append((result.reason, result.message))
                else:
                    tally["not reachable"] += 1
        finally:
            scene.close()
    reachable_count = tally["planned"] + tally["missed"]
    assert reachable_count >= 60, tally  # enough to resolve 95 %
    assert tally["planned"] >= 0.95 * reachable_count, (tally, missed)


@pytest.mark.slow
def test_unreachable_candidates_fail_fast_with_a_reason():
    rng = np.random.default_rng(7)
    scene = BulletScene(random_shapes(rng, 3))
    try:
        home = scene.model.home_q
        observation = scene.capture(CFG.camera, home, rng)
        planner = MotionPlanner(scene.model, M, seed=0)
        planner.environment(observation, home)  # the map is built once per capture, not per candidate
        cases = {
            "far side of the table": (Candidate(np.array([1.15, 0.3, 0.625]), np.array([0, 0, 1.0])),
                                      "unreachable"),
            "underside": (Candidate(np.array([0.5, 0.0, 0.80]), np.array([0.1, 0, -1.0])),
                          "normal_out_of_range"),
            "far face pointing away": (Candidate(np.array([0.70, 0.2, 0.70]), np.array([1.0, 0, 0])),
                                       "faces_away"),
            "far corner, from above": (Candidate(np.array([0.73, 0.35, 0.77]), np.array([0, 0, 1.0])),
                                       "ik_failed"),
            "near face pointing away": (Candidate(np.array([0.38, 0.1, 0.70]), np.array([1.0, 0, 0])),
                                        "faces_away"),
        }
        for name, (candidate, reason) in cases.items():
            t0 = time.perf_counter()
            result = planner.plan_strike(observation, candidate, home)
            elapsed = time.perf_counter() - t0
            assert isinstance(result, PlanFailure) and result.reason == reason, (name, result)
            assert elapsed < 0.5, (name, elapsed)
            assert not reachable(scene.collides, planner.kinematics, candidate, M, rng), name
    finally:
        scene.close()


@pytest.mark.slow
def test_strike_after_strike_then_home():
    """From one stand-off to the next candidate's and back home, on the same capture."""
    rng = np.random.default_rng(11)
    scene = BulletScene(random_shapes(rng, 5))
    try:
        home = scene.model.home_q
        observation = scene.capture(CFG.camera, home, rng)
        planner = MotionPlanner(scene.model, M, seed=3)
        q = home
        done = 0
        for candidate in scene.candidates(observation, rng, 40):
            plan = planner.plan_strike(observation, candidate, q)
            if isinstance(plan, StrikePlan):
                check_plan(scene, planner, plan, candidate, q)
                q = plan.goal_q
                done += 1
                if done == 4:
                    break
        assert done == 4
        back = planner.plan_to(home, observation, q)
        assert isinstance(back, MotionPlan), back
        assert scene.path_collisions(back.path) == []
        np.testing.assert_array_equal(back.path[-1], home)
    finally:
        scene.close()


def test_plan_records_fit_the_store():
    """The plan's tool pose is (x, y, z, qx, qy, qz, qw) and matches the stand-off pose."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(5)
    scene = BulletScene([])
    try:
        home = scene.model.home_q
        observation = scene.capture(CFG.camera, home, rng)
        planner = MotionPlanner(scene.model, M, seed=0)
        plan = planner.plan_strike(observation, Candidate(np.array([0.5, 0.1, 0.625]), np.array([0, 0, 1.0])), home)
        assert isinstance(plan, StrikePlan), plan
        pose7 = plan.tool_pose
        np.testing.assert_allclose(pose7[:3], plan.standoff_pose[:3, 3])
        np.testing.assert_allclose(Rotation.from_quat(pose7[3:]).as_matrix(), plan.standoff_pose[:3, :3], atol=1e-9)
        assert plan.ik_s > 0 and plan.plan_s > 0 and -np.pi <= plan.roll <= np.pi
    finally:
        scene.close()
