"""The pybullet world: a table, the Franka Panda with the impact tool, the fixed RGB-D camera, and
household objects built from primitive parts (one pybullet link per part).

Everything is kinematic: the arm is placed with ``resetJointState`` along planned paths and the strike
is a ray cast along the tool axis, so the world is exactly reproducible and fast. Ground truth (which
part of which object, of which material, is where) lives here and leaves only through
``caver_cli.sim.oracle`` for evaluation, or as sound through the acoustics.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import zlib
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from caver_cli.robots import panda
from caver_cli.scenes import Appearance, Environment, ObjectSpec, PartSpec, Placement

if TYPE_CHECKING:
    from caver_cli.config import CameraConfig, CaverConfig
    from caver_cli.sim.acoustics import PartAcoustics

TABLE_TOP = 0.625
TABLE_CENTRE = (0.5, 0.0)
TABLE_SIZE = (1.5, 1.0)
ROBOT_BASE = (0.0, 0.0, TABLE_TOP)

#: the table top as an acoustic part (a thick wooden slab)
TABLE_PART = PartSpec(name="top", shape="box", size=(TABLE_SIZE[0], TABLE_SIZE[1], 0.05), material="wood",
                      appearance=Appearance(texture="wood", color=(0.75, 0.6, 0.45)),
                      acoustic={"model": "plate", "thickness": 0.03})
TABLE_OBJECT = "table"
RAY_START_BEYOND_TIP_M = 0.002


def robot_base_pose() -> np.ndarray:
    pose = np.eye(4)
    pose[:3, 3] = ROBOT_BASE
    return pose


@dataclass(frozen=True)
class PlacedPart:
    """A part of an object standing in the current scene, and where it is in pybullet."""

    object: str
    part: PartSpec
    body: int
    link: int
    acoustics: PartAcoustics


@dataclass(frozen=True)
class Hit:
    """Where the tool's ray met a surface: world position and normal, and the part (None: nothing known)."""

    position: np.ndarray
    normal: np.ndarray
    part: PlacedPart | None
    body: int
    link: int


def quaternion_from_matrix(r: np.ndarray) -> np.ndarray:
    """(x, y, z, w) of a rotation matrix (pybullet's convention)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(r).as_quat()


def matrix_from_quaternion(q: Any) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(np.asarray(q, float)).as_matrix()


def pose_matrix(position: Any, quaternion: Any) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = matrix_from_quaternion(quaternion)
    pose[:3, 3] = position
    return pose


class Camera:
    """The fixed RGB-D camera: pybullet matrices for rendering, pinhole model for everyone else."""

    def __init__(self, cfg: CameraConfig, client: Any) -> None:
        self.cfg = cfg
        self.width, self.height = cfg.width, cfg.height
        self._view = client.computeViewMatrix(cfg.position, cfg.target, cfg.up)
        self._proj = client.computeProjectionMatrixFOV(cfg.fov_deg, cfg.width / cfg.height, cfg.near_m, cfg.far_m)
        self.intrinsics = self.intrinsics_at(1)
        view = np.asarray(self._view).reshape(4, 4, order="F")  # world -> OpenGL camera
        gl_to_cv = np.diag([1.0, -1.0, -1.0, 1.0])
        self.extrinsics = np.linalg.inv(gl_to_cv @ view)  # camera (OpenCV axes) -> world

    def render(self, client: Any, *, scale: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """rgb (H,W,3) uint8, metric depth (H,W) float32 (0 = no return), raw segmentation (H,W) int32."""
        w, h = self.width * scale, self.height * scale
        _, _, rgba, depth_buffer, seg = client.getCameraImage(
            w, h, self._view, self._proj, renderer=client.ER_TINY_RENDERER,
            flags=client.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX)
        rgb = np.asarray(rgba, np.uint8).reshape(h, w, 4)[..., :3].copy()
        d = np.asarray(depth_buffer, np.float64).reshape(h, w)
        near, far = self.cfg.near_m, self.cfg.far_m
        depth = far * near / (far - (far - near) * d)
        depth[d >= 1.0] = 0.0
        return rgb, depth.astype(np.float32), np.asarray(seg, np.int32).reshape(h, w)

    def intrinsics_at(self, scale: int) -> np.ndarray:
        """Pinhole intrinsics of a render ``scale`` times the configured resolution.

        pybullet's TinyRenderer puts pixel centres half a pixel right of and half a pixel above the
        OpenGL convention (measured: small spheres render at u + 0.5, v - 0.5 of their projection), so
        the principal point is (W/2, H/2 - 1) rather than ((W-1)/2, (H-1)/2). With it, back-projected
        depth of flat surfaces is exact to 0.01 mm.
        """
        w, h = self.width * scale, self.height * scale
        f = (h / 2) / math.tan(math.radians(self.cfg.fov_deg) / 2)
        return np.array([[f, 0.0, w / 2], [0.0, f, h / 2 - 1], [0.0, 0.0, 1.0]])


class SimWorld:
    """One pybullet DIRECT client holding the table, the robot and the current scene's objects."""

    def __init__(self, config: CaverConfig) -> None:
        self.config = config
        self._tmp: tempfile.TemporaryDirectory | None = None
        self.client: Any = None
        self.robot = -1
        self.table = -1
        self.camera: Camera | None = None
        self.parts: dict[tuple[int, int], PlacedPart] = {}
        self.scene_objects: list[str] = []
        self._bodies: list[int] = []
        self._probe = -1
        self.table_part: PlacedPart | None = None

    # ------------------------------------------------------------------ lifecycle
    def connect(self) -> None:
        pybullet = import_pybullet()  # first: bullet_client imports it too, and would print its banner
        import pybullet_data
        from pybullet_utils.bullet_client import BulletClient

        from caver_cli.sim.acoustics import load_materials, part_acoustics
        from caver_cli.sim.textures import TextureCache

        self._tmp = tempfile.TemporaryDirectory(prefix="caver-sim-")
        folder = Path(self._tmp.name)
        with c_stdout_silenced():  # pybullet prints "argv[0]=" on every connection
            self.client = BulletClient(connection_mode=pybullet.DIRECT)
        c = self.client
        c.setAdditionalSearchPath(pybullet_data.getDataPath())
        self.table = c.loadURDF("table/table.urdf", [*TABLE_CENTRE, 0.0], useFixedBase=True)
        urdf = panda.panda_with_tool_urdf(folder)
        self.robot = c.loadURDF(str(urdf), list(ROBOT_BASE), useFixedBase=True)
        for joint, q in zip(panda.FINGER_JOINT_INDICES, panda.GRIP_Q):
            c.resetJointState(self.robot, joint, q)
        self.set_arm(panda.HOME_Q)
        self.camera = Camera(self.config.camera, c)
        self.textures = TextureCache(c, folder)
        self.materials = load_materials()
        self.table_part = PlacedPart(object=TABLE_OBJECT, part=TABLE_PART, body=self.table, link=-1,
                                     acoustics=part_acoustics(TABLE_PART, self.materials, where="the table"))
        probe_shape = c.createCollisionShape(c.GEOM_SPHERE, radius=0.0005)
        self._probe = c.createMultiBody(0, probe_shape, -1, [0, 0, -1])

    def disconnect(self) -> None:
        if self.client is not None:
            self.client.disconnect()
            self.client = None
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    # ------------------------------------------------------------------ scene
    def load_scene(self, env: Environment, index: int) -> None:
        """Replace the objects on the table with scene ``index`` of ``env``."""
        from caver_cli.sim.acoustics import part_acoustics

        for body in self._bodies:
            self.client.removeBody(body)
        self._bodies, self.parts = [], {}
        scene = env.scene(index)
        for placement in scene.objects:
            obj = env.objects[placement.object]
            body = self._build_object(obj, placement, seed=zlib.crc32(f'{env.name}/{obj.name}'.encode()) & 0xFFFF)
            self._bodies.append(body)
            for link, part in enumerate(obj.parts):
                where = f"{env.source}: object '{obj.name}', part '{part.name}'"
                acoustics = part_acoustics(part, self.materials, where=where,
                                           base_dir=Path(env.source).parent if env.source else None)
                self.parts[(body, link)] = PlacedPart(object=obj.name, part=part, body=body, link=link,
                                                      acoustics=acoustics)
        self.scene_objects = [p.object for p in scene.objects]

    def _build_object(self, obj: ObjectSpec, placement: Placement, *, seed: int) -> int:
        c = self.client
        visuals, collisions, positions, orientations = [], [], [], []
        for part in obj.parts:
            kwargs = _shape_kwargs(part)
            visuals.append(c.createVisualShape(kwargs["shape"], rgbaColor=[1, 1, 1, 1], **kwargs["visual"]))
            collisions.append(c.createCollisionShape(kwargs["shape"], **kwargs["collision"]))
            positions.append(list(part.offset))
            orientations.append(c.getQuaternionFromEuler([math.radians(a) for a in part.rotation]))
        n = len(obj.parts)
        body = c.createMultiBody(
            baseMass=0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=-1,
            basePosition=[*placement.position, TABLE_TOP],
            baseOrientation=c.getQuaternionFromEuler([0, 0, math.radians(placement.yaw)]),
            linkMasses=[p.mass_kg for p in obj.parts], linkCollisionShapeIndices=collisions,
            linkVisualShapeIndices=visuals, linkPositions=positions, linkOrientations=orientations,
            linkInertialFramePositions=[[0, 0, 0]] * n, linkInertialFrameOrientations=[[0, 0, 0, 1]] * n,
            linkParentIndices=[0] * n, linkJointTypes=[c.JOINT_FIXED] * n, linkJointAxis=[[0, 0, 1]] * n)
        for link, part in enumerate(obj.parts):
            texture = self.textures.get(part.appearance.texture, part.appearance.color, seed + link)
            c.changeVisualShape(body, link, textureUniqueId=texture, rgbaColor=[1, 1, 1, 1])
        return body

    # ------------------------------------------------------------------ robot
    def set_arm(self, q: np.ndarray) -> None:
        for joint, angle in enumerate(np.asarray(q, float)[:7]):
            self.client.resetJointState(self.robot, joint, float(angle))

    def arm_q(self) -> np.ndarray:
        return np.array([self.client.getJointState(self.robot, j)[0] for j in range(7)])

    def tcp_pose(self) -> np.ndarray:
        """The tool tip's pose in the world (4x4); its +z is the tool axis."""
        state = self.client.getLinkState(self.robot, panda.TOOL_TIP_LINK_INDEX, computeForwardKinematics=True)
        return pose_matrix(state[4], state[5])

    def robot_contacts(self) -> list[str]:
        """What the robot (arm, hand, tool) touches at its current configuration, by name."""
        touching = []
        for body in (self.table, *self._bodies):
            for point in self.client.getClosestPoints(self.robot, body, 0.0):
                link_a = point[3]
                if body == self.table and link_a <= 0:
                    continue  # the base stands on the table
                touching.append(self._name(body, point[4]))
        return sorted(set(touching))

    def layout_problems(self, min_gap_m: float = 0.002) -> list[str]:
        """What is wrong with the current scene's layout: objects that overlap, leave the table, or stand
        where the tool cannot reach."""
        c = self.client
        problems = []
        for i, a in enumerate(self._bodies):
            for j in range(i + 1, len(self._bodies)):
                points = c.getClosestPoints(a, self._bodies[j], min_gap_m)
                if points:
                    problems.append(f"'{self.scene_objects[i]}' and '{self.scene_objects[j]}' overlap or touch "
                                    f"(gap {min(p[8] for p in points) * 1000:.1f} mm)")
            boxes = np.array([c.getAABB(a, link) for link in range(c.getNumJoints(a))])
            lo, hi = boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)
            x0, x1 = TABLE_CENTRE[0] - TABLE_SIZE[0] / 2, TABLE_CENTRE[0] + TABLE_SIZE[0] / 2
            if lo[0] < x0 or hi[0] > x1 or lo[1] < -TABLE_SIZE[1] / 2 or hi[1] > TABLE_SIZE[1] / 2:
                problems.append(f"'{self.scene_objects[i]}' overhangs the table")
            centre = (lo + hi) / 2
            if not (0.25 <= float(np.hypot(centre[0], centre[1])) <= 0.8):
                problems.append(f"'{self.scene_objects[i]}' stands out of the tool's reach "
                                f"({float(np.hypot(centre[0], centre[1])):.2f} m from the robot base)")
        return problems

    def _name(self, body: int, link: int) -> str:
        if body == self.table:
            return TABLE_OBJECT
        placed = self.parts.get((body, link))
        return f"{placed.object}/{placed.part.name}" if placed else f"body{body}"

    # ------------------------------------------------------------------ sensing
    def render(self, *, scale: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[int, tuple[str, str]]]:
        """rgb, metric depth, segmentation ids (-1 background) and their (object, part) labels."""
        rgb, depth, raw = self.camera.render(self.client, scale=scale)
        seg = np.full(raw.shape, -1, np.int32)
        labels: dict[int, tuple[str, str]] = {}
        valid = raw >= 0
        body = np.where(valid, raw & ((1 << 24) - 1), -1)
        link = np.where(valid, (raw >> 24) - 1, -2)
        for i, ((b, k), placed) in enumerate(sorted(self.parts.items())):
            mask = (body == b) & (link == k)
            if mask.any():
                seg[mask] = i
                labels[i] = (placed.object, placed.part.name)
        return rgb, depth, seg, labels

    def cast_tool_ray(self, length: float) -> Hit | None:
        """The first surface along the tool axis within ``length`` of the tip, ignoring the robot."""
        pose = self.tcp_pose()
        axis = pose[:3, 2]
        start = pose[:3, 3] + axis * RAY_START_BEYOND_TIP_M  # from the tip itself the ray meets the rod
        end = pose[:3, 3] + axis * length
        for result in self.client.rayTestBatch([start.tolist()], [end.tolist()]):
            body, link = result[0], result[1]
            if body < 0 or body in (self.robot, self._probe):
                return None
            return self.hit_at(body, link, np.asarray(result[3]), np.asarray(result[4]))
        return None

    def hit_at(self, body: int, link: int, position: np.ndarray, normal: np.ndarray) -> Hit:
        part = self.table_part if body == self.table else self.parts.get((body, link))
        return Hit(position=position, normal=normal / max(np.linalg.norm(normal), 1e-9), part=part,
                   body=body, link=link)

    def part_frame(self, placed: PlacedPart) -> np.ndarray:
        """The part's frame (its shape's centre and axes) in the world, 4x4."""
        if placed.link < 0:
            pos, orn = self.client.getBasePositionAndOrientation(placed.body)
            frame = pose_matrix(pos, orn)
            frame[2, 3] = TABLE_TOP - TABLE_PART.size[2] / 2
            frame[:2, 3] = TABLE_CENTRE
            return frame
        state = self.client.getLinkState(placed.body, placed.link, computeForwardKinematics=True)
        return pose_matrix(state[4], state[5])

    def dry_strike(self, hit: Hit, excitation: Any, rng: np.random.Generator, length_s: float) -> np.ndarray:
        """The dry sound (Pa at 1 m, 44.1 kHz) of ``excitation`` striking the part at ``hit``: the hit
        point and normal in the part's own frame, into its acoustic model."""
        frame = self.part_frame(hit.part)
        local = np.linalg.inv(frame) @ np.append(hit.position, 1.0)
        normal = frame[:3, :3].T @ hit.normal
        return hit.part.acoustics.strike(local[:3], normal, excitation=excitation, rng=rng, duration_s=length_s)

    def distance_to_part(self, point: np.ndarray, obj: str, part: str, radius: float = 0.05) -> float:
        """Distance from a world point to one part's surface (inf beyond ``radius``)."""
        c = self.client
        (body, link), = [k for k, p in self.parts.items() if p.object == obj and p.part.name == part]
        c.resetBasePositionAndOrientation(self._probe, np.asarray(point, float).tolist(), [0, 0, 0, 1])
        hits = c.getClosestPoints(self._probe, body, radius, linkIndexB=link)
        c.resetBasePositionAndOrientation(self._probe, [0, 0, -1], [0, 0, 0, 1])
        return min((max(h[8], 0.0) for h in hits), default=float("inf"))

    def surface_near(self, point: np.ndarray, radius: float = 0.01) -> Hit | None:
        """The surface closest to a world point, within ``radius`` (the oracle's lookup)."""
        c = self.client
        c.resetBasePositionAndOrientation(self._probe, point.tolist(), [0, 0, 0, 1])
        best: tuple[float, Hit] | None = None
        for body in (*self._bodies, self.table):
            for hit in c.getClosestPoints(self._probe, body, radius):
                distance, on_b, normal = hit[8], np.asarray(hit[6]), np.asarray(hit[7])
                if best is None or distance < best[0]:
                    best = (distance, self.hit_at(body, hit[4], on_b, normal))
        c.resetBasePositionAndOrientation(self._probe, [0, 0, -1], [0, 0, 0, 1])
        return None if best is None else best[1]


@contextmanager
def c_stdout_silenced() -> Iterator[None]:
    """Discard what C code writes to file descriptor 1 inside the block."""
    with _fd_silenced(1, sys.stdout):
        yield


def import_pybullet() -> ModuleType:
    """The pybullet module, imported without the "pybullet build time: ..." line its C code writes to
    file descriptor 2 on the first import: that line would come before every one-line error of a command
    that uses the simulator."""
    with _fd_silenced(2, sys.stderr):
        import pybullet
    return pybullet


@contextmanager
def _fd_silenced(fd: int, stream: TextIO) -> Iterator[None]:
    """Point file descriptor ``fd`` at the null device inside the block and restore it afterwards
    (``stream``, Python's writer on that descriptor, is flushed first so none of its text is lost)."""
    stream.flush()
    saved = os.dup(fd)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)


def _shape_kwargs(part: PartSpec) -> dict[str, Any]:
    """pybullet createVisualShape/createCollisionShape arguments for a part's primitive."""
    import pybullet_data

    pb = import_pybullet()
    s = part.size
    if part.shape == "box":
        half = [v / 2 for v in s]
        return {"shape": pb.GEOM_BOX, "visual": {"halfExtents": half}, "collision": {"halfExtents": half}}
    if part.shape == "cylinder":
        return {"shape": pb.GEOM_CYLINDER, "visual": {"radius": s[0], "length": s[1]},
                "collision": {"radius": s[0], "height": s[1]}}
    if part.shape == "sphere":
        return {"shape": pb.GEOM_SPHERE, "visual": {"radius": s[0]}, "collision": {"radius": s[0]}}
    mesh = str(Path(pybullet_data.getDataPath()) / part.mesh) if not Path(part.mesh).is_absolute() else part.mesh
    scale = [s[0]] * 3
    return {"shape": pb.GEOM_MESH, "visual": {"fileName": mesh, "meshScale": scale},
            "collision": {"fileName": mesh, "meshScale": scale}}
