"""Triangle meshes as Wavefront OBJ files: what ObjectFolder ships as ``model.obj``.

:func:`read_obj` keeps what the distance alignment needs: vertex positions, one unit normal per
vertex (the mean of the ``vn`` normals of the corners that use it; area-weighted face normals when
the file has none), triangles (polygons are fanned) and the ``mtllib`` the file names, so a
renderer can find its textures. :func:`write_obj` writes the same (with per-vertex texture
coordinates and a material library line) for the fixture's meshes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from caver_cli.errors import DatasetError


@dataclass(frozen=True)
class Mesh:
    """Vertices (V, 3) float64, unit vertex normals (V, 3), triangles (F, 3) int64, optional
    per-vertex texture coordinates (V, 2) in [0, 1]."""

    vertices: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.vertices)

    @property
    def extent(self) -> np.ndarray:
        """Bounding-box side lengths (3,)."""
        return self.vertices.max(axis=0) - self.vertices.min(axis=0)


def read_obj(path: str | Path) -> Mesh:
    """The mesh of an OBJ file (``DatasetError`` naming the file and line when it cannot be read)."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"mesh not found: {path}", "Each object folder needs its model.obj")
    positions: list[list[float]] = []
    file_normals: list[list[float]] = []
    corners: list[tuple[int, int]] = []  # (vertex, normal or -1) per triangle corner
    with path.open(encoding="utf-8", errors="replace") as handle:
        for number, line in enumerate(handle, 1):
            fields = line.split()
            if not fields:
                continue
            try:
                if fields[0] == "v":
                    positions.append([float(x) for x in fields[1:4]])
                elif fields[0] == "vn":
                    file_normals.append([float(x) for x in fields[1:4]])
                elif fields[0] == "f":
                    refs = [_corner(f, len(positions), len(file_normals)) for f in fields[1:]]
                    for k in range(1, len(refs) - 1):  # fan a polygon into triangles
                        corners += [refs[0], refs[k], refs[k + 1]]
            except (ValueError, IndexError):
                raise DatasetError(f"{path}:{number}: malformed OBJ line {line.strip()[:60]!r}",
                                   "Re-export the mesh as a triangulated OBJ") from None
    if not positions or not corners:
        raise DatasetError(f"{path}: no vertices or no faces", "Pass a mesh with triangles")
    vertices = np.asarray(positions, np.float64)
    refs = np.asarray(corners, np.int64)
    if refs[:, 0].min() < 0 or refs[:, 0].max() >= len(vertices):
        raise DatasetError(f"{path}: a face refers to a vertex that does not exist")
    faces = refs[:, 0].reshape(-1, 3)
    normals = _vertex_normals(vertices, faces, refs, np.asarray(file_normals, np.float64).reshape(-1, 3))
    return Mesh(vertices=vertices, normals=normals, faces=faces)


def material_library(path: str | Path) -> Path | None:
    """The ``.mtl`` file an OBJ names with ``mtllib`` (None without one or when it is missing)."""
    path = Path(path)
    with path.open(encoding="utf-8", errors="replace") as handle:
        for line in handle:
            if line.startswith("mtllib"):
                mtl = path.parent / line.split(maxsplit=1)[1].strip()
                return mtl if mtl.is_file() else None
    return None


def write_obj(path: str | Path, mesh: Mesh, *, mtllib: str | None = None, material: str | None = None) -> None:
    """Write ``mesh`` as OBJ with ``v``/``vt``/``vn`` sharing one index per vertex."""
    lines = []
    if mtllib:
        lines.append(f"mtllib {mtllib}")
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in mesh.vertices]
    if mesh.uv is not None:
        lines += [f"vt {u:.5f} {v:.5f}" for u, v in mesh.uv]
    lines += [f"vn {x:.5f} {y:.5f} {z:.5f}" for x, y, z in mesh.normals]
    if material:
        lines.append(f"usemtl {material}")
    one = mesh.faces + 1
    if mesh.uv is not None:
        lines += [f"f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}" for a, b, c in one]
    else:
        lines += [f"f {a}//{a} {b}//{b} {c}//{c}" for a, b, c in one]
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def _corner(field: str, n_vertices: int, n_normals: int) -> tuple[int, int]:
    """(vertex index, normal index or -1) of one ``f`` entry such as ``3``, ``3/1``, ``3//2``, ``-1/-1/-1``."""
    parts = field.split("/")
    vertex = _index(parts[0], n_vertices)
    normal = _index(parts[2], n_normals) if len(parts) > 2 and parts[2] else -1
    return vertex, normal


def _index(text: str, count: int) -> int:
    i = int(text)
    return i - 1 if i > 0 else count + i  # OBJ indices are 1-based; negative ones count from the end


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray, refs: np.ndarray,
                    file_normals: np.ndarray) -> np.ndarray:
    """Unit normal per vertex: the mean of its corners' file normals, else area-weighted face normals."""
    acc = np.zeros_like(vertices)
    valid = (refs[:, 1] >= 0) & (refs[:, 1] < len(file_normals))
    if valid.any():
        np.add.at(acc, refs[valid, 0], file_normals[refs[valid, 1]])
    missing = np.linalg.norm(acc, axis=1) < 1e-12
    if missing.any():  # vertices without file normals: area-weighted normals of their faces
        a, b, c = (vertices[faces[:, k]] for k in range(3))
        face_normal = np.cross(b - a, c - a)
        geometric = np.zeros_like(vertices)
        for k in range(3):
            np.add.at(geometric, faces[:, k], face_normal)
        acc[missing] = geometric[missing]
    length = np.linalg.norm(acc, axis=1, keepdims=True)
    return np.divide(acc, length, out=np.zeros_like(acc), where=length > 1e-12)
