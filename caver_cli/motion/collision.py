"""The collision model: the robot with its tool, the table, and an octree of what the camera saw.

* Robot: the convex hulls of the URDF collision meshes (what pybullet collides too), plus the impact
  rod as a cylinder on the hand. Self-collision pairs skip links on the same or adjacent joints and
  pairs that already touch in the home pose (they touch by construction, e.g. the fingers on the hand).
  Links count as touching within ``self_padding_m``: the hulls of coal and pybullet differ by ~2 mm.
* Table: a box (the robot base stands on it, so the base link is not checked against it).
* Environment: an OctoMap octree (``coal.makeOctree``) from the observation's point cloud after
  removing the table plane, the robot's own points and far points. A single camera never sees an
  object's back, so each observed point's shadow (the camera ray behind it, ``occlusion_fill_m``
  deep) is filled as occupied: unknown space is treated as an obstacle.

Everything is in the robot base frame (the frame pinocchio works in). pinocchio and coal are
imported when a model is built, never at package import.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from caver_cli.motion.ik import ArmKinematics
    from caver_cli.robots.base import RobotModel

#: surface samples per square metre of robot hull, for removing the robot from the point cloud
_SURFACE_SAMPLES_PER_M2 = 20_000


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in the world frame (the table), given by its min and max corners."""

    lower: tuple[float, float, float]
    upper: tuple[float, float, float]

    @property
    def top(self) -> float:
        return self.upper[2]


class RobotGeometry:
    """The robot's collision geometry over :class:`ArmKinematics`' reduced model."""

    def __init__(self, kinematics: ArmKinematics, robot: RobotModel, *, self_padding_m: float,
                 seed: int = 0) -> None:
        """``self_padding_m``: robot links closer than this to each other count as colliding."""
        import coal
        import pinocchio as pin

        self.kinematics = kinematics
        self.objects: list = []
        self._local_samples: list[np.ndarray] = []
        rng = np.random.default_rng(seed)
        for obj in kinematics.geometry.geometryObjects:
            mesh = obj.geometry
            mesh.buildConvexHull(True, "Qt")
            hull = mesh.convex
            self.objects.append(pin.GeometryObject(obj.name, obj.parentJoint, obj.parentFrame,
                                                   obj.placement, hull))
            self._local_samples.append(_hull_surface(hull, obj.placement.homogeneous, rng))
        tcp = kinematics.model.frames[kinematics.tcp_id]
        # the rod ends at the tip (the TCP) and reaches tool_length_m back along the tool axis
        rod_centre = tcp.placement * pin.SE3(np.eye(3), np.array([0.0, 0.0, -robot.tool_length_m / 2]))
        self.objects.append(pin.GeometryObject("tool_rod", tcp.parentJoint, kinematics.tcp_id, rod_centre,
                                               coal.Cylinder(robot.tool_radius_m, robot.tool_length_m)))
        self._local_samples.append(_cylinder_surface(robot.tool_radius_m, robot.tool_length_m,
                                                     rod_centre.homogeneous))
        self.joints = [obj.parentJoint for obj in self.objects]
        self.names = [obj.name for obj in self.objects]
        #: the robot's own link, which stands on the table
        self.base_objects = {i for i, j in enumerate(self.joints) if j == 0}
        self.self_padding_m = self_padding_m
        self.self_pairs = self._self_pairs(robot.home_q)

    def _self_pairs(self, home_q: np.ndarray) -> list[tuple[int, int]]:
        import pinocchio as pin

        parents = self.kinematics.model.parents
        candidates = []
        for i in range(len(self.objects)):
            for j in range(i + 1, len(self.objects)):
                a, b = self.joints[i], self.joints[j]
                if a == b or parents[a] == b or parents[b] == a:
                    continue
                candidates.append((i, j))
        geometry = self.geometry_model()
        for i, j in candidates:
            geometry.addCollisionPair(pin.CollisionPair(i, j))
        data = pin.GeometryData(geometry)
        for request in data.collisionRequests:
            request.security_margin = self.self_padding_m
        pin.computeCollisions(self.kinematics.model, self.kinematics.data, geometry, data,
                              np.asarray(home_q, float), False)
        return [pair for k, pair in enumerate(candidates) if not data.collisionResults[k].isCollision()]

    def geometry_model(self):
        """A fresh pinocchio GeometryModel holding the robot's objects (no pairs yet)."""
        import pinocchio as pin

        model = pin.GeometryModel()
        for obj in self.objects:
            model.addGeometryObject(obj)
        return model

    def surface_points(self, q: np.ndarray) -> np.ndarray:
        """Points on the robot's surface at ``q`` (N,3, base frame)."""
        placements = self.kinematics.link_placements(q)
        parts = []
        for joint, local in zip(self.joints, self._local_samples):
            pose = placements[joint].homogeneous
            parts.append(local @ pose[:3, :3].T + pose[:3, 3])
        return np.concatenate(parts)


class CollisionScene:
    """Robot vs itself, the table and one octree: answers "is configuration q free?"."""

    def __init__(self, robot: RobotGeometry, table_base: tuple[np.ndarray, np.ndarray], points: np.ndarray,
                 *, resolution_m: float, padding_m: float) -> None:
        """``table_base`` is the table box (centre pose in the base frame, size); ``points`` (N,3,
        base frame) become the octree; environment pairs count as colliding within ``padding_m``."""
        import coal
        import pinocchio as pin

        self._pin = pin
        self.robot = robot
        self.geometry = robot.geometry_model()
        n_robot = len(robot.objects)
        table_pose, table_size = table_base
        table = pin.GeometryObject("table", 0, 0, pin.SE3(table_pose), coal.Box(*table_size))
        table_id = self.geometry.addGeometryObject(table)
        env_ids = [table_id]
        self.n_points = len(points)
        if len(points):
            octree = coal.makeOctree(np.ascontiguousarray(points, dtype=float), resolution_m)
            env_ids.append(self.geometry.addGeometryObject(
                pin.GeometryObject("octree", 0, 0, pin.SE3.Identity(), octree)))
        for i, j in robot.self_pairs:
            self.geometry.addCollisionPair(pin.CollisionPair(i, j))
        n_self = len(robot.self_pairs)
        for env in env_ids:
            for i in range(n_robot):
                if env == table_id and i in robot.base_objects:
                    continue
                self.geometry.addCollisionPair(pin.CollisionPair(i, env))
        self.data = pin.GeometryData(self.geometry)
        for k in range(len(self.geometry.collisionPairs)):
            self.data.collisionRequests[k].security_margin = robot.self_padding_m if k < n_self else padding_m
        self._model = robot.kinematics.model
        self._kin_data = robot.kinematics.model.createData()
        self.checks = 0

    def is_free(self, q: np.ndarray) -> bool:
        """True when ``q`` collides with nothing (the environment within the padding counts)."""
        self.checks += 1
        return not self._pin.computeCollisions(self._model, self._kin_data, self.geometry, self.data,
                                               np.asarray(q, float), True)

    def collisions(self, q: np.ndarray) -> list[tuple[str, str]]:
        """Every colliding pair at ``q`` by name (for messages and tests)."""
        self._pin.computeCollisions(self._model, self._kin_data, self.geometry, self.data,
                                    np.asarray(q, float), False)
        names = [obj.name for obj in self.geometry.geometryObjects]
        return [(names[p.first], names[p.second]) for k, p in enumerate(self.geometry.collisionPairs)
                if self.data.collisionResults[k].isCollision()]

    def path_is_free(self, path: np.ndarray) -> int | None:
        """Index of the first state of ``path`` (K x n) in collision, or None when all are free."""
        for k, q in enumerate(path):
            if not self.is_free(q):
                return k
        return None


@dataclass(frozen=True)
class MapSettings:
    """How an observation's points become the octree (from ``MotionConfig``)."""

    resolution_m: float
    padding_m: float
    table: Box
    table_margin_m: float
    self_filter_m: float
    occlusion_fill_m: float


class EnvironmentMap:
    """The obstacle points of one observation (base frame) and the collision scenes built from them.

    ``capture_q`` is where the robot was when the camera captured: its own points are removed there.
    """

    def __init__(self, robot: RobotGeometry, points_world: np.ndarray, camera_world: np.ndarray,
                 capture_q: np.ndarray, settings: MapSettings) -> None:
        kin = robot.kinematics
        self.robot = robot
        self.settings = settings
        res = settings.resolution_m
        lower, upper = np.array(settings.table.lower, float), np.array(settings.table.upper, float)
        centre = np.eye(4)
        centre[:3, 3] = (lower + upper) / 2
        #: the table box: its centre pose in the base frame and its size
        self.table_base = (kin.to_base(centre), upper - lower)
        pts = np.asarray(points_world, float).reshape(-1, 3)
        floor = settings.table.top + settings.table_margin_m
        pts = pts[np.all(np.isfinite(pts), axis=1) & (pts[:, 2] > floor)]
        # only what the robot could touch matters: the reach bound plus the tool, plus a margin
        shoulder = kin.to_world(kin.shoulder[None])[0]
        horizon = kin.reach_m + kin.tool_reach_m + 0.2
        pts = pts[np.linalg.norm(pts - shoulder, axis=1) < horizon]
        pts = self._remove_robot(_voxel_thin(pts, res / 2), capture_q)
        #: what the camera saw of the obstacles (world frame)
        self.observed_world = pts
        filled = _fill_shadows(pts, np.asarray(camera_world, float).reshape(3), settings.occlusion_fill_m,
                               res, floor)
        # one point per octree leaf is enough (octomap leaves are aligned to multiples of the
        # resolution in the octree's frame, the base frame), and makes the octree cheap to rebuild
        self._points_base = _voxel_thin(kin.to_base(filled), res) if len(filled) else filled
        #: the occupied points the octree is built from, one per leaf (world frame)
        self.points_world = kin.to_world(self._points_base) if len(filled) else filled
        self._full: CollisionScene | None = None

    def occupied(self, points_world: np.ndarray) -> np.ndarray:
        """Whether the octree leaf holding each world point (N,3) is occupied in the full map."""
        res = self.settings.resolution_m
        query = _leaf_keys(self.robot.kinematics.to_base(np.asarray(points_world, float).reshape(-1, 3)), res)
        return np.isin(query, _leaf_keys(self._points_base, res))

    def _remove_robot(self, pts: np.ndarray, capture_q: np.ndarray) -> np.ndarray:
        """``pts`` without the points within ``self_filter_m`` of the robot's surface at ``capture_q``."""
        from scipy.spatial import cKDTree

        if not len(pts):
            return pts
        surface = self.robot.kinematics.to_world(self.robot.surface_points(capture_q))
        dist, _ = cKDTree(surface).query(pts, distance_upper_bound=self.settings.self_filter_m)
        return pts[~np.isfinite(dist)]

    def scene(self, clear_point_world: np.ndarray | None = None, clear_radius_m: float = 0.0) -> CollisionScene:
        """The collision scene of the whole map, or of the map without the points within
        ``clear_radius_m`` of ``clear_point_world`` (a strike target's neighbourhood)."""
        s = self.settings
        if clear_point_world is None:
            if self._full is None:
                self._full = CollisionScene(self.robot, self.table_base, self._points_base,
                                            resolution_m=s.resolution_m, padding_m=s.padding_m)
            return self._full
        centre = np.asarray(clear_point_world, float).reshape(1, 3)
        keep = np.linalg.norm(self.points_world - centre, axis=1) > clear_radius_m
        return CollisionScene(self.robot, self.table_base, self._points_base[keep],
                              resolution_m=s.resolution_m, padding_m=s.padding_m)


def _leaf_keys(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """One integer per voxel of side ``voxel_m`` (aligned to multiples of it) holding each point."""
    keys = np.floor(np.asarray(points).reshape(-1, 3) / voxel_m).astype(np.int64) + (1 << 20)
    return (keys[:, 0] << 42) | (keys[:, 1] << 21) | keys[:, 2]


def _voxel_thin(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """One point (the first) per occupied voxel of side ``voxel_m``."""
    if not len(points):
        return points
    keys = np.floor(points / voxel_m).astype(np.int64)
    keys -= keys.min(axis=0)
    span = keys.max(axis=0) + 1
    flat = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]
    _, first = np.unique(flat, return_index=True)
    return points[np.sort(first)]


def _fill_shadows(points: np.ndarray, camera: np.ndarray, depth_m: float, step_m: float,
                  floor_z: float) -> np.ndarray:
    """``points`` plus samples every ``step_m`` along each camera ray behind them, ``depth_m`` deep,
    stopping at the table (``floor_z``)."""
    if not len(points) or depth_m <= 0:
        return points
    rays = points - camera
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    offsets = np.arange(1, int(math.floor(depth_m / step_m)) + 1) * step_m
    behind = points[None, :, :] + offsets[:, None, None] * rays[None, :, :]
    behind = behind.reshape(-1, 3)
    behind = behind[behind[:, 2] > floor_z]
    return np.concatenate([points, behind])


def _hull_surface(hull, placement: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Points spread uniformly over a coal convex hull's triangles, in its joint's frame."""
    vertices = np.asarray(hull.points())
    tris = np.array([[hull.polygons(k)[i] for i in range(3)] for k in range(hull.num_polygons)])
    a, b, c = vertices[tris[:, 0]], vertices[tris[:, 1]], vertices[tris[:, 2]]
    areas = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    count = max(int(areas.sum() * _SURFACE_SAMPLES_PER_M2), len(tris))
    pick = rng.choice(len(tris), size=count, p=areas / areas.sum())
    u, v = rng.random((2, count))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    local = a[pick] + u[:, None] * (b - a)[pick] + v[:, None] * (c - a)[pick]
    local = np.concatenate([local, vertices])
    return local @ placement[:3, :3].T + placement[:3, 3]


def _cylinder_surface(radius: float, length: float, placement: np.ndarray) -> np.ndarray:
    """Points on a z-axis cylinder's side and caps (centred at its placement), in its joint's frame."""
    step = 0.005
    angles = np.linspace(0, 2 * math.pi, max(8, int(2 * math.pi * radius / step)), endpoint=False)
    heights = np.linspace(-length / 2, length / 2, max(2, int(length / step) + 1))
    ring = np.stack([radius * np.cos(angles), radius * np.sin(angles)], axis=1)
    side = np.concatenate([np.column_stack([ring, np.full(len(ring), h)]) for h in heights])
    caps = np.array([[0.0, 0.0, -length / 2], [0.0, 0.0, length / 2]])
    local = np.concatenate([side, caps])
    return local @ placement[:3, :3].T + placement[:3, 3]
