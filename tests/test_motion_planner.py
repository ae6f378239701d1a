"""OMPL planning: dense paths, an obstacle between start and goal is avoided (judged by pybullet),
and a query without a path ends with the ``no_path`` reason within the time limit."""

from __future__ import annotations

import time

import numpy as np
import pytest
from motion_scenes import BulletScene, Candidate, Shape

from caver_cli.config import load_config
from caver_cli.errors import PlanningError
from caver_cli.motion import MotionPlan, MotionPlanner, PlanFailure, poses
from caver_cli.motion.planner import JointPlanner, PlannerSettings, densify

CFG = load_config()
#: a wall across the front of the table, between the robot's left and right
WALL = Shape("box", (0.40, 0.04, 0.40), (0.48, 0.0))


def test_densify_bounds_the_joint_step_and_keeps_the_waypoints():
    waypoints = np.array([[0.0, 0, 0], [0.5, -0.2, 0], [0.5, -0.2, 0.031], [0.5, -0.2, 0.031]])
    path = densify(waypoints, 0.01)
    assert np.max(np.abs(np.diff(path, axis=0))) <= 0.01 + 1e-12
    for w in waypoints:
        assert np.min(np.max(np.abs(path - w), axis=1)) < 1e-12
    np.testing.assert_array_equal(path[0], waypoints[0])
    np.testing.assert_array_equal(path[-1], waypoints[-1])


@pytest.fixture(scope="module")
def wall():
    scene = BulletScene([WALL])
    planner = MotionPlanner(scene.model, CFG.motion, seed=0)
    kin = planner.kinematics
    down = np.array([0, 0, 1.0])
    ends = []
    for y in (0.3, -0.3):
        pose = poses.impact_pose(np.array([0.45, y, 0.70]), down, 0.0, 0.0)
        ends.append(kin.solve(pose, scene.model.home_q, free_roll=True, tolerance_m=5e-4, tolerance_rad=2e-3,
                              max_iterations=200))
    start, goal = ends
    observation = scene.capture(CFG.camera, start, np.random.default_rng(0))
    yield scene, planner, observation, start, goal
    scene.close()


def test_an_obstacle_between_start_and_goal_is_avoided(wall):
    scene, planner, observation, start, goal = wall
    assert not scene.collisions(start) and not scene.collisions(goal)
    straight = densify(np.stack([start, goal]), CFG.motion.path_check_step_rad)
    assert scene.path_collisions(straight), "the straight joint-space line must hit the wall"
    plan = planner.plan_to(goal, observation, start)
    assert isinstance(plan, MotionPlan), plan
    assert plan.method == "RRTConnect"
    np.testing.assert_array_equal(plan.path[0], start)
    np.testing.assert_array_equal(plan.path[-1], goal)
    assert np.max(np.abs(np.diff(plan.path, axis=0))) <= CFG.motion.path_check_step_rad + 1e-9
    assert np.all(plan.path >= planner.kinematics.lower) and np.all(plan.path <= planner.kinematics.upper)
    assert scene.path_collisions(plan.path) == []


def test_a_strike_behind_the_wall_goes_around_it(wall):
    scene, planner, observation, start, _ = wall
    target = Candidate(np.array([0.45, -0.25, 0.625]), np.array([0, 0, 1.0]))  # the table behind the wall
    plan = planner.plan_strike(observation, target, start)
    assert not isinstance(plan, PlanFailure), plan
    assert scene.path_collisions(plan.path) == []
    scene.set_q(plan.goal_q)
    assert np.linalg.norm(scene.tcp_pose()[:3, 3] - (target.point + CFG.motion.standoff_m * target.normal)) < 5e-3


@pytest.mark.parametrize("algorithm", ["RRTConnect", "RRT"])
def test_both_planners_go_through_a_passage(algorithm):
    """A 7-D slab blocks the straight line except through a passage at |q1| > 0.6. (Plain RRT is
    selectable but slow among the Panda's obstacles: ~25 s around a wall RRTConnect passes in 0.2 s.)"""
    planner = JointPlanner(-np.ones(7), np.ones(7), PlannerSettings(algorithm, 5.0, 0.003, 0.1, 0.01), seed=0)
    start, goal = np.r_[-0.5, np.zeros(6)], np.r_[0.5, np.zeros(6)]

    def is_free(q):
        return not (abs(q[0]) < 0.1 and abs(q[1]) < 0.6)

    result = planner.plan(start, [goal], is_free)
    path = result.path
    assert result.goal_index == 0 and result.method == algorithm
    assert all(is_free(q) for q in path)
    assert np.max(np.abs(path[:, 1])) > 0.6  # it went through the passage
    assert not planner.straight_line_is_free(start, goal, is_free)


def test_no_path_is_a_planning_error_within_the_time_limit():
    lower, upper = -np.ones(7), np.ones(7)
    settings = PlannerSettings("RRTConnect", 0.3, 0.003, 0.1, 0.01)
    planner = JointPlanner(lower, upper, settings, seed=0)
    start, goal = np.full(7, -0.8), np.full(7, 0.8)

    def is_free(q):  # two islands: nothing connects them
        return min(np.linalg.norm(q - start), np.linalg.norm(q - goal)) < 0.5

    t0 = time.perf_counter()
    with pytest.raises(PlanningError) as err:
        planner.plan(start, [goal], is_free)
    assert err.value.reason == "no_path"
    assert time.perf_counter() - t0 < 0.3 + 0.5


def test_the_planner_returns_the_goal_it_reached():
    """The best goal sits in a closed pocket (free inside a shell): the path ends at the other one."""
    lower, upper = -np.ones(7), np.ones(7)
    planner = JointPlanner(lower, upper, PlannerSettings("RRTConnect", 2.0, 0.003, 0.1, 0.01), seed=0)
    start = np.zeros(7)
    goals = [np.full(7, 0.6), np.full(7, -0.5)]

    def is_free(q):
        return not 0.2 < np.linalg.norm(q - goals[0]) < 0.4

    result = planner.plan(start, goals, is_free)
    assert result.goal_index == 1 and result.method == "RRTConnect"
    np.testing.assert_array_equal(result.path[-1], goals[1])


_REPLAY = """
import hashlib, sys
import numpy as np
sys.path.insert(0, {tests!r})
from motion_scenes import BulletScene, Candidate, Shape
from caver_cli.config import load_config
from caver_cli.motion import MotionPlanner
cfg = load_config()
scene = BulletScene([Shape("box", (0.40, 0.04, 0.40), (0.48, 0.0))])
start = np.array({start!r})
observation = scene.capture(cfg.camera, start, np.random.default_rng(0))
planner = MotionPlanner(scene.model, cfg.motion, seed=7)
plan = planner.plan_strike(observation, Candidate(np.array([0.45, -0.25, 0.625]), np.array([0, 0, 1.0])), start)
print(plan.method, hashlib.sha256(plan.path.tobytes()).hexdigest())
"""


def test_a_seed_replays_the_same_plan_in_a_fresh_process(wall):
    """Same seed, fresh process: the same searched path, byte for byte."""
    import subprocess
    import sys
    from pathlib import Path

    _, _, _, start, _ = wall
    script = _REPLAY.format(tests=str(Path(__file__).parent), start=start.tolist())
    runs = [subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
            for _ in range(2)]
    assert runs[0] == runs[1]
    assert runs[0].startswith("RRTConnect ")  # the wall forces a search, so OMPL's seeding is exercised


def test_importing_motion_loads_no_heavy_library():
    import subprocess
    import sys

    code = ("import sys, caver_cli.motion; "
            "print([m for m in ('pinocchio', 'coal', 'ompl', 'pybullet', 'open3d', 'torch') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@pytest.mark.parametrize(("key", "value", "match"), [
    ("rolls", 0, "motion.rolls must be positive"),
    ("padding_m", -0.01, "motion.padding_m must not be negative"),
    ("max_normal_angle_deg", 200.0, r"motion.max_normal_angle_deg must be in \(0, 180\]"),
    ("table_upper", (1.25, -0.6, 0.625), "motion.table_lower .* must be below motion.table_upper"),
    ("validity_resolution", 0.9, "far too coarse"),
])
def test_impossible_motion_settings_are_config_errors(key, value, match):
    import dataclasses

    from motion_scenes import BASE_POSE

    from caver_cli.errors import ConfigError
    from caver_cli.robots.panda import panda_model

    with pytest.raises(ConfigError, match=match):
        MotionPlanner(panda_model(BASE_POSE), dataclasses.replace(CFG.motion, **{key: value}), seed=0)


def test_joint_readings_just_outside_the_limits_are_clipped_but_far_outside_is_an_error():
    planner = JointPlanner(-np.ones(7), np.ones(7), PlannerSettings("RRTConnect", 1.0, 0.003, 0.1, 0.01), seed=0)
    start = np.r_[1.0005, np.zeros(6)]
    result = planner.plan(start, [np.zeros(7)], lambda q: bool(np.all(np.abs(q) <= 1)))
    np.testing.assert_array_equal(result.path[0], start)
    with pytest.raises(ValueError, match="outside the joint limits"):
        planner.plan(np.r_[1.1, np.zeros(6)], [np.zeros(7)], lambda q: True)
