"""The collision model against pybullet's own collision check of the same geometry, and the octree
built from a capture: table and robot removed, hidden backs filled, the target's neighbourhood cleared."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from motion_scenes import BASE_POSE, BulletScene, Shape

from caver_cli.config import load_config
from caver_cli.motion import MotionPlanner, poses
from caver_cli.robots.panda import panda_model

CFG = load_config()
BOX = Shape("box", (0.10, 0.10, 0.20), (0.5, 0.0))


@pytest.fixture(scope="module")
def box_scene():
    scene = BulletScene([BOX])
    observation = scene.capture(CFG.camera, scene.model.home_q, np.random.default_rng(0))
    yield scene, observation
    scene.close()


@pytest.fixture(scope="module")
def planner():
    return MotionPlanner(panda_model(BASE_POSE), CFG.motion, seed=0)


def test_free_in_the_model_is_free_in_pybullet(planner):
    """Random arm configurations near the table: whenever the model (robot hulls + rod, table box,
    the configured paddings) says free, pybullet finds no contact, and every pybullet contact is a
    collision in the model."""
    from caver_cli.motion.collision import CollisionScene

    env = planner.map_settings
    box = np.eye(4)
    box[:3, 3] = (np.array(env.table.lower) + np.array(env.table.upper)) / 2
    scene_model = CollisionScene(planner.robot, (planner.kinematics.to_base(box),
                                                 np.array(env.table.upper) - np.array(env.table.lower)),
                                 np.zeros((0, 3)), resolution_m=0.01, padding_m=CFG.motion.padding_m)
    bullet = BulletScene([])
    try:
        rng = np.random.default_rng(3)
        free = contact = 0
        for q in rng.uniform(planner.kinematics.lower, planner.kinematics.upper, (600, 7)):
            hits = bullet.collisions(q)
            model_free = scene_model.is_free(q)
            if model_free:
                free += 1
                assert hits == [], f"model says free, pybullet finds {hits} at {q.tolist()}"
            if hits:
                contact += 1
                assert not model_free
        assert free > 100 and contact > 100  # both kinds were exercised
    finally:
        bullet.close()


def test_the_octree_holds_what_the_camera_saw(box_scene, planner):
    scene, observation = box_scene
    env = planner.environment(observation, scene.model.home_q)
    full = env.scene()
    kin = planner.kinematics
    top = np.array([0.5, 0.0, 0.625 + 0.20])
    inside = kin.solve(poses.impact_pose(top - [0, 0, 0.08], np.array([0, 0, 1.0]), 0.0, 0.0),
                       scene.model.home_q, free_roll=True, tolerance_m=5e-4, tolerance_rad=2e-3,
                       max_iterations=200)
    above = kin.solve(poses.impact_pose(top + [0, 0, 0.10], np.array([0, 0, 1.0]), 0.0, 0.0),
                      scene.model.home_q, free_roll=True, tolerance_m=5e-4, tolerance_rad=2e-3,
                      max_iterations=200)
    assert scene.collisions(inside) and not scene.collisions(above)
    assert ("tool_rod", "octree") in full.collisions(inside)
    assert full.is_free(above)


def test_the_robot_is_removed_from_its_own_cloud(box_scene, planner):
    scene, observation = box_scene
    home = scene.model.home_q
    assert planner.environment(observation, home).scene().is_free(home)
    unfiltered = MotionPlanner(scene.model, dataclasses.replace(CFG.motion, self_filter_m=0.0), seed=0)
    collisions = unfiltered.environment(observation, home).scene().collisions(home)
    assert any(pair[1] == "octree" for pair in collisions)  # the arm was in view


def test_the_table_is_a_box_not_octree_points(planner):
    scene = BulletScene([])
    try:
        observation = scene.capture(CFG.camera, scene.model.home_q, np.random.default_rng(1))
        fresh = MotionPlanner(scene.model, CFG.motion, seed=0)
        env = fresh.environment(observation, scene.model.home_q)
        assert len(env.points_world) == 0
        assert env.scene().is_free(scene.model.home_q)
    finally:
        scene.close()


def test_the_hidden_back_of_an_object_is_occupied(box_scene, planner):
    """The camera looks from +x and above: the box's -x side is never seen, yet every point inside
    the box within ``occlusion_fill_m`` of its visible surface (along the camera ray) is occupied."""
    from scipy.spatial import cKDTree

    scene, observation = box_scene
    env = planner.environment(observation, scene.model.home_q)
    res = CFG.motion.octree_resolution_m
    camera = observation.extrinsics[:3, 3]
    lower = np.array([0.45, -0.05, 0.625])
    upper = np.array([0.55, 0.05, 0.825])
    # (the bottom table_margin_m of an object is part of the table band, which is not mapped)
    floor = 0.625 + CFG.motion.table_margin_m + res / 2
    grid = np.stack(np.meshgrid(np.linspace(0.455, 0.545, 8), np.linspace(-0.045, 0.045, 8),
                                np.linspace(floor, 0.82, 8)), -1).reshape(-1, 3)
    rays = grid - camera
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    with np.errstate(divide="ignore"):
        entry = np.max(np.minimum((lower - camera) / rays, (upper - camera) / rays), axis=1)
    depth = np.linalg.norm(grid - camera, axis=1) - entry  # how far behind the visible surface
    occupied = env.occupied(grid)
    seen, _ = cKDTree(env.observed_world).query(grid)
    within = depth < CFG.motion.occlusion_fill_m - res
    hidden_back = (grid[:, 0] < 0.47) & (grid[:, 2] < 0.8)
    assert np.all(occupied[within])
    assert np.all(seen[hidden_back] > 2 * res)  # the camera never saw the back ...
    assert np.mean(occupied[hidden_back]) > 0.5  # ... but most of it is occupied
    assert not np.any(env.occupied(grid + [0, 0.3, 0]))  # and beside the box nothing is


def test_the_target_neighbourhood_is_cleared_only_on_request(box_scene, planner):
    scene, observation = box_scene
    env = planner.environment(observation, scene.model.home_q)
    target = np.array([0.5, 0.0, 0.825])
    near = np.linalg.norm(env.points_world - target, axis=1) <= CFG.motion.clear_radius_m
    assert near.sum() > 20
    assert env.scene(target, CFG.motion.clear_radius_m).n_points == len(env.points_world) - near.sum()
    assert env.scene().n_points == len(env.points_world)


def test_the_map_is_built_once_per_observation(box_scene, planner):
    scene, observation = box_scene
    env = planner.environment(observation, scene.model.home_q)
    assert planner.environment(observation, scene.model.home_q) is env
    other = scene.capture(CFG.camera, scene.model.home_q, np.random.default_rng(5))
    assert planner.environment(other, scene.model.home_q) is not env
