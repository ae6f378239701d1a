"""Backbone registry and weights, and the five-component visual features f(x) (paper eq. 1)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from caver_cli.config import load_config
from caver_cli.errors import PerceptionError
from caver_cli.robots.base import Observation
from caver_cli.vision.candidates import Candidate, make_candidates
from caver_cli.vision.encoder import load_backbone, weight_locations
from caver_cli.vision.features import COMPONENTS, VisualEncoder, patch_side_px
from caver_cli.vision.segment import Segmentation, SimSegmenter
from caver_cli.vision.synthetic import demo_shapes, intrinsics, look_at, render


@pytest.fixture(scope="module")
def cfg():
    return dataclasses.replace(load_config().vision, candidates_per_object=6)


@pytest.fixture(scope="module")
def encoder(cfg):
    return VisualEncoder(cfg)


@pytest.fixture(scope="module")
def two_mugs():
    """Six objects plus a second, identical mug on a free spot of the table."""
    shapes = demo_shapes(6)
    shapes += [dataclasses.replace(s, object="mug2", center=(s.center[0] + 0.22, s.center[1] + 0.44, s.center[2]))
               for s in shapes if s.object == "mug"]
    obs = render(shapes).observation
    seg = SimSegmenter().segment(obs)
    return obs, seg


# ---------------------------------------------------------------------- backbones
def test_mobilenet_loads_the_offline_imagenet_weights(encoder):
    import torch

    bb = encoder.backbone
    assert bb.name == "mobilenet_v2" and bb.dim == 1280
    assert bb.weights is not None and bb.weights.name == "mobilenet_v2-b0353104.pth"
    state = torch.load(bb.weights, map_location="cpu", weights_only=True)
    assert torch.equal(bb.trunk[0][0].weight, state["features.0.0.weight"])  # the file's values, not random
    assert not bb.trunk.training and torch.get_num_threads() >= 1


def test_missing_resnet_weights_say_where_they_were_looked_for(tmp_path, monkeypatch, cfg):
    monkeypatch.setenv("TORCH_HOME", str(tmp_path / "torch"))
    with pytest.raises(PerceptionError) as info:
        load_backbone(dataclasses.replace(cfg, backbone="resnet18"))
    line = info.value.one_line()
    assert "no ImageNet weights for backbone 'resnet18'" in line
    assert str(tmp_path / "torch" / "hub" / "checkpoints" / "resnet18-f37072fd.pth") in line


def test_resnet_weights_in_the_torch_cache_are_found(tmp_path, monkeypatch, cfg):
    import torch
    import torchvision

    monkeypatch.setenv("TORCH_HOME", str(tmp_path))
    target = weight_locations("resnet18", None)[0]
    target.parent.mkdir(parents=True)
    torch.save(torchvision.models.resnet18(weights=None).state_dict(), target)
    bb = load_backbone(dataclasses.replace(cfg, backbone="resnet18"))
    assert bb.dim == 512 and bb.weights == target
    out = bb.dense(torch.zeros(1, 3, 64, 64))
    assert tuple(out.shape) == (1, 512, 2, 2)


def test_bad_weights_files_are_errors(tmp_path, cfg):
    import torch

    with pytest.raises(PerceptionError, match="not found"):
        load_backbone(dataclasses.replace(cfg, weights=str(tmp_path / "none.pth")))
    wrong = tmp_path / "wrong.pth"
    torch.save({"conv.weight": torch.zeros(1)}, wrong)
    with pytest.raises(PerceptionError, match="does not fit MobileNetV2"):
        load_backbone(dataclasses.replace(cfg, weights=str(wrong)))
    junk = tmp_path / "junk.pth"
    junk.write_bytes(b"junk")
    with pytest.raises(PerceptionError, match="cannot read weights file"):
        load_backbone(dataclasses.replace(cfg, weights=str(junk)))


def test_random_backbone_only_by_name_and_seeded(cfg):
    import torch

    a = load_backbone(dataclasses.replace(cfg, backbone="random"))
    b = load_backbone(dataclasses.replace(cfg, backbone="random"))
    assert a.weights is None
    assert all(torch.equal(x, y) for x, y in zip(a.trunk.state_dict().values(), b.trunk.state_dict().values()))


# ---------------------------------------------------------------------- features
def test_encode_gives_five_float32_components(encoder, two_mugs, cfg):
    obs, seg = two_mugs
    candidates = make_candidates(obs, seg, cfg, np.random.default_rng(0))
    features = encoder.encode(obs, seg, candidates)
    assert tuple(features) == COMPONENTS
    assert encoder.component_dims() == {c: 1280 for c in COMPONENTS}
    for value in features.values():
        assert value.dtype == np.float32 and value.shape == (len(candidates), 1280)
        assert np.isfinite(value).all() and value.std() > 0
    # object and part features are shared by the candidates on them; patches are their own
    first, second = candidates[0], candidates[1]
    assert first.object == second.object
    assert np.array_equal(features["obj_mask"][0], features["obj_mask"][1])
    assert np.array_equal(features["obj_crop"][0], features["obj_crop"][1])
    assert not np.array_equal(features["patch"][0], features["patch"][1])


def test_features_are_deterministic_and_cached(cfg, two_mugs):
    obs, seg = two_mugs
    candidates = make_candidates(obs, seg, cfg, np.random.default_rng(1))
    one, two = VisualEncoder(cfg), VisualEncoder(cfg)
    a = one.encode(obs, seg, candidates)
    b = two.encode(obs, seg, candidates)
    assert all(np.array_equal(a[c], b[c]) for c in COMPONENTS)
    again = one.encode(obs, seg, candidates[::-1])
    assert all(np.array_equal(a[c][::-1], again[c]) for c in COMPONENTS)
    assert len(one._cache) == 1


def test_crops_of_the_same_object_are_nearer_than_crops_of_different_objects(encoder, two_mugs, cfg):
    obs, seg = two_mugs
    candidates = make_candidates(obs, seg, cfg, np.random.default_rng(0))
    crops = encoder.encode(obs, seg, candidates)["obj_crop"]
    first = {o: [c.object for c in candidates].index(o) for o in seg.objects}
    mug, mug2 = crops[first["mug"]], crops[first["mug2"]]
    twin = np.linalg.norm(mug - mug2)
    others = [o for o in seg.objects if o not in ("mug", "mug2")]
    assert all(twin < np.linalg.norm(mug - crops[first[o]]) for o in others)
    assert all(twin < np.linalg.norm(mug2 - crops[first[o]]) for o in others)


def _flat_observation(rgb: np.ndarray, depth_m: float = 0.8) -> tuple[Observation, Segmentation]:
    """A camera looking straight at a wall: constant depth, one object covering the image."""
    h, w = rgb.shape[:2]
    pose = look_at((0.0, 0.0, depth_m), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0))
    obs = Observation(rgb=rgb, depth=np.full((h, w), depth_m, np.float32), intrinsics=intrinsics(w, h, 60.0),
                      extrinsics=pose, timestamp=0.0, objects=("wall",))
    return obs, Segmentation(labels=np.zeros((h, w), np.int32), names=(("wall", "face"),))


def _candidate(obs: Observation, u: int, v: int) -> Candidate:
    from caver_cli.vision.pointcloud import backproject

    mask = np.zeros(obs.depth.shape, bool)
    mask[v, u] = True
    point = backproject(obs.depth, obs.intrinsics, obs.extrinsics, mask)[0][0]
    return Candidate(pixel=(u, v), point=point, normal=np.array([0.0, 0.0, 1.0]), object="wall", part="face")


def test_identical_patches_give_identical_features(encoder):
    rng = np.random.default_rng(0)
    tile = rng.integers(0, 256, (40, 40, 3), dtype=np.uint8)
    rgb = np.tile(tile, (6, 8, 1))  # a periodic texture: patches 40 px apart are identical
    obs, seg = _flat_observation(rgb)
    cands = [_candidate(obs, 100, 100), _candidate(obs, 140, 140), _candidate(obs, 120, 100)]
    patch = encoder.encode(obs, seg, cands)["patch"]
    assert np.array_equal(patch[0], patch[1])
    assert not np.allclose(patch[0], patch[2])


def test_patch_size_is_metric(encoder):
    obs, _ = _flat_observation(np.zeros((240, 320, 3), np.uint8))
    f = obs.intrinsics[0, 0]
    near, far = np.array([[0.0, 0.0, 0.4]]), np.array([[0.0, 0.0, 0.0]])  # 0.4 m and 0.8 m from the camera
    assert patch_side_px(near, obs, 0.03)[0] == pytest.approx(f * 0.03 / 0.4, abs=1 / 16)
    assert patch_side_px(far, obs, 0.03)[0] == pytest.approx(f * 0.03 / 0.8, abs=1 / 16)


def test_a_candidate_on_an_unknown_part_is_an_error(encoder, two_mugs):
    obs, seg = two_mugs
    good = make_candidates(obs, seg, dataclasses.replace(encoder.cfg, candidates_per_object=1),
                           np.random.default_rng(0))[0]
    with pytest.raises(PerceptionError, match="no such part"):
        encoder.encode(obs, seg, [dataclasses.replace(good, part="spout")])
