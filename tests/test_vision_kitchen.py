"""Perception on a simulated kitchen capture, checked against the simulator's ground truth (oracle)."""

from __future__ import annotations

import dataclasses
from collections import Counter

import numpy as np
import pytest

from caver_cli.config import load_config
from caver_cli.memory import AudioVisualMemory
from caver_cli.store import Sample
from caver_cli.vision.candidates import make_candidates, random_cloud_point
from caver_cli.vision.features import COMPONENTS, VisualEncoder
from caver_cli.vision.pointcloud import backproject, scene_cloud
from caver_cli.vision.segment import SimSegmenter


@pytest.fixture(scope="module")
def kitchen():
    """Scene 0 of the kitchen: the capture, its segmentation, cloud, candidates and the oracle."""
    from caver_cli.robots.sim import SimRobot
    from caver_cli.scenes import load_environment

    cfg = load_config()
    robot = SimRobot(cfg)
    robot.connect()
    robot.load_scene(load_environment("kitchen"), 0)
    obs = robot.capture()
    seg = SimSegmenter().segment(obs)
    rng = np.random.default_rng(0)
    cloud = scene_cloud(obs, cfg.vision, rng)
    candidates = make_candidates(obs, seg, cfg.vision, rng, cloud)
    yield cfg, obs, seg, cloud, candidates, robot.oracle()
    robot.disconnect()


def test_every_object_gets_candidates(kitchen):
    cfg, obs, seg, _, candidates, _ = kitchen
    assert set(seg.objects) == set(obs.objects)  # every kitchen object is in view
    counts = Counter(c.object for c in candidates)
    assert counts == {o: cfg.vision.candidates_per_object for o in obs.objects}
    assert {(c.object, c.part) for c in candidates} == set(seg.part_masks)


def test_table_top_normals_point_up(kitchen):
    from scipy.ndimage import binary_erosion

    _, obs, seg, cloud, _, _ = kitchen
    assert cloud.plane is not None and cloud.plane[2] > np.cos(np.radians(1.0))
    # table-top pixels with only table within 8 pixels (no object, robot or table edge nearby)
    points, pixels = backproject(obs.depth, obs.intrinsics, obs.extrinsics)
    on_plane = np.zeros(obs.depth.shape, bool)
    on_plane[pixels[:, 1], pixels[:, 0]] = np.abs(cloud.height(points)) < 0.005
    clear = binary_erosion(on_plane & (seg.labels < 0), iterations=8)
    top = clear[cloud.pixels[:, 1], cloud.pixels[:, 0]]
    angles = np.degrees(np.arccos(np.clip(cloud.normals[top] @ [0.0, 0.0, 1.0], -1, 1)))
    assert top.sum() > 5000 and angles.max() < 10.0


def test_candidate_points_lie_on_the_oracle_surfaces(kitchen):
    _, _, _, _, candidates, oracle = kitchen
    labels = [oracle.label_at(c.point, radius=0.005) for c in candidates]
    assert all(label is not None for label in labels)  # a true surface within 5 mm of every candidate
    assert all(label.object == c.object for label, c in zip(labels, candidates))
    # where parts interpenetrate (a handle set into a body) the nearest surface may be the other part
    assert np.mean([label.part == c.part for label, c in zip(labels, candidates)]) > 0.95
    angles = [np.degrees(np.arccos(np.clip(label.normal @ c.normal, -1, 1))) for label, c in zip(labels, candidates)]
    assert np.median(angles) < 5.0


def test_random_cloud_points_lie_on_the_objects(kitchen):
    cfg, obs, seg, cloud, _, oracle = kitchen
    rng = np.random.default_rng(1)
    for _ in range(40):
        p = random_cloud_point(obs, seg, cfg.vision, rng, cloud)
        label = oracle.label_at(p.point, radius=0.005)
        assert label is not None and label.object == p.object


def test_features_and_memory_on_a_kitchen_capture(kitchen):
    cfg, obs, seg, _, candidates, _ = kitchen
    encoder = VisualEncoder(dataclasses.replace(cfg.vision))
    f = encoder.encode(obs, seg, candidates)
    assert all(f[c].shape == (len(candidates), 1280) and np.isfinite(f[c]).all() for c in COMPONENTS)
    memory = AudioVisualMemory(cfg.memory)
    stored = range(0, len(candidates), 4)
    for i in stored:
        memory.add(Sample(ok=True, scene="kitchen", scene_index=0, step=i, strategy="curious", t_start=0.0,
                          t_end=0.0, object=candidates[i].object, part=candidates[i].part,
                          visual={c: f[c][i] for c in COMPONENTS}, mcep=np.zeros((23, 14), np.float32)))
    u = memory.uncertainty(f)
    is_stored = np.isin(np.arange(len(candidates)), list(stored))
    assert np.all(u[is_stored] == 0.0) and np.all(u[~is_stored] > 0.0)
    # a candidate's nearest stored sample is on its own object far more often than chance
    nearest = memory.nearest(f, k=1).indices[:, 0]
    same = memory.objects[nearest] == np.array([c.object for c in candidates])
    assert same[~is_stored].mean() > 0.8
