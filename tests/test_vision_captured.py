"""A stored capture seen again: where a world point lies in it, and only if the camera saw it there."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from caver_cli.errors import StoreError
from caver_cli.store import Capture
from caver_cli.vision.captured import SURFACE_TOLERANCE_M, locate, perceived
from caver_cli.vision.synthetic import demo_shapes, render


@pytest.fixture(scope="module")
def scene():
    return render(demo_shapes(4))


@pytest.fixture(scope="module")
def capture(scene):
    obs = scene.observation
    return Capture(index=3, scene="demo", scene_index=0, timestamp=1.0, rgb=obs.rgb, depth=obs.depth,
                   intrinsics=obs.intrinsics, extrinsics=obs.extrinsics, objects=obs.objects,
                   segmentation=obs.segmentation, segment_labels=obs.segment_labels)


def _on(scene, capture, obj: str) -> tuple[tuple[int, int], np.ndarray]:
    """A pixel in the middle of ``obj``'s mask and the surface point the camera saw there."""
    ids = [i for i, (o, _) in capture.segment_labels.items() if o == obj]
    vs, us = np.nonzero(np.isin(capture.segmentation, ids))
    u, v = int(np.median(us)), int(np.median(vs))
    return (u, v), scene.points[v, u]


def test_a_seen_point_is_found_at_its_pixel_on_its_part(scene, capture):
    for obj in {o for o, _ in capture.segment_labels.values()}:
        pixel, point = _on(scene, capture, obj)
        at = locate(capture, point)
        assert at is not None and at.pixel == pixel
        assert (at.object, at.part) == capture.segment_labels[int(capture.segmentation[pixel[1], pixel[0]])]
        assert at.object == obj and at.surface_gap_m < 1e-4


def test_a_point_off_the_seen_surface_or_out_of_view_is_not_found(scene, capture):
    pixel, point = _on(scene, capture, capture.segment_labels[0][0])
    camera = capture.extrinsics[:3, 3]
    ray = (point - camera) / np.linalg.norm(point - camera)
    assert locate(capture, point + ray * SURFACE_TOLERANCE_M * 0.5) is not None  # within the tolerance
    assert locate(capture, point - ray * 0.10) is None  # in the air before the surface
    assert locate(capture, point + ray * 0.10) is None  # hidden behind it
    assert locate(capture, camera - ray) is None  # behind the camera
    aside = capture.extrinsics[:3, :3] @ np.array([10.0, 0.0, 1.0])  # in front, far to the right
    assert locate(capture, camera + aside) is None  # outside the image
    assert locate(capture, np.array([np.nan, 0.0, 0.0])) is None
    assert locate(capture, np.array([np.inf, 0.0, 0.0])) is None
    no_depth = capture.depth.copy()
    no_depth[pixel[1], pixel[0]] = 0.0  # segmented, but the depth camera gave nothing there
    assert locate(dataclasses.replace(capture, depth=no_depth), point) is None
    v, u = np.argwhere(capture.depth == 0)[0]  # a pixel where the camera saw nothing
    k = capture.intrinsics
    beyond = capture.extrinsics[:3, :3] @ np.array([(u - k[0, 2]) / k[0, 0], (v - k[1, 2]) / k[1, 1], 1.0]) * 3
    assert locate(capture, camera + beyond) is None
    unsegmented = capture.segmentation.copy()
    unsegmented[pixel[1], pixel[0]] = -1  # seen, but the segmenter put it on no object
    assert locate(dataclasses.replace(capture, segmentation=unsegmented), point) is None


def test_perceived_gives_the_capture_as_the_exploration_saw_it(capture):
    observation, segmentation = perceived(capture)
    assert np.array_equal(observation.depth, capture.depth) and observation.segment_labels == capture.segment_labels
    for index, (obj, part) in capture.segment_labels.items():
        assert np.array_equal(segmentation.part_mask(obj, part), capture.segmentation == index)
    bare = Capture(index=0, scene="demo", scene_index=0, timestamp=0.0, rgb=capture.rgb, depth=capture.depth,
                   intrinsics=capture.intrinsics, extrinsics=capture.extrinsics)
    with pytest.raises(StoreError, match="capture 0 has no segmentation"):
        perceived(bare)


def test_points_at_the_image_border_round_to_its_pixels_or_fall_outside():
    """A wall filling a 30 x 20 image one metre away: a point is on the pixel whose centre is nearest."""
    k = np.array([[100.0, 0.0, 15.0], [0.0, 100.0, 10.0], [0.0, 0.0, 1.0]])
    wall = Capture(index=0, scene="wall", scene_index=0, timestamp=0.0, rgb=np.zeros((20, 30, 3), np.uint8),
                   depth=np.ones((20, 30), np.float32), intrinsics=k, extrinsics=np.eye(4),
                   segmentation=np.zeros((20, 30), np.int32), segment_labels={0: ("wall", "face")})

    def at(u: float, v: float):
        return locate(wall, np.array([(u - 15.0) / 100.0, (v - 10.0) / 100.0, 1.0]))

    assert at(-0.4, 5).pixel == (0, 5) and at(29.4, 5).pixel == (29, 5) and at(3, 19.4).pixel == (3, 19)
    assert at(-0.6, 5) is None and at(29.6, 5) is None and at(3, -0.6) is None and at(3, 19.6) is None
    assert at(7, 7).surface_gap_m < 1e-9
