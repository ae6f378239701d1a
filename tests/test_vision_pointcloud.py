"""Point clouds: back-projection, open3d normals towards the camera, the table plane (synthetic scenes)."""

from __future__ import annotations

import numpy as np
import pytest

from caver_cli.config import load_config
from caver_cli.vision.pointcloud import backproject, project, scene_cloud
from caver_cli.vision.synthetic import demo_shapes, render


@pytest.fixture(scope="module")
def vision_cfg():
    return load_config().vision


@pytest.fixture(scope="module")
def scene():
    return render(demo_shapes(6), depth_noise_m=0.001, seed=1)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0)))


def test_backproject_lands_on_the_true_surface_and_project_inverts_it():
    clean = render(demo_shapes(3))
    obs = clean.observation
    points, pixels = backproject(obs.depth, obs.intrinsics, obs.extrinsics)
    truth = clean.points[pixels[:, 1], pixels[:, 0]]
    assert len(points) == int((obs.depth > 0).sum())
    assert np.abs(points - truth).max() < 1e-5
    assert np.abs(project(points, obs.intrinsics, obs.extrinsics) - pixels).max() < 1e-6


def test_backproject_respects_the_mask(scene):
    obs = scene.observation
    mask = obs.segmentation == 1
    points, pixels = backproject(obs.depth, obs.intrinsics, obs.extrinsics, mask)
    assert len(points) == int(mask.sum()) and mask[pixels[:, 1], pixels[:, 0]].all()


def test_table_plane_is_found_and_its_normals_point_up(scene, vision_cfg):
    cloud = scene_cloud(scene.observation, vision_cfg, np.random.default_rng(0))
    assert cloud.plane is not None
    assert cloud.plane[2] > np.cos(np.radians(0.5))  # (a, b, c) within half a degree of +z
    assert -cloud.plane[3] == pytest.approx(scene.table_height, abs=0.001)
    # every table-top point 2 cm or more from an object and from the table's edge: normal within 10 deg of up
    seg = scene.observation.segmentation
    labels = seg[cloud.pixels[:, 1], cloud.pixels[:, 0]]
    table = labels == 0
    top = cloud.points[table]
    clear = np.min([shape.distance(top) for shape in scene.shapes], axis=0) > 0.02
    x0, x1, y0, y1 = (-0.3, 1.2, -0.5, 0.5)  # render()'s default table extent
    clear &= (top[:, 0] > x0 + 0.02) & (top[:, 0] < x1 - 0.02) & (top[:, 1] > y0 + 0.02) & (top[:, 1] < y1 - 0.02)
    up = np.tile([0.0, 0.0, 1.0], (int(clear.sum()), 1))
    assert clear.sum() > 10_000 and _angle_deg(cloud.normals[table][clear], up).max() < 10.0
    # the table's points are marked as table, the objects' (above 5 mm) are kept
    assert cloud.table[table].mean() > 0.95
    heights = cloud.height(cloud.points)
    assert cloud.above[labels > 0].mean() > 0.9 and not cloud.above[heights < 0.005].any()


def test_normals_face_the_camera_and_match_the_true_surface(scene, vision_cfg):
    cloud = scene_cloud(scene.observation, vision_cfg, np.random.default_rng(0))
    valid = np.isfinite(cloud.normals).all(axis=1)
    to_camera = cloud.camera - cloud.points[valid]
    assert (np.einsum("ij,ij->i", cloud.normals[valid], to_camera) > 0).all()
    assert np.allclose(np.linalg.norm(cloud.normals[valid], axis=1), 1.0)
    truth = scene.normals[cloud.pixels[:, 1], cloud.pixels[:, 0]]
    ok = valid & np.isfinite(truth).all(axis=1)
    assert np.median(_angle_deg(cloud.normals[ok], truth[ok])) < 3.0


def test_voxel_down_sampling_thins_a_close_surface(vision_cfg):
    near = render(demo_shapes(1), position=(0.55, -0.33, 0.95), target=(0.35, -0.33, 0.625))
    cloud = scene_cloud(near.observation, vision_cfg, np.random.default_rng(0))
    n_pixels = int((near.observation.depth > 0).sum())
    assert len(cloud) < 0.5 * n_pixels  # ~1.5 mm pixels at 0.3 m, 5 mm voxels
    spacing = cloud.nearest(cloud.points[:500] + 1e-9)[1]
    assert spacing.max() < 1e-6  # nearest() finds the point itself


def test_cloud_is_deterministic_for_a_seed(scene, vision_cfg):
    a = scene_cloud(scene.observation, vision_cfg, np.random.default_rng(5))
    b = scene_cloud(scene.observation, vision_cfg, np.random.default_rng(5))
    assert np.array_equal(a.points, b.points) and np.array_equal(a.normals, b.normals, equal_nan=True)
    assert np.array_equal(a.plane, b.plane) and np.array_equal(a.table, b.table)


def test_no_table_in_view_gives_no_plane(vision_cfg):
    # looking at the side of a tall box from the front: only vertical surfaces, no horizontal plane
    from caver_cli.vision.synthetic import Shape

    wall = [Shape("wall", "face", "box", (0.0, 0.0, 1.0), (0.02, 1.0, 1.0), (0.5, 0.5, 0.5), "noise")]
    obs = render(wall, position=(0.8, 0.0, 1.0), target=(0.0, 0.0, 1.0), table_height=-5.0).observation
    cloud = scene_cloud(obs, vision_cfg, np.random.default_rng(0))
    assert cloud.plane is None and cloud.above.all() and not cloud.table.any()
    assert np.isinf(cloud.height(cloud.points[:3])).all()
