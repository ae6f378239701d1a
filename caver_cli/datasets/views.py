"""A data set's meshes as the robot's camera sees them: on the table, rendered by pybullet.

Each object stands alone at the camera's target on the simulator's table (``caver_cli.sim.world``:
the same table, the same ``Camera`` from ``configs/default.yaml`` ``camera:``, hence the same image
size, field of view, measured principal point and depth conversion as in exploration) and is
turned about the vertical to give a few viewpoints. A view is an ``Observation`` with the
simulator's segmentation image, so :class:`~caver_cli.vision.segment.SimSegmenter` segments it
exactly as during exploration; an ObjectFolder object is one part, ``WHOLE_PART``.

Visible vertices are the hit points: a mesh vertex is visible in a view when it projects inside the
image onto a pixel of the object at least ``vision.edge_margin_px`` inside its mask (the exploration
candidates' rule), the rendered depth there matches its own depth within
``fit_weights.depth_tolerance_m``, and its normal faces the camera within
``vision.max_view_angle_deg``. Of several vertices on one pixel the one nearest in depth is kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from caver_cli.datasets.mesh import Mesh
from caver_cli.robots.base import Observation
from caver_cli.vision.segment import WHOLE_PART

if TYPE_CHECKING:
    from caver_cli.config import CaverConfig

_UP_FIX = {"z": np.eye(3), "y": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])}
"""Rotation taking a mesh's up axis to world +z."""


@dataclass(frozen=True)
class View:
    """One rendering of an object and its visible vertices (indices into the mesh, their pixels (u, v),
    world points and unit world normals)."""

    observation: Observation
    yaw_deg: float
    vertex: np.ndarray
    pixel: np.ndarray
    point: np.ndarray
    normal: np.ndarray


def object_pose(mesh: Mesh, scale: float, yaw_deg: float, up_axis: str, target_xy: tuple[float, float],
                table_top: float) -> tuple[np.ndarray, np.ndarray]:
    """(R, p): world = R @ (scale * vertex) + p puts the mesh upright, turned by ``yaw_deg``, its
    bounding box centred over ``target_xy`` and its lowest point on the table."""
    yaw = math.radians(yaw_deg)
    turn = np.array([[math.cos(yaw), -math.sin(yaw), 0.0], [math.sin(yaw), math.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    rotation = turn @ _UP_FIX[up_axis]
    placed = scale * mesh.vertices @ rotation.T
    lo, hi = placed.min(axis=0), placed.max(axis=0)
    offset = np.array([target_xy[0] - (lo[0] + hi[0]) / 2, target_xy[1] - (lo[1] + hi[1]) / 2, table_top - lo[2]])
    return rotation, offset


class TableRenderer:
    """A pybullet DIRECT client with the simulator's table and camera; renders one object at a time."""

    def __init__(self, config: CaverConfig) -> None:
        self.config = config
        self.client: Any = None
        self.camera: Any = None

    def __enter__(self) -> TableRenderer:
        from caver_cli.sim.world import Camera, c_stdout_silenced, import_pybullet

        pybullet = import_pybullet()  # first: bullet_client imports it too, and would print its banner
        import pybullet_data
        from pybullet_utils.bullet_client import BulletClient

        with c_stdout_silenced():
            self.client = BulletClient(connection_mode=pybullet.DIRECT)
        self.client.setAdditionalSearchPath(pybullet_data.getDataPath())
        self.camera = Camera(self.config.camera, self.client)
        return self

    def _fresh_table(self) -> None:
        """An empty world with just the table: shapes of earlier objects are freed (a thousand large
        meshes would otherwise stay loaded)."""
        from caver_cli.sim.world import TABLE_CENTRE

        self.client.resetSimulation()
        self.client.loadURDF("table/table.urdf", [*TABLE_CENTRE, 0.0], useFixedBase=True)

    def __exit__(self, *exc: object) -> None:
        if self.client is not None:
            self.client.disconnect()
            self.client = None

    def views(self, mesh_file: Path, mesh: Mesh, *, name: str, scale: float, yaws: list[float],
              up_axis: str) -> list[View]:
        """Render ``mesh_file`` (whose geometry is ``mesh``) at each yaw and find its visible vertices."""
        from caver_cli.sim.world import TABLE_TOP, quaternion_from_matrix

        c = self.client
        self._fresh_table()
        shape = c.createVisualShape(c.GEOM_MESH, fileName=str(mesh_file), meshScale=[scale] * 3)
        views = []
        for yaw in yaws:
            rotation, offset = object_pose(mesh, scale, yaw, up_axis, tuple(self.config.camera.target[:2]), TABLE_TOP)
            body = c.createMultiBody(baseMass=0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=shape,
                                     basePosition=offset.tolist(),
                                     baseOrientation=quaternion_from_matrix(rotation).tolist())
            try:
                rgb, depth, raw = self.camera.render(c)
            finally:
                c.removeBody(body)
            seg = np.where((raw >= 0) & ((raw & ((1 << 24) - 1)) == body), 0, -1).astype(np.int32)
            observation = Observation(rgb=rgb, depth=depth, intrinsics=self.camera.intrinsics.copy(),
                                      extrinsics=self.camera.extrinsics.copy(), timestamp=0.0, objects=(name,),
                                      segmentation=seg, segment_labels={0: (name, WHOLE_PART)})
            world = scale * mesh.vertices @ rotation.T + offset
            normals = mesh.normals @ rotation.T
            index, pixels = visible_vertices(observation, world, normals, self.config)
            views.append(View(observation=observation, yaw_deg=float(yaw), vertex=index, pixel=pixels,
                              point=world[index], normal=normals[index]))
        return views


def visible_vertices(observation: Observation, world: np.ndarray, normals: np.ndarray,
                     config: CaverConfig) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the visible vertices (module docstring) and their pixels (M, 2) as (u, v)."""
    from scipy.ndimage import binary_erosion

    from caver_cli.vision.pointcloud import project

    vision = config.vision
    mask = observation.segmentation >= 0
    if vision.edge_margin_px > 0 and mask.any():
        inner = binary_erosion(mask, iterations=vision.edge_margin_px, border_value=0)
        mask = inner if inner.any() else mask
    pose = observation.extrinsics
    z = (world - pose[:3, 3]) @ pose[:3, 2]
    in_front = z > 0
    uv = np.full((len(world), 2), -1, np.int64)
    uv[in_front] = np.rint(project(world[in_front], observation.intrinsics, pose)).astype(np.int64)
    h, w = mask.shape
    ok = in_front & (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
    ok[ok] = mask[uv[ok, 1], uv[ok, 0]]
    gap = np.full(len(world), np.inf)
    gap[ok] = np.abs(observation.depth[uv[ok, 1], uv[ok, 0]] - z[ok])
    ok &= gap <= config.fit_weights.depth_tolerance_m
    ray = pose[:3, 3] - world
    ray /= np.maximum(np.linalg.norm(ray, axis=1, keepdims=True), 1e-12)
    ok &= np.einsum("ij,ij->i", normals, ray) >= math.cos(math.radians(vision.max_view_angle_deg))
    index = np.flatnonzero(ok)
    if not len(index):
        return index, np.zeros((0, 2), np.int64)
    order = np.lexsort((gap[index], uv[index, 1], uv[index, 0]))  # per pixel, the best depth match first
    index = index[order]
    first = np.ones(len(index), bool)
    first[1:] = np.any(uv[index[1:]] != uv[index[:-1]], axis=1)
    index = np.sort(index[first])
    return index, uv[index]
