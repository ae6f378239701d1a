"""Point clouds from RGB-D observations: back-projection, voxel down-sampling, normals, the table plane.

:func:`scene_cloud` turns a capture into the cloud that perception and motion planning share:
open3d voxel down-sampling (uniform density, so normal neighbourhoods and random sampling do not
depend on how close a surface is to the camera), open3d normals oriented towards the camera (the
side the tool can reach), and the table plane found by RANSAC over near-horizontal planes so that
table points can be removed from objects and from the Random baseline's samples.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from caver_cli.config import VisionConfig
from caver_cli.errors import PerceptionError
from caver_cli.robots.base import Observation

_UP = np.array([0.0, 0.0, 1.0])


def backproject(depth: np.ndarray, intrinsics: np.ndarray, extrinsics: np.ndarray,
                mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World points of every valid depth pixel (optionally only under ``mask``).

    ``intrinsics`` is the 3x3 pinhole matrix and ``extrinsics`` camera-to-world (OpenCV axes: x right,
    y down, z forward). Returns (points (N,3) in the world frame, pixels (N,2) as (u, v)).
    """
    h, w = depth.shape
    valid = np.isfinite(depth) & (depth > 0)
    if mask is not None:
        valid &= mask
    v, u = np.nonzero(valid)
    z = depth[v, u].astype(np.float64)
    fx, fy, cx, cy = intrinsics[0, 0], intrinsics[1, 1], intrinsics[0, 2], intrinsics[1, 2]
    cam = np.stack([(u - cx) * z / fx, (v - cy) * z / fy, z], axis=1)
    world = cam @ extrinsics[:3, :3].T + extrinsics[:3, 3]
    return world, np.stack([u, v], axis=1)


def project(points: np.ndarray, intrinsics: np.ndarray, extrinsics: np.ndarray) -> np.ndarray:
    """Pixel coordinates (N, 2) as float (u, v) of world points (the inverse of :func:`backproject`)."""
    cam = (np.asarray(points, np.float64) - extrinsics[:3, 3]) @ extrinsics[:3, :3]
    z = cam[:, 2]
    return np.stack([intrinsics[0, 0] * cam[:, 0] / z + intrinsics[0, 2],
                     intrinsics[1, 1] * cam[:, 1] / z + intrinsics[1, 2]], axis=1)


@dataclass(frozen=True)
class PointCloud:
    """A down-sampled scene cloud in the world frame.

    ``normals`` are unit vectors oriented towards ``camera`` (NaN where open3d found too few
    neighbours); ``pixels`` (int (u, v)) is where each point projects in the capture. ``plane``
    is the table plane (a, b, c, d) with unit normal (a, b, c) pointing up, or None when no
    near-horizontal plane was found; ``table`` marks its inliers and ``above`` the points higher
    than the plane by more than the inlier distance (what is left once the table is removed).
    """

    points: np.ndarray
    normals: np.ndarray
    pixels: np.ndarray
    camera: np.ndarray
    plane: np.ndarray | None
    table: np.ndarray
    above: np.ndarray

    def __len__(self) -> int:
        return len(self.points)

    @cached_property
    def _tree(self):
        from scipy.spatial import cKDTree

        return cKDTree(self.points)

    def nearest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Index of and distance (m) to the nearest cloud point of each of (N, 3) ``points``."""
        dist, index = self._tree.query(np.asarray(points, np.float64), k=1)
        return index, dist

    def height(self, points: np.ndarray) -> np.ndarray:
        """Signed height (m) of (N, 3) points above the table plane (+inf everywhere without one)."""
        points = np.asarray(points, np.float64)
        if self.plane is None:
            return np.full(len(points), np.inf)
        return points @ self.plane[:3] + self.plane[3]


def scene_cloud(observation: Observation, cfg: VisionConfig, rng: np.random.Generator) -> PointCloud:
    """The observation's cloud: voxel down-sampled, with camera-facing normals and the table plane.

    ``rng`` drives the plane RANSAC, so a seed gives the same cloud every time.
    """
    import open3d as o3d

    points, _ = backproject(observation.depth, observation.intrinsics, observation.extrinsics)
    if not len(points):
        raise PerceptionError("the capture has no valid depth pixel", "Check the depth camera")
    camera = np.asarray(observation.extrinsics[:3, 3], np.float64)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    pcd = pcd.voxel_down_sample(cfg.voxel_size_m)
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=cfg.normal_radius_m,
                                                              max_nn=cfg.normal_max_nn))
    pcd.orient_normals_towards_camera_location(camera)
    down = np.asarray(pcd.points)
    normals = np.asarray(pcd.normals).copy()
    length = np.linalg.norm(normals, axis=1)
    normals[~(length > 0.5)] = np.nan  # open3d leaves (0, 0, 0) where a point had too few neighbours

    h, w = observation.depth.shape
    uv = np.rint(project(down, observation.intrinsics, observation.extrinsics)).astype(np.int64)
    uv[:, 0] = np.clip(uv[:, 0], 0, w - 1)
    uv[:, 1] = np.clip(uv[:, 1], 0, h - 1)

    plane = fit_table_plane(down, normals, distance=cfg.table_plane_distance_m,
                            max_tilt_deg=cfg.table_max_tilt_deg, iterations=cfg.table_ransac_iterations,
                            rng=rng)
    if plane is None:
        table = np.zeros(len(down), bool)
        above = np.ones(len(down), bool)
    else:
        height = down @ plane[:3] + plane[3]
        table = (np.abs(height) <= cfg.table_plane_distance_m) & _upright(normals, cfg.table_max_tilt_deg)
        above = height > cfg.table_plane_distance_m
    return PointCloud(points=down, normals=normals, pixels=uv, camera=camera, plane=plane,
                      table=table, above=above)


def fit_table_plane(points: np.ndarray, normals: np.ndarray, *, distance: float, max_tilt_deg: float,
                    iterations: int, rng: np.random.Generator, min_inliers: int = 50) -> np.ndarray | None:
    """The near-horizontal plane with most inliers (RANSAC), refined by least squares on them.

    Hypotheses come from three random points; only planes within ``max_tilt_deg`` of world +z
    count, and an inlier must lie within ``distance`` of the plane with its normal within the same
    tilt (so an object's vertical wall touching the table does not vote for it). The table is the
    winner: in a tabletop capture it is the largest horizontal surface. Returns (a, b, c, d) with
    (a, b, c) a unit normal pointing up, or None if no plane has ``min_inliers`` inliers.
    """
    upright = _upright(normals, max_tilt_deg)
    candidates = points[upright]
    if len(candidates) < max(3, min_inliers):
        return None
    cos_tilt = np.cos(np.radians(max_tilt_deg))
    best, best_count = None, min_inliers - 1
    for start in range(0, iterations, 64):
        n_hyp = min(64, iterations - start)
        idx = rng.integers(0, len(candidates), size=(n_hyp, 3))
        a, b, c = candidates[idx[:, 0]], candidates[idx[:, 1]], candidates[idx[:, 2]]
        normal = np.cross(b - a, c - a)
        length = np.linalg.norm(normal, axis=1)
        ok = length > 1e-9
        normal = normal[ok] / length[ok, None]
        normal *= np.sign(normal[:, 2:3] + 1e-12)
        keep = normal[:, 2] >= cos_tilt
        normal, anchor = normal[keep], a[ok][keep]
        if not len(normal):
            continue
        offset = -np.einsum("ij,ij->i", normal, anchor)
        counts = (np.abs(candidates @ normal.T + offset) <= distance).sum(axis=0)
        top = int(np.argmax(counts))
        if counts[top] > best_count:
            best_count, best = int(counts[top]), np.append(normal[top], offset[top])
    if best is None:
        return None
    inliers = candidates[np.abs(candidates @ best[:3] + best[3]) <= distance]
    centre = inliers.mean(axis=0)
    normal = np.linalg.svd(inliers - centre, full_matrices=False)[2][-1]
    normal *= np.sign(normal[2])
    return np.append(normal, -normal @ centre)


def _upright(normals: np.ndarray, max_tilt_deg: float) -> np.ndarray:
    """Normals within ``max_tilt_deg`` of world +z (NaN normals are not)."""
    with np.errstate(invalid="ignore"):
        return np.nan_to_num(normals @ _UP, nan=-1.0) >= np.cos(np.radians(max_tilt_deg))
