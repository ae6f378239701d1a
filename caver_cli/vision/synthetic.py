"""Procedural RGB-D tabletop scenes with exact ground truth, rendered by ray casting in numpy.

Perception is tested and benchmarked against these scenes: they give an :class:`Observation` shaped
exactly like a robot adapter's (uint8 RGB, metric depth, OpenCV intrinsics/extrinsics, a segmentation
image with ``(object, part)`` labels) together with the true surface point and normal of every pixel
and each part's signed distance function. No simulator is involved, so a change to the point cloud,
candidate or feature code can be checked in milliseconds against geometry that is known exactly.

Primitives are axis-aligned boxes, upright cylinders and spheres standing on a finite table plane,
shaded with one directional light and a procedural texture. The table is labelled ``("table", "top")``
but is not among the observation's objects, as in the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from caver_cli.robots.base import Observation

TABLE = ("table", "top")
_LIGHT = np.array([0.3, -0.4, 1.0]) / np.linalg.norm([0.3, -0.4, 1.0])


@dataclass(frozen=True)
class Shape:
    """One part of an object: ``box`` size = full extents (x, y, z); ``cylinder`` = (radius, height),
    axis along world z; ``sphere`` = (radius,). ``center`` is the primitive's centre (world, metres)."""

    object: str
    part: str
    kind: Literal["box", "cylinder", "sphere"]
    center: tuple[float, float, float]
    size: tuple[float, ...]
    color: tuple[float, float, float]
    texture: Literal["plain", "stripes", "checker", "noise"] = "plain"

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Unsigned distance (m) from each of (N, 3) points to this primitive's surface."""
        p = np.asarray(points, np.float64) - np.asarray(self.center)
        if self.kind == "sphere":
            return np.abs(np.linalg.norm(p, axis=1) - self.size[0])
        if self.kind == "box":
            q = np.abs(p) - np.asarray(self.size) / 2
        else:
            radius, height = self.size
            q = np.stack([np.linalg.norm(p[:, :2], axis=1) - radius, np.abs(p[:, 2]) - height / 2], axis=1)
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        inside = np.minimum(q.max(axis=1), 0.0)
        return np.abs(outside + inside)


@dataclass(frozen=True)
class SyntheticScene:
    """A rendered observation and its ground truth: per-pixel surface ``points`` and ``normals``
    (H, W, 3; NaN where the ray hits nothing) and the shapes that were rendered."""

    observation: Observation
    points: np.ndarray
    normals: np.ndarray
    shapes: tuple[Shape, ...]
    table_height: float


def intrinsics(width: int, height: int, fov_deg: float) -> np.ndarray:
    """Pinhole matrix for a vertical field of view, square pixels, principal point at the centre."""
    f = (height / 2) / np.tan(np.radians(fov_deg) / 2)
    return np.array([[f, 0.0, (width - 1) / 2], [0.0, f, (height - 1) / 2], [0.0, 0.0, 1.0]])


def look_at(position: tuple[float, float, float], target: tuple[float, float, float],
            up: tuple[float, float, float] = (0.0, 0.0, 1.0)) -> np.ndarray:
    """Camera-to-world 4x4 with OpenCV axes (x right, y down, z towards ``target``)."""
    eye = np.asarray(position, np.float64)
    z = np.asarray(target, np.float64) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, np.float64))
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("look_at: the view direction is parallel to 'up'; choose another up vector")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, y, z], axis=1)
    pose[:3, 3] = eye
    return pose


def render(shapes: list[Shape] | tuple[Shape, ...], *, width: int = 320, height: int = 240,
           fov_deg: float = 60.0, position: tuple[float, float, float] = (1.15, 0.0, 1.45),
           target: tuple[float, float, float] = (0.45, 0.0, 0.625), table_height: float = 0.625,
           table_extent: tuple[float, float, float, float] = (-0.3, 1.2, -0.5, 0.5),
           depth_noise_m: float = 0.0, seed: int = 0) -> SyntheticScene:
    """Ray-cast ``shapes`` on a table (``table_extent`` = x0, x1, y0, y1) seen from ``position``.

    Depth is the camera-frame z of the first hit plus Gaussian noise of ``depth_noise_m``; pixels
    whose ray hits nothing have depth 0 (no return), as a real sensor reports.
    """
    rng = np.random.default_rng(seed)
    k = intrinsics(width, height, fov_deg)
    pose = look_at(position, target)
    v, u = np.mgrid[0:height, 0:width]
    cam = np.stack([(u - k[0, 2]) / k[0, 0], (v - k[1, 2]) / k[1, 1], np.ones_like(u, float)], -1).reshape(-1, 3)
    dirs = cam @ pose[:3, :3].T
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    origin = pose[:3, 3]

    n_rays = dirs.shape[0]
    best_t = np.full(n_rays, np.inf)
    best_n = np.full((n_rays, 3), np.nan)
    best_id = np.full(n_rays, -1, np.int32)
    hits = [_hit_table(origin, dirs, table_height, table_extent)]
    hits += [_hit(shape, origin, dirs) for shape in shapes]
    for index, (t, normal) in enumerate(hits):
        closer = t < best_t
        best_t[closer], best_n[closer], best_id[closer] = t[closer], normal[closer], index

    hit = np.isfinite(best_t)
    points = np.where(hit[:, None], origin + best_t[:, None] * dirs, np.nan)
    labels = {0: TABLE, **{i + 1: (s.object, s.part) for i, s in enumerate(shapes)}}
    looks = [((0.62, 0.45, 0.28), "stripes")] + [(s.color, s.texture) for s in shapes]
    rgb = np.zeros((n_rays, 3))
    for index, (color, texture) in enumerate(looks):
        sel = best_id == index
        shade = 0.35 + 0.65 * np.clip(best_n[sel] @ _LIGHT, 0.0, 1.0)
        rgb[sel] = np.asarray(color) * (_texture(texture, points[sel], index) * shade)[:, None]
    depth = np.where(hit, (np.nan_to_num(points) - origin) @ pose[:3, 2], 0.0)
    if depth_noise_m > 0:
        depth = np.where(hit, depth + rng.normal(0.0, depth_noise_m, n_rays), 0.0)
    observation = Observation(
        rgb=np.clip(rgb * 255 + 0.5, 0, 255).astype(np.uint8).reshape(height, width, 3),
        depth=depth.astype(np.float32).reshape(height, width), intrinsics=k, extrinsics=pose,
        timestamp=0.0, objects=tuple(dict.fromkeys(s.object for s in shapes)),
        segmentation=best_id.reshape(height, width), segment_labels=labels)
    return SyntheticScene(observation=observation, points=points.reshape(height, width, 3),
                          normals=best_n.reshape(height, width, 3), shapes=tuple(shapes),
                          table_height=table_height)


def demo_shapes(n_objects: int = 6, *, table_height: float = 0.625) -> list[Shape]:
    """``n_objects`` (up to 8) everyday-looking objects of two parts each, in two rows on the table."""
    t = table_height
    catalogue = [
        ("mug", [("body", "cylinder", (0, 0, 0.045), (0.04, 0.09), (0.85, 0.85, 0.80), "plain"),
                 ("handle", "box", (0, 0.05, 0.05), (0.015, 0.02, 0.05), (0.20, 0.35, 0.70), "plain")]),
        ("bowl", [("body", "cylinder", (0, 0, 0.025), (0.07, 0.05), (0.75, 0.20, 0.15), "checker"),
                  ("rim", "cylinder", (0, 0, 0.0525), (0.075, 0.005), (0.95, 0.90, 0.60), "plain")]),
        ("bottle", [("body", "cylinder", (0, 0, 0.07), (0.035, 0.14), (0.15, 0.55, 0.25), "stripes"),
                    ("cap", "sphere", (0, 0, 0.155), (0.025,), (0.90, 0.80, 0.10), "plain")]),
        ("box", [("body", "box", (0, 0, 0.04), (0.10, 0.07, 0.08), (0.55, 0.40, 0.25), "noise"),
                 ("lid", "box", (0, 0, 0.0875), (0.105, 0.075, 0.015), (0.30, 0.20, 0.12), "plain")]),
        ("can", [("body", "cylinder", (0, 0, 0.06), (0.033, 0.12), (0.70, 0.72, 0.75), "stripes"),
                 ("top", "cylinder", (0, 0, 0.1225), (0.03, 0.005), (0.40, 0.40, 0.42), "plain")]),
        ("toy", [("base", "box", (0, 0, 0.02), (0.08, 0.08, 0.04), (0.20, 0.30, 0.85), "checker"),
                 ("ball", "sphere", (0, 0, 0.07), (0.03,), (0.90, 0.30, 0.50), "noise")]),
        ("jar", [("body", "cylinder", (0, 0, 0.05), (0.045, 0.10), (0.80, 0.65, 0.40), "noise"),
                 ("lid", "cylinder", (0, 0, 0.11), (0.047, 0.02), (0.25, 0.25, 0.25), "plain")]),
        ("plate", [("body", "cylinder", (0, 0, 0.01), (0.11, 0.02), (0.95, 0.95, 0.95), "plain"),
                   ("pattern", "cylinder", (0, 0, 0.0205), (0.06, 0.001), (0.30, 0.50, 0.80), "checker")]),
    ]
    if not 1 <= n_objects <= len(catalogue):
        raise ValueError(f"n_objects must be 1..{len(catalogue)}, got {n_objects}")
    spots = [(0.35 + 0.22 * (i // 4), -0.33 + 0.22 * (i % 4)) for i in range(len(catalogue))]
    shapes = []
    for (name, parts), (x, y) in zip(catalogue[:n_objects], spots):
        for part, kind, (dx, dy, dz), size, color, texture in parts:
            shapes.append(Shape(name, part, kind, (x + dx, y + dy, t + dz), size, color, texture))
    return shapes


def _hit(shape: Shape, origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance along each ray to ``shape`` (inf for a miss) and the outward normal there."""
    center = np.asarray(shape.center, np.float64)
    o = origin - center
    with np.errstate(divide="ignore", invalid="ignore"):
        if shape.kind == "box":
            return _hit_box(o, dirs, np.asarray(shape.size) / 2)
        if shape.kind == "sphere":
            return _hit_sphere(o, dirs, shape.size[0])
        return _hit_cylinder(o, dirs, shape.size[0], shape.size[1] / 2)


def _hit_box(o: np.ndarray, d: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t1 = (-half - o) / d
    t2 = (half - o) / d
    near = np.minimum(t1, t2)
    t_near = near.max(axis=1)
    t_far = np.maximum(t1, t2).min(axis=1)
    ok = (t_far >= t_near) & (t_near > 0)
    axis = near.argmax(axis=1)
    normal = np.zeros_like(d)
    normal[np.arange(len(d)), axis] = -np.sign(d[np.arange(len(d)), axis])
    return np.where(ok, t_near, np.inf), normal


def _hit_sphere(o: np.ndarray, d: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    b = d @ o
    disc = b * b - (o @ o - radius * radius)
    t = -b - np.sqrt(disc)
    t = np.where((disc >= 0) & (t > 0), t, np.inf)
    normal = (o + np.nan_to_num(t, posinf=0.0)[:, None] * d) / radius
    return t, normal


def _hit_cylinder(o: np.ndarray, d: np.ndarray, radius: float, half_h: float) -> tuple[np.ndarray, np.ndarray]:
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = o[0] * d[:, 0] + o[1] * d[:, 1]
    disc = b * b - a * (o[0] ** 2 + o[1] ** 2 - radius * radius)
    t_side = (-b - np.sqrt(disc)) / a
    z_side = o[2] + t_side * d[:, 2]
    t_side = np.where((disc >= 0) & (t_side > 0) & (np.abs(z_side) <= half_h), t_side, np.inf)
    t_cap = (np.sign(o[2]) * half_h - o[2]) / d[:, 2]
    xy = o[:2] + t_cap[:, None] * d[:, :2]
    t_cap = np.where((t_cap > 0) & (np.einsum("ij,ij->i", xy, xy) <= radius * radius), t_cap, np.inf)
    side = t_side <= t_cap
    t = np.where(side, t_side, t_cap)
    p = o + np.nan_to_num(t, posinf=0.0)[:, None] * d
    normal = np.where(side[:, None], np.stack([p[:, 0], p[:, 1], np.zeros(len(d))], 1) / radius,
                      np.array([0.0, 0.0, np.sign(o[2])]))
    return t, normal


def _hit_table(origin: np.ndarray, d: np.ndarray, height: float,
               extent: tuple[float, float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (height - origin[2]) / d[:, 2]
    p = origin + np.nan_to_num(t, posinf=0.0, neginf=0.0)[:, None] * d
    x0, x1, y0, y1 = extent
    ok = (t > 0) & (p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)
    return np.where(ok, t, np.inf), np.tile([0.0, 0.0, 1.0], (len(d), 1))


def _texture(kind: str, points: np.ndarray, salt: int) -> np.ndarray:
    """Brightness factor in (0, 1] of a procedural pattern on world coordinates (metres)."""
    if kind == "stripes":
        return 0.7 + 0.3 * (np.sin(2 * np.pi * (points[:, 2] + points[:, 0]) / 0.02) > 0)
    if kind == "checker":
        cells = np.floor(points / 0.015).astype(np.int64).sum(axis=1)
        return 0.6 + 0.4 * (cells % 2)
    if kind == "noise":
        cells = np.floor(points / 0.004)
        hashed = np.sin(cells @ np.array([12.9898, 78.233, 37.719]) + 17.0 * salt) * 43758.5453
        return 0.65 + 0.35 * (hashed - np.floor(hashed))
    return np.ones(len(points))
