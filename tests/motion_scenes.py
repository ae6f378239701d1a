"""pybullet scenes for the motion tests and benchmark: the table, primitive objects on it, the Panda
with its impact rod, the configured camera, and pybullet's own collision check of a joint path.

The planner never sees these bodies: it gets a rendered RGB-D Observation, exactly as the explore
loop will. pybullet is the independent judge of whether a path really is collision-free.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from caver_cli.config import CameraConfig
from caver_cli.robots.base import Observation
from caver_cli.robots.panda import FINGER_JOINT_INDICES, FLANGE_LINK_INDEX, panda_model

TABLE_TOP = 0.625
BASE_POSE = np.eye(4)
BASE_POSE[2, 3] = TABLE_TOP
#: pybullet link indices of the arm joints, and of the links the rod is rigidly part of
ARM_JOINT_INDICES = tuple(range(7))
_ROD_RIGID_LINKS = (6, 7, 8, 9, 10, 11)


@dataclass(frozen=True)
class Shape:
    """A primitive standing on the table: a box (``size`` = full x, y, z) or a cylinder
    (``size`` = radius, height, unused), at ``xy`` with ``yaw`` (rad)."""

    kind: str
    size: tuple[float, float, float]
    xy: tuple[float, float]
    yaw: float = 0.0

    @property
    def height(self) -> float:
        return self.size[2] if self.kind == "box" else self.size[1]

    def pose(self) -> np.ndarray:
        pose = np.eye(4)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        pose[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
        pose[:3, 3] = [self.xy[0], self.xy[1], TABLE_TOP + self.height / 2]
        return pose

    def normal_at(self, point: np.ndarray) -> np.ndarray:
        """The outward surface normal (world) at a surface ``point``."""
        pose = self.pose()
        local = pose[:3, :3].T @ (np.asarray(point) - pose[:3, 3])
        if self.kind == "box":
            half = np.asarray(self.size) / 2
            axis = int(np.argmax(np.abs(local) / half))
            n = np.zeros(3)
            n[axis] = np.sign(local[axis])
        else:
            radius, height = self.size[0], self.size[1]
            if abs(local[2] - height / 2) < abs(math.hypot(local[0], local[1]) - radius):
                n = np.array([0.0, 0.0, 1.0])
            else:
                n = np.array([local[0], local[1], 0.0]) / math.hypot(local[0], local[1])
        return pose[:3, :3] @ n


def random_shapes(rng: np.random.Generator, count: int) -> list[Shape]:
    """``count`` non-overlapping boxes and cylinders (4-25 cm tall) where the kitchen scenes put
    objects: x in [0.3, 0.75], |y| < 0.4."""
    shapes: list[Shape] = []
    while len(shapes) < count:
        if rng.random() < 0.5:
            size = (rng.uniform(0.05, 0.14), rng.uniform(0.05, 0.14), rng.uniform(0.04, 0.25))
            shape = Shape("box", tuple(size), (rng.uniform(0.3, 0.75), rng.uniform(-0.35, 0.35)),
                          rng.uniform(-math.pi, math.pi))
            radius = math.hypot(size[0], size[1]) / 2
        else:
            radius = rng.uniform(0.03, 0.07)
            shape = Shape("cylinder", (radius, rng.uniform(0.04, 0.25), 0.0),
                          (rng.uniform(0.3, 0.75), rng.uniform(-0.35, 0.35)))
        if all(math.dist(shape.xy, other.xy) > radius + _footprint(other) + 0.05 for other in shapes):
            shapes.append(shape)
    return shapes


def _footprint(shape: Shape) -> float:
    return math.hypot(shape.size[0], shape.size[1]) / 2 if shape.kind == "box" else shape.size[0]


def camera_matrices(cam: CameraConfig) -> tuple[np.ndarray, np.ndarray]:
    """(intrinsics 3x3, extrinsics camera-to-world 4x4 in OpenCV axes) of the configured camera,
    exactly as the simulated robot reports them (its measured TinyRenderer principal point)."""
    import pybullet

    from caver_cli.sim.world import Camera

    camera = Camera(cam, pybullet)  # only the client-free matrix helpers are used
    return camera.intrinsics, camera.extrinsics


class BulletScene:
    """A pybullet DIRECT world: table, ``shapes``, the Panda on the table and a rod at its TCP."""

    def __init__(self, shapes: list[Shape]) -> None:
        import pybullet as p
        import pybullet_data

        self.p = p
        self.model = panda_model(BASE_POSE)
        self.shapes = shapes
        self.cid = p.connect(p.DIRECT)
        data = pybullet_data.getDataPath()
        self.table = p.loadURDF(f"{data}/table/table.urdf", [0.5, 0, 0], useFixedBase=True, physicsClientId=self.cid)
        self.robot = p.loadURDF(str(self.model.urdf), BASE_POSE[:3, 3].tolist(), useFixedBase=True,
                                flags=p.URDF_USE_SELF_COLLISION, physicsClientId=self.cid)
        for joint, value in zip(FINGER_JOINT_INDICES, self.model.gripper_q):
            p.resetJointState(self.robot, joint, value, physicsClientId=self.cid)
        self.objects = [self._add(shape) for shape in shapes]
        rod = p.createCollisionShape(p.GEOM_CYLINDER, radius=self.model.tool_radius_m,
                                     height=self.model.tool_length_m, physicsClientId=self.cid)
        rod_visual = p.createVisualShape(p.GEOM_CYLINDER, radius=self.model.tool_radius_m,
                                         length=self.model.tool_length_m, physicsClientId=self.cid)
        self.rod = p.createMultiBody(0, rod, rod_visual, physicsClientId=self.cid)
        self.obstacles = [self.table, *self.objects]
        self.set_q(self.model.home_q)

    def _add(self, shape: Shape) -> int:
        p = self.p
        if shape.kind == "box":
            half = [s / 2 for s in shape.size]
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=self.cid)
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, physicsClientId=self.cid)
        else:
            col = p.createCollisionShape(p.GEOM_CYLINDER, radius=shape.size[0], height=shape.size[1],
                                         physicsClientId=self.cid)
            vis = p.createVisualShape(p.GEOM_CYLINDER, radius=shape.size[0], length=shape.size[1],
                                      physicsClientId=self.cid)
        pose = shape.pose()
        quat = p.getQuaternionFromEuler([0, 0, shape.yaw])
        return p.createMultiBody(0, col, vis, pose[:3, 3].tolist(), quat, physicsClientId=self.cid)

    def close(self) -> None:
        self.p.disconnect(self.cid)

    # kinematics ----------------------------------------------------------------------------
    def set_q(self, q: np.ndarray) -> None:
        """Put the arm at ``q`` and the rod on its TCP."""
        p = self.p
        for joint, value in zip(ARM_JOINT_INDICES, q):
            p.resetJointState(self.robot, joint, float(value), physicsClientId=self.cid)
        tcp = self.tcp_pose()
        centre = tcp @ np.array([0, 0, -self.model.tool_length_m / 2, 1.0])
        quat = _quaternion(tcp[:3, :3])
        p.resetBasePositionAndOrientation(self.rod, centre[:3].tolist(), quat, physicsClientId=self.cid)

    def tcp_pose(self) -> np.ndarray:
        """The tool tip pose (world) pybullet computes for the current joints."""
        state = self.p.getLinkState(self.robot, FLANGE_LINK_INDEX, computeForwardKinematics=True,
                                    physicsClientId=self.cid)
        pose = np.eye(4)
        pose[:3, :3] = np.array(self.p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        pose[:3, 3] = state[4]
        return pose @ self.model.tcp_offset

    # pybullet's judgement --------------------------------------------------------------------
    def collisions(self, q: np.ndarray, margin: float = 0.0) -> list[str]:
        """Every contact pybullet finds at ``q`` (distance <= ``margin``): robot links and rod vs the
        table and the objects, and robot self-collisions between non-adjacent links. The two known
        traps are excluded: the base resting on the table, and link7-hand / finger-finger, which
        always touch."""
        p = self.p
        self.set_q(q)
        found = []
        for body in self.obstacles:
            for c in p.getClosestPoints(self.robot, body, margin, physicsClientId=self.cid):
                if body == self.table and c[3] == -1:
                    continue
                found.append(f"link{c[3]}-body{body}")
            for _ in p.getClosestPoints(self.rod, body, margin, physicsClientId=self.cid):
                found.append(f"rod-body{body}")
        found += panda_self_collisions(p, self.cid, self.robot, margin)
        for link in (-1, *range(6)):
            if p.getClosestPoints(self.rod, self.robot, margin, -1, link, physicsClientId=self.cid):
                found.append(f"rod-link{link}")
        return found

    def collides(self, q: np.ndarray, margin: float = 0.0) -> bool:
        return bool(self.collisions(q, margin))

    def path_collisions(self, path: np.ndarray) -> list[tuple[int, list[str]]]:
        """(row, contacts) for every row of ``path`` where pybullet finds a contact."""
        bad = []
        for k, q in enumerate(path):
            hits = self.collisions(q)
            if hits:
                bad.append((k, hits))
        return bad

    # sensing ---------------------------------------------------------------------------------
    def capture(self, cam: CameraConfig, q: np.ndarray, rng: np.random.Generator) -> Observation:
        """An RGB-D capture from the configured camera with the arm at ``q`` (depth noise added)."""
        p = self.p
        self.set_q(q)
        intrinsics, extrinsics = camera_matrices(cam)
        view = p.computeViewMatrix(list(cam.position), list(cam.target), list(cam.up))
        proj = p.computeProjectionMatrixFOV(cam.fov_deg, cam.width / cam.height, cam.near_m, cam.far_m)
        _, _, rgba, depth_buf, seg = p.getCameraImage(cam.width, cam.height, view, proj,
                                                      renderer=p.ER_TINY_RENDERER, physicsClientId=self.cid)
        rgba = np.asarray(rgba, np.uint8).reshape(cam.height, cam.width, 4)
        d = np.asarray(depth_buf, float).reshape(cam.height, cam.width)
        seg = np.asarray(seg, np.int32).reshape(cam.height, cam.width)
        depth = cam.far_m * cam.near_m / (cam.far_m - (cam.far_m - cam.near_m) * d)
        depth = depth + rng.normal(0, cam.depth_noise_m, depth.shape)
        depth[seg < 0] = 0.0
        objects = {body: f"object{i}" for i, body in enumerate(self.objects)}
        segmentation = np.where(np.isin(seg, list(objects)), seg, -1).astype(np.int32)
        return Observation(rgb=rgba[..., :3].copy(), depth=depth.astype(np.float32), intrinsics=intrinsics,
                           extrinsics=extrinsics, timestamp=0.0, objects=tuple(objects.values()),
                           segmentation=segmentation,
                           segment_labels={body: (name, "body") for body, name in objects.items()})

    def candidates(self, observation: Observation, rng: np.random.Generator, count: int) -> list[Candidate]:
        """``count`` strike candidates on the objects' visible surfaces: pixels of the capture with
        the exact surface normal of the shape (facing the camera), ``count`` per scene at most."""
        from caver_cli.vision.pointcloud import backproject

        seg = observation.segmentation
        points, pixels = backproject(observation.depth, observation.intrinsics, observation.extrinsics,
                                     mask=seg >= 0)
        labels = seg[pixels[:, 1], pixels[:, 0]]
        camera = observation.extrinsics[:3, 3]
        out = []
        for k in rng.permutation(len(points)):
            shape = self.shapes[self.objects.index(int(labels[k]))]
            normal = shape.normal_at(points[k])
            view = camera - points[k]
            if np.dot(normal, view) / np.linalg.norm(view) < 0.2:
                continue
            out.append(Candidate(points[k], normal, self.objects.index(int(labels[k]))))
            if len(out) == count:
                break
        return out


def panda_self_collisions(p, cid: int, robot: int, margin: float, rod_link: int | None = None) -> list[str]:
    """Self-contacts of a pybullet Panda between links that are not neighbours: link0 (-1), links
    1-7 (0-6), hand (8), fingers (9, 10) and, when the rod is a link of the robot, the rod. Skipped:
    adjacent links, link7-hand and finger-finger (they always touch), and the rod vs the links it
    is rigidly part of (link7, hand, fingers)."""
    links = [-1, *range(7), 8, 9, 10]
    found = []
    for i, a in enumerate(links):
        for b in links[i + 1:]:
            if b - a <= 1 or (a, b) in ((6, 8), (8, 9), (8, 10), (9, 10)):
                continue
            if p.getClosestPoints(robot, robot, margin, a, b, physicsClientId=cid):
                found.append(f"link{a}-link{b}")
    if rod_link is not None:
        for link in (-1, *range(6)):
            if p.getClosestPoints(robot, robot, margin, rod_link, link, physicsClientId=cid):
                found.append(f"rod-link{link}")
    return found


@dataclass(frozen=True)
class Candidate:
    """A strike candidate as the explore loop passes it (``point``, ``normal``), plus its shape index."""

    point: np.ndarray
    normal: np.ndarray
    shape: int = -1


def _quaternion(rotation: np.ndarray) -> list[float]:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(rotation).as_quat().tolist()


def reachable(collides, kinematics, candidate, cfg, rng: np.random.Generator, attempts: int = 60) -> bool:
    """An independent judge of whether a strike at ``candidate`` is possible at all: some roll and
    IK start gives a stand-off configuration that pybullet finds at least ``cfg.padding_m`` clear of
    the real scene (and of itself), with the tool axis within ``cfg.max_normal_angle_deg`` of down.
    ``collides(q, margin)`` is pybullet's verdict for the scene at hand.

    Brute force (random rolls, random starts, pybullet's geometry instead of the octree), so it
    knows nothing of the planner's map, seeds or roll grid.
    """
    from caver_cli.motion import poses

    if poses.tool_angle_from_down_deg(candidate.normal) > cfg.max_normal_angle_deg:
        return False
    for _ in range(attempts):
        pose = poses.impact_pose(candidate.point, candidate.normal, cfg.standoff_m, rng.uniform(-np.pi, np.pi))
        q = kinematics.solve(pose, rng.uniform(kinematics.lower, kinematics.upper), free_roll=False,
                             tolerance_m=cfg.ik_tolerance_m, tolerance_rad=cfg.ik_tolerance_rad,
                             max_iterations=300)
        if q is not None and not collides(q, cfg.padding_m):
            return True
    return False
