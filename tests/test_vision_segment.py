"""Segmenters: the simulator's segmentation image and PNG mask files, prompted with the object list."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from PIL import Image

from caver_cli.config import load_config
from caver_cli.errors import ConfigError, PerceptionError
from caver_cli.vision.segment import WHOLE_PART, MaskFileSegmenter, SimSegmenter, make_segmenter
from caver_cli.vision.synthetic import demo_shapes, render


@pytest.fixture(scope="module")
def scene():
    return render(demo_shapes(4))


def test_sim_segmenter_keeps_prompted_objects_and_their_parts(scene):
    obs = scene.observation
    seg = SimSegmenter().segment(obs)
    assert seg.objects == ("mug", "bowl", "bottle", "box")  # prompt order; the table is not prompted
    assert seg.parts("mug") == ("body", "handle")
    for i, shape in enumerate(scene.shapes):
        truth = obs.segmentation == i + 1
        assert np.array_equal(seg.part_mask(shape.object, shape.part), truth)
    mug = seg.object_mask("mug")
    assert np.array_equal(mug, seg.part_mask("mug", "body") | seg.part_mask("mug", "handle"))
    assert not (mug & (obs.segmentation == 0)).any()
    v, u = np.argwhere(seg.part_mask("bowl", "rim"))[0]
    assert seg.label_at(int(u), int(v)) == ("bowl", "rim")
    assert seg.label_at(0, 0) is None


def test_sim_segmenter_prompt_subset_and_empty_prompt(scene):
    obs = dataclasses.replace(scene.observation, objects=("bottle", "teapot"))
    seg = SimSegmenter().segment(obs)
    assert seg.objects == ("bottle",)  # a prompted object that is not there is simply not found
    everything = SimSegmenter().segment(dataclasses.replace(scene.observation, objects=()))
    assert "table" in everything.objects and len(everything.objects) == 5


def test_sim_segmenter_without_segmentation_image_is_an_error(scene):
    with pytest.raises(PerceptionError, match="no segmentation image"):
        SimSegmenter().segment(dataclasses.replace(scene.observation, segmentation=None))


def test_unknown_object_or_part_names_the_visible_ones(scene):
    seg = SimSegmenter().segment(scene.observation)
    with pytest.raises(PerceptionError) as info:
        seg.object_mask("teapot")
    assert "'teapot' is not in this segmentation. Visible objects: mug, bowl" in info.value.one_line()
    with pytest.raises(PerceptionError) as info:
        seg.part_mask("mug", "lid")
    assert "Parts of 'mug': body, handle" in info.value.one_line()


def _write_frame(folder, obs, seg, *, parts=True, skip_object_file=()):
    folder.mkdir(parents=True)
    Image.fromarray(obs.rgb).save(folder / "rgb.png")
    for obj in seg.objects:
        if obj not in skip_object_file:
            Image.fromarray(seg.object_mask(obj).astype(np.uint8) * 255).save(folder / f"{obj}.png")
        if parts:
            (folder / obj).mkdir()
            for part in seg.parts(obj):
                Image.fromarray(seg.part_mask(obj, part).astype(np.uint8) * 200).save(folder / obj / f"{part}.png")


def test_mask_files_reproduce_the_sim_segmentation(tmp_path, scene):
    obs = scene.observation
    truth = SimSegmenter().segment(obs)
    _write_frame(tmp_path / "frame-a", obs, truth, skip_object_file=("bowl",))  # bowl: union of its parts
    other = render(demo_shapes(2), position=(1.0, 0.3, 1.3)).observation
    _write_frame(tmp_path / "frame-b", other, SimSegmenter().segment(other))
    noisy = np.clip(obs.rgb.astype(int) + np.random.default_rng(0).integers(-8, 9, obs.rgb.shape), 0, 255)
    seg = MaskFileSegmenter(tmp_path, max_rgb_difference=12.0).segment(
        dataclasses.replace(obs, rgb=noisy.astype(np.uint8)))
    assert seg.objects == truth.objects
    assert set(seg.part_masks) == set(truth.part_masks)
    for name, mask in truth.part_masks.items():
        assert np.array_equal(seg.part_masks[name], mask)


def test_mask_files_without_parts_give_one_whole_part(tmp_path, scene):
    obs = scene.observation
    truth = SimSegmenter().segment(obs)
    _write_frame(tmp_path / "f", obs, truth, parts=False)
    seg = MaskFileSegmenter(tmp_path, 12.0).segment(dataclasses.replace(obs, objects=()))
    assert seg.objects == tuple(sorted(truth.objects))  # no prompt: every object with a mask file
    assert seg.parts("mug") == (WHOLE_PART,)
    assert np.array_equal(seg.object_mask("mug"), truth.object_mask("mug"))


def test_mask_files_for_another_scene_are_an_error(tmp_path, scene):
    other = render(demo_shapes(2), position=(1.0, 0.3, 1.3)).observation
    _write_frame(tmp_path / "kitchen-3", other, SimSegmenter().segment(other))
    with pytest.raises(PerceptionError, match="closest is kitchen-3"):
        MaskFileSegmenter(tmp_path, 12.0).segment(scene.observation)


def test_bad_mask_files_name_the_file(tmp_path, scene):
    obs = scene.observation
    frame = tmp_path / "f"
    frame.mkdir()
    Image.fromarray(obs.rgb).save(frame / "rgb.png")
    Image.fromarray(np.zeros((10, 10), np.uint8)).save(frame / "mug.png")
    with pytest.raises(PerceptionError, match=r"mug.png is 10x10, the capture is 320x240"):
        MaskFileSegmenter(tmp_path, 12.0).segment(obs)
    (frame / "mug.png").write_bytes(b"not a png")
    with pytest.raises(PerceptionError, match="mug.png is not a readable PNG"):
        MaskFileSegmenter(tmp_path, 12.0).segment(obs)


def test_make_segmenter_from_config(tmp_path):
    cfg = load_config().vision
    assert isinstance(make_segmenter(cfg), SimSegmenter)
    with pytest.raises(ConfigError, match="mask_dir is not set"):
        make_segmenter(dataclasses.replace(cfg, segmenter="masks"))
    with pytest.raises(ConfigError, match="mask folder not found"):
        make_segmenter(dataclasses.replace(cfg, segmenter="masks", mask_dir=str(tmp_path / "nope")))
    with pytest.raises(ConfigError, match="no frame folders"):
        make_segmenter(dataclasses.replace(cfg, segmenter="masks", mask_dir=str(tmp_path)))
