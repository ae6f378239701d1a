"""Candidate interaction points and the Random baseline's cloud sampler (synthetic tabletop scenes)."""

from __future__ import annotations

import dataclasses
from collections import Counter

import numpy as np
import pytest

from caver_cli.config import load_config
from caver_cli.errors import PerceptionError
from caver_cli.vision.candidates import make_candidates, random_cloud_point
from caver_cli.vision.pointcloud import scene_cloud
from caver_cli.vision.segment import Segmentation, SimSegmenter
from caver_cli.vision.synthetic import demo_shapes, render


@pytest.fixture(scope="module")
def cfg():
    return dataclasses.replace(load_config().vision, candidates_per_object=30)


@pytest.fixture(scope="module")
def scene():
    return render(demo_shapes(6), depth_noise_m=0.001, seed=3)


@pytest.fixture(scope="module")
def made(scene, cfg):
    obs = scene.observation
    seg = SimSegmenter().segment(obs)
    rng = np.random.default_rng(0)
    cloud = scene_cloud(obs, cfg, rng)
    return seg, cloud, make_candidates(obs, seg, cfg, rng, cloud)


def test_every_object_and_part_gets_candidates(made, cfg):
    seg, _, candidates = made
    per_object = Counter(c.object for c in candidates)
    assert set(per_object) == set(seg.objects)
    assert all(n == cfg.candidates_per_object for n in per_object.values())
    assert {(c.object, c.part) for c in candidates} == set(seg.part_masks)
    assert [c.object for c in candidates] == sorted((c.object for c in candidates), key=seg.objects.index)


def test_candidates_lie_on_their_surface_with_true_normals(scene, made):
    seg, cloud, candidates = made
    shapes = {(s.object, s.part): s for s in scene.shapes}
    for c in candidates:
        u, v = c.pixel
        assert seg.label_at(u, v) == (c.object, c.part)
        # back-projected depth (1 mm noise): within 5 mm of the part's true surface
        assert shapes[(c.object, c.part)].distance(c.point[None])[0] < 0.005
        assert np.linalg.norm(c.normal) == pytest.approx(1.0)
        assert c.normal @ (cloud.camera - c.point) > 0  # towards the camera, where the tool comes from
        assert cloud.height(c.point[None])[0] > 0.005  # not the table
    truth = np.array([scene.normals[c.pixel[1], c.pixel[0]] for c in candidates])
    angles = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", truth, [c.normal for c in candidates]), -1, 1)))
    assert np.median(angles) < 5.0


def test_candidates_keep_away_from_mask_edges(made, cfg):
    from scipy.ndimage import binary_erosion

    seg, _, candidates = made
    for c in candidates:
        inner = binary_erosion(seg.object_mask(c.object), iterations=cfg.edge_margin_px)
        assert inner[c.pixel[1], c.pixel[0]]


def test_candidates_are_deterministic_for_a_seed(scene, cfg):
    obs = scene.observation
    seg = SimSegmenter().segment(obs)
    a = make_candidates(obs, seg, cfg, np.random.default_rng(7))
    b = make_candidates(obs, seg, cfg, np.random.default_rng(7))
    c = make_candidates(obs, seg, cfg, np.random.default_rng(8))
    assert [x.pixel for x in a] == [x.pixel for x in b]
    assert all(np.array_equal(x.normal, y.normal) for x, y in zip(a, b))
    assert [x.pixel for x in a] != [x.pixel for x in c]


def test_small_objects_give_all_their_valid_pixels(scene, cfg):
    obs = scene.observation
    seg = SimSegmenter().segment(obs)
    many = make_candidates(obs, seg, dataclasses.replace(cfg, candidates_per_object=100_000),
                           np.random.default_rng(0))
    counts = Counter(c.object for c in many)
    assert all(counts[o] < seg.object_mask(o).sum() for o in seg.objects)  # edges, table contact excluded
    assert len({c.pixel for c in many}) == len(many)  # no pixel twice


def test_random_cloud_point_samples_objects_uniformly_over_surface(scene, made, cfg):
    seg, cloud, _ = made
    rng = np.random.default_rng(1)
    shapes = {(s.object, s.part): s for s in scene.shapes}
    picks = [random_cloud_point(scene.observation, seg, cfg, rng, cloud) for _ in range(300)]
    assert {p.object for p in picks} == set(seg.objects)
    for p in picks:
        assert shapes[(p.object, p.part)].distance(p.point[None])[0] < 0.005
        assert cloud.height(p.point[None])[0] > cfg.table_plane_distance_m
        assert seg.label_at(*p.pixel) == (p.object, p.part)
    # uniform over cloud points: each object's share follows its number of table-free cloud points
    labels = seg.labels[cloud.pixels[:, 1], cloud.pixels[:, 0]]
    eligible = cloud.above & (labels >= 0)
    share = Counter(seg.names[i][0] for i in labels[eligible])
    top = max(share, key=share.get)
    assert Counter(p.object for p in picks)[top] > 300 * share[top] / eligible.sum() * 0.6


def test_no_segmented_object_is_an_error(scene, cfg):
    obs = scene.observation
    empty = Segmentation(labels=np.full(obs.depth.shape, -1, np.int32), names=())
    with pytest.raises(PerceptionError, match="no candidate points"):
        make_candidates(obs, empty, cfg, np.random.default_rng(0))
    with pytest.raises(PerceptionError, match="no point of the cloud"):
        random_cloud_point(obs, empty, cfg, np.random.default_rng(0))
