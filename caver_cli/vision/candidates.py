"""Candidate interaction points: where on each object the robot could strike next.

:func:`make_candidates` samples ``vision.candidates_per_object`` pixels of every visible object
whose surface point has a valid normal; the curious and cycling policies choose among them.
:func:`random_cloud_point` is the Random baseline's sampler: a uniformly random point of the scene
cloud with the table removed (uniform over surface area, since the cloud is voxel down-sampled,
rather than over pixels, which favour surfaces near and facing the camera).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from caver_cli.config import VisionConfig
from caver_cli.errors import PerceptionError
from caver_cli.robots.base import Observation
from caver_cli.vision.pointcloud import PointCloud, backproject, scene_cloud
from caver_cli.vision.segment import Segmentation


@dataclass(frozen=True)
class Candidate:
    """A point the tool could strike: its pixel (u, v), world point and unit normal (towards the
    camera side), and the object and part the segmenter assigned to that pixel."""

    pixel: tuple[int, int]
    point: np.ndarray
    normal: np.ndarray
    object: str
    part: str


def make_candidates(observation: Observation, segmentation: Segmentation, cfg: VisionConfig,
                    rng: np.random.Generator, cloud: PointCloud | None = None) -> list[Candidate]:
    """Up to ``cfg.candidates_per_object`` candidates for every visible object, in prompt order.

    A pixel qualifies when it lies at least ``cfg.edge_margin_px`` inside its object's mask (normals
    at silhouettes mix surfaces), has valid depth, is not a table-plane point (real masks bleed onto
    the table), and its nearest cloud point has a normal within ``cfg.max_view_angle_deg`` of the
    ray to the camera. Every visible part gets at least one candidate when the budget allows; the
    rest are drawn uniformly from the object's qualifying pixels without replacement. Raises
    :class:`PerceptionError` when no object has a single qualifying pixel.
    """
    cloud = cloud if cloud is not None else scene_cloud(observation, cfg, rng)
    out: list[Candidate] = []
    for obj in segmentation.objects:
        pixels, points, normals = _qualifying(observation, segmentation.object_mask(obj), cloud, cfg)
        if not len(pixels):
            continue
        parts = segmentation.labels[pixels[:, 1], pixels[:, 0]]
        for i in _choose(parts, cfg.candidates_per_object, rng):
            u, v = int(pixels[i, 0]), int(pixels[i, 1])
            label = segmentation.names[parts[i]]
            out.append(Candidate(pixel=(u, v), point=points[i], normal=normals[i], object=label[0],
                                 part=label[1]))
    if not out:
        raise PerceptionError(
            f"no candidate points: none of {len(segmentation.objects)} segmented objects has a pixel with "
            "valid depth and surface normal", "Check the capture's depth and the segmentation masks")
    return out


def random_cloud_point(observation: Observation, segmentation: Segmentation, cfg: VisionConfig,
                       rng: np.random.Generator, cloud: PointCloud | None = None) -> Candidate:
    """A uniformly random point of the table-free cloud that lies on a segmented object.

    The point is the voxel centroid, its pixel the centroid's projection and its object/part the
    label under that pixel. Points on nothing the segmenter labelled (the robot itself, clutter
    that was not prompted) are excluded: there is nothing to annotate or encode there.
    """
    cloud = cloud if cloud is not None else scene_cloud(observation, cfg, rng)
    labels = segmentation.labels[cloud.pixels[:, 1], cloud.pixels[:, 0]]
    ok = cloud.above & (labels >= 0) & _facing(cloud.points, cloud.normals, cloud.camera, cfg)
    index = np.flatnonzero(ok)
    if not len(index):
        raise PerceptionError("no point of the cloud lies on a segmented object above the table",
                              "Check the capture's depth and the segmentation masks")
    i = int(rng.choice(index))
    obj, part = segmentation.names[labels[i]]
    u, v = cloud.pixels[i]
    return Candidate(pixel=(int(u), int(v)), point=cloud.points[i].copy(), normal=cloud.normals[i].copy(),
                     object=obj, part=part)


def _qualifying(observation: Observation, mask: np.ndarray, cloud: PointCloud,
                cfg: VisionConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixels (M, 2) of ``mask`` that can be candidates, with their points and normals."""
    from scipy.ndimage import binary_erosion

    inner = mask
    if cfg.edge_margin_px > 0:
        inner = binary_erosion(mask, iterations=cfg.edge_margin_px, border_value=0)
        if not inner.any():  # a sliver of an object: better its edge than nothing
            inner = mask
    points, pixels = backproject(observation.depth, observation.intrinsics, observation.extrinsics, inner)
    if not len(points):
        return pixels, points, points
    index, dist = cloud.nearest(points)
    normals = cloud.normals[index]
    ok = (dist <= 2.0 * cfg.voxel_size_m) & (cloud.height(points) > cfg.table_plane_distance_m)
    ok &= _facing(points, normals, cloud.camera, cfg)
    return pixels[ok], points[ok], normals[ok]


def _facing(points: np.ndarray, normals: np.ndarray, camera: np.ndarray, cfg: VisionConfig) -> np.ndarray:
    """Finite normals within ``cfg.max_view_angle_deg`` of the direction to the camera."""
    ray = camera - points
    ray /= np.linalg.norm(ray, axis=1, keepdims=True)
    with np.errstate(invalid="ignore"):
        cos = np.einsum("ij,ij->i", np.nan_to_num(normals, nan=0.0), ray)
    return np.isfinite(normals).all(axis=1) & (cos >= np.cos(np.radians(cfg.max_view_angle_deg)))


def _choose(parts: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of ``n`` of the pixels (all if fewer): one per distinct part first, then uniform."""
    if len(parts) <= n:
        return np.arange(len(parts))
    chosen: list[int] = []
    distinct = np.unique(parts)
    if n >= len(distinct):
        chosen = [int(rng.choice(np.flatnonzero(parts == p))) for p in distinct]
    rest = np.setdiff1d(np.arange(len(parts)), chosen)
    extra = rng.choice(rest, size=n - len(chosen), replace=False)
    return np.sort(np.concatenate([np.asarray(chosen, np.int64), extra]))
