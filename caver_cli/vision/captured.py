"""A stored capture seen again: the observation and segmentation the exploration perceived, and where
a world point lies in it.

Every stage that works from an exploration's captures after the fact (test sets from a real robot's
strikes, imitation's candidate points, the look of a new strike for ``classify predict``) must see them
exactly as the exploration did, so that features computed now compare with the stored ones.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from caver_cli.robots.base import Observation
    from caver_cli.store import Capture
    from caver_cli.vision.segment import Segmentation

SURFACE_TOLERANCE_M = 0.02
"""A point lies on what the camera saw at its pixel when it is at most this far from that pixel's
back-projected depth (the down-sampled cloud's points sit up to a voxel off the pixels)."""


@dataclass(frozen=True)
class PointInCapture:
    """Where a world point appears in a capture: its pixel (u, v), the segmented object and part there,
    and how far the point is from the surface the camera saw at that pixel."""

    pixel: tuple[int, int]
    object: str
    part: str
    surface_gap_m: float


def perceived(capture: Capture) -> tuple[Observation, Segmentation]:
    """The observation and segmentation of a stored capture, as the exploration perceived them."""
    from caver_cli.errors import StoreError
    from caver_cli.robots.base import Observation
    from caver_cli.vision.segment import Segmentation

    if capture.segmentation is None:
        raise StoreError(f"capture {capture.index} has no segmentation",
                         "Use a store written by `caver explore`, which segments every capture")
    names = tuple(capture.segment_labels[i] for i in sorted(capture.segment_labels))
    segmentation = Segmentation(labels=capture.segmentation.astype(np.int32), names=names)
    observation = Observation(rgb=capture.rgb, depth=capture.depth, intrinsics=capture.intrinsics,
                              extrinsics=capture.extrinsics, timestamp=capture.timestamp, objects=capture.objects,
                              segmentation=capture.segmentation, segment_labels=capture.segment_labels)
    return observation, segmentation


def locate(capture: Capture, point: np.ndarray) -> PointInCapture | None:
    """Where ``point`` (world frame) appears in ``capture``, or None when the camera did not see it:
    outside the image, behind the camera, hidden behind something nearer, or on no segmented object."""
    from caver_cli.vision.pointcloud import backproject, project

    point = np.asarray(point, np.float64).reshape(3)
    if not np.isfinite(point).all():
        return None
    in_camera = (point - capture.extrinsics[:3, 3]) @ capture.extrinsics[:3, :3]
    if in_camera[2] <= 0:
        return None
    u, v = np.rint(project(point[None], capture.intrinsics, capture.extrinsics)[0]).astype(int)
    height, width = capture.depth.shape
    if not (0 <= u < width and 0 <= v < height) or capture.segmentation is None:
        return None
    mask = np.zeros(capture.depth.shape, bool)
    mask[v, u] = True
    seen, _ = backproject(capture.depth, capture.intrinsics, capture.extrinsics, mask)
    segment = int(capture.segmentation[v, u])
    if not len(seen) or segment not in capture.segment_labels:
        return None
    gap = float(np.linalg.norm(seen[0] - point))
    if gap > SURFACE_TOLERANCE_M:
        return None
    obj, part = capture.segment_labels[segment]
    return PointInCapture(pixel=(int(u), int(v)), object=obj, part=part, surface_gap_m=gap)
