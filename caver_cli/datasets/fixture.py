"""A small data set in the exact ObjectFolder 2.0 layout, built from CAVER's own physical models.

``write_objectfolder_fixture(root)`` writes::

    root/objects.csv                 index,name,size,Material,source_url (no header, as ObjectFolder's)
    root/<index>/model.obj           the object's mesh (metres, z up), vertex normals, texture coordinates
    root/<index>/model.mtl, texture.png   its appearance (a procedural texture of its material)
    root/<index>/ObjectFile.pth      {"AudioNet": {normalizer, frequencies, dampings, model_state_dict}}

Each object is a primitive of the simulator's acoustics (a cup is a cylindrical shell, a bowl a
hemispherical shell, a plate a free circular plate, a bar a free bar) made of a material of
``configs/materials.yaml``. Its modes (damped frequencies in Hz, decay rates in 1/s) are the ones the
simulator keeps for that part (``caver_cli.sim.acoustics.ModalAcoustics``), and the gain of mode g
for a unit force along axis a at vertex x is what the simulator drives for that hit: the mode's
shape and coupling there, its radiation, and the impact tool's force spectrum at its frequency
(``Re(w_g omega_g / lambda_g) |G_g(T)|`` with the weights w and pulse integral G of ``excite``).
So the sounds depend on material, shape and hit position as the simulator's do.

The three AudioNet MLPs keep the documented shapes (8 layers of 256, the skip into layer 5, 63
inputs, G outputs) and are built so that what they compute is known. Units 0..62 of every hidden
layer carry ``embed(x) + 2`` (positive, so the ReLUs pass it unchanged; layer 0 reads the embedding,
layer 5 reads it again from the skip input, which comes first, the others copy it on). The last
layer's other 193 units are seeded random ReLU features of those, and the read-out (``output_linear``)
is a ridge fit of each axis's normalised gains on the 256 last-layer values of ``FIT_VERTICES``
vertices. The other units of layers 0..6 hold seeded random weights that never reach the output, so an
implementation that mis-orders the skip, transposes a layer or applies a stray activation gets a
different sound. The fit's R^2 per axis is reported; the network's output, not the physical gains,
is what defines the fixture's sounds.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from caver_cli.datasets.mesh import Mesh, write_obj
from caver_cli.errors import OutputError

EMBED_OFFSET = 2.0
"""Added to the embedding in the pass-through units (embed values lie in [-1, 1])."""
RIDGE = 1e-4
"""Ridge penalty of the read-out fit, relative to the mean squared feature (keeps it well posed)."""
RING_SEGMENTS = 48
"""Angular resolution of revolved meshes (a 4 cm cup gets ~5 mm between vertices)."""
GRID_STEP_M = 0.005
"""Vertex spacing along walls and faces."""
FIT_VERTICES = 1200
"""Vertices (a seeded random subset) whose physical gains the read-outs are fitted to."""
HIDDEN = 256
DEPTH = 8
SKIP_AFTER = 4


@dataclass(frozen=True)
class FixtureObject:
    """One fixture object: an ObjectFolder material name, the library material that gives its physics,
    a shape (``cup`` (outer radius, height, wall), ``bowl`` (outer radius, wall), ``plate`` (radius,
    thickness), ``bar`` (length, width, thickness)) and an appearance."""

    name: str
    objectfolder_material: str
    material: str
    shape: str
    dims: tuple[float, ...]
    texture: str
    color: tuple[float, float, float]


FIXTURE_OBJECTS = (
    FixtureObject("ceramic_mug", "Ceramic", "ceramic", "cup", (0.042, 0.095, 0.004), "glazed", (0.92, 0.92, 0.9)),
    FixtureObject("glass_tumbler", "Glass", "glass", "cup", (0.036, 0.11, 0.003), "glass", (0.7, 0.85, 0.9)),
    FixtureObject("plastic_cup", "Plastic", "plastic", "cup", (0.045, 0.1, 0.002), "glossy", (0.85, 0.2, 0.15)),
    FixtureObject("steel_bowl", "Steel", "steel", "bowl", (0.085, 0.0012), "brushed-metal", (0.75, 0.76, 0.78)),
    FixtureObject("polycarbonate_bowl", "Polycarbonate", "plastic", "bowl", (0.07, 0.003), "glossy",
                  (0.2, 0.35, 0.8)),
    FixtureObject("ceramic_plate", "Ceramic", "ceramic", "plate", (0.12, 0.008), "glazed", (0.95, 0.93, 0.88)),
    FixtureObject("wood_bar", "Wood", "wood", "bar", (0.26, 0.045, 0.02), "wood", (0.7, 0.5, 0.3)),
    FixtureObject("iron_bar", "Iron", "iron", "bar", (0.2, 0.03, 0.025), "brushed-metal", (0.35, 0.35, 0.37)),
    FixtureObject("steel_mug", "Steel", "steel", "cup", (0.04, 0.09, 0.0015), "brushed-metal", (0.8, 0.8, 0.82)),
    FixtureObject("wood_bowl", "Wood", "wood", "bowl", (0.08, 0.006), "wood", (0.6, 0.42, 0.25)),
    FixtureObject("glass_bowl", "Glass", "glass", "bowl", (0.075, 0.004), "glass", (0.75, 0.9, 0.95)),
    FixtureObject("steel_plate", "Steel", "steel", "plate", (0.11, 0.0015), "brushed-metal", (0.7, 0.7, 0.72)),
    FixtureObject("plastic_plate", "Plastic", "plastic", "plate", (0.11, 0.003), "glossy", (0.2, 0.7, 0.3)),
    FixtureObject("ceramic_tile", "Ceramic", "ceramic", "bar", (0.15, 0.075, 0.008), "glazed", (0.9, 0.85, 0.75)),
)
"""Fourteen household-like objects: four shapes in the seven ObjectFolder materials (Polycarbonate is the
library's plastic), so that shape and material vary independently enough for a fit to transfer."""


@dataclass(frozen=True)
class FixtureReport:
    """What was written: the root, and per object its vertex and mode counts and the read-outs' R^2
    (on the ``FIT_VERTICES`` vertices they were fitted to)."""

    root: Path
    objects: list[dict]


FIXTURE_MARKER = ".caver-fixture"
"""A file the fixture leaves in its folder, so that writing it again there may replace it."""


def check_fixture_folder(root: Path) -> None:
    """Raise unless ``root`` may receive the fixture: never over files of anyone else's, such as a real
    ObjectFolder download (same file names)."""
    from caver_cli.output_paths import check_output_folder

    check_output_folder(root, "fixture")
    if root.is_dir() and any(root.iterdir()) and not (root / FIXTURE_MARKER).is_file():
        raise OutputError(f"{root} is a folder with files in it, not an earlier fixture",
                          "Pass a new or empty folder")


def write_objectfolder_fixture(root: str | Path, objects: tuple[FixtureObject, ...] = FIXTURE_OBJECTS,
                               *, seed: int = 0) -> FixtureReport:
    """Write the fixture data set under ``root``: a new or empty folder, or an earlier fixture (replaced)."""
    from threadpoolctl import threadpool_limits

    from caver_cli.sim.materials import load_materials

    root = Path(root)
    check_fixture_folder(root)
    root.mkdir(parents=True, exist_ok=True)
    library = load_materials()
    rows, report = [], []
    for index, obj in enumerate(objects, 1):
        folder = root / str(index)
        folder.mkdir(exist_ok=True)
        mesh = object_mesh(obj)
        write_appearance(folder, mesh, obj, seed + index)
        acoustics = object_acoustics(obj, library)
        rng = np.random.default_rng([seed, index])
        subset = np.sort(rng.permutation(len(mesh))[:FIT_VERTICES])
        modes = acoustics.modes
        # small dense products: one BLAS thread is several times faster than a hand-off on a busy machine
        with threadpool_limits(limits=1, user_api="blas"):
            fit = _write_checkpoint(folder / "ObjectFile.pth", mesh.vertices, subset,
                                    vertex_gains(acoustics, mesh.vertices[subset]), modes.frequency_hz,
                                    modes.decay_rate, rng)
        size = float(mesh.extent.max())
        rows.append([index, obj.name, f"{size:.4f}", obj.objectfolder_material, "None"])
        report.append({"index": index, "name": obj.name, "material": obj.objectfolder_material,
                       "vertices": len(mesh), "modes": int(len(modes.frequency_hz)),
                       "fit_r2": [round(r, 4) for r in fit]})
    (root / FIXTURE_MARKER).write_text("written by caver datasets make-objectfolder-fixture\n", encoding="utf-8")
    with (root / "objects.csv").open("w", newline="", encoding="utf-8") as handle:
        csv.writer(handle).writerows(rows)
    return FixtureReport(root=root, objects=report)


# ---------------------------------------------------------------------- sound
def object_acoustics(obj: FixtureObject, library):  # noqa: ANN001, ANN202 - sim types, imported lazily
    """The simulator's modal model of the object's primitive."""
    from caver_cli.sim import modal
    from caver_cli.sim.acoustics import ModalAcoustics

    material = library.get_material(obj.material, where=f"fixture object '{obj.name}'")
    if obj.shape == "cup":
        primitive, model = modal.CylindricalShell(obj.dims[:2], material, thickness=obj.dims[2]), "shell"
    elif obj.shape == "bowl":
        primitive, model = modal.SphericalShell(obj.dims[:1], material, thickness=obj.dims[1]), "shell"
    elif obj.shape == "plate":
        primitive, model = modal.CircularPlate(obj.dims, material), "plate"
    else:
        primitive, model = modal.FreeBar("box", obj.dims, material), "bar"
    return ModalAcoustics(primitive, material, model=model, label=obj.name)


def vertex_gains(acoustics, vertices: np.ndarray) -> np.ndarray:  # noqa: ANN001 - ModalAcoustics
    """(3, V, G) gain of every kept mode for a unit force along x, y and z at each vertex (part frame)."""
    from caver_cli.sim.excitation import Excitation
    from caver_cli.sim.synthesis import pulse_integral

    tool = Excitation.impact_tool()
    out = np.empty((3, len(vertices), len(acoustics.modes.frequency_hz)))
    spectrum = None
    for axis in range(3):
        direction = np.eye(3)[axis]
        for v, x in enumerate(vertices):
            lam, weights, contact = acoustics.excite(x, direction, excitation=tool, speed=tool.speed_m_s)
            g = out.shape[2]
            if spectrum is None:
                spectrum = np.abs(pulse_integral(lam[:g], contact, contact.duration_s))
            out[axis, v] = np.real(weights[:g] * lam[:g].imag / lam[:g]) * spectrum
    return out


def embed(xyz: np.ndarray) -> np.ndarray:
    """ObjectFolder's positional embedding of (N, 3) normalised points: [x, sin(2^k x), cos(2^k x)], k < 10."""
    xyz = np.asarray(xyz, np.float64)
    blocks = [xyz]
    for k in range(10):
        blocks += [np.sin(xyz * 2.0 ** k), np.cos(xyz * 2.0 ** k)]
    return np.concatenate(blocks, axis=1)


def _write_checkpoint(path: Path, vertices: np.ndarray, subset: np.ndarray, gains: np.ndarray,
                      frequencies: np.ndarray, dampings: np.ndarray, rng: np.random.Generator) -> list[float]:
    """Build the three MLPs, fit their read-outs to the ``gains`` (3, len(subset), G) of the vertex
    ``subset``, save ObjectFile.pth; returns the fit's R^2 per axis."""
    import torch

    xyz_min, xyz_max = vertices.min(axis=0), vertices.max(axis=0)  # the normaliser spans the whole mesh
    features = embed((vertices[subset] - xyz_min) / (xyz_max - xyz_min))
    normalizer: dict[str, object] = {"xyz_min": torch.tensor(xyz_min, dtype=torch.float32),
                                     "xyz_max": torch.tensor(xyz_max, dtype=torch.float32)}
    state: dict[str, torch.Tensor] = {}
    scores = []
    for axis, name in enumerate("xyz"):
        g = gains[axis]
        lo, hi = float(g.min()), float(g.max())
        if hi <= lo:
            hi = lo + 1.0
        layers = _hidden_layers(features.shape[1], rng)
        hidden = _last_hidden(layers, features)
        design = np.concatenate([hidden, np.ones((len(hidden), 1))], axis=1)
        penalty = RIDGE * float(np.mean(design ** 2)) * len(design) * np.eye(design.shape[1])
        target = (g - lo) / (hi - lo)
        coef = np.linalg.solve(design.T @ design + penalty, design.T @ target)  # (257, G)
        residual = target - design @ coef
        scores.append(1.0 - float(np.sum(residual ** 2)) / max(float(np.sum((target - target.mean(0)) ** 2)), 1e-30))
        layers["output_linear.weight"], layers["output_linear.bias"] = coef[:-1].T, coef[-1]
        normalizer[f"f{axis + 1}_min"], normalizer[f"f{axis + 1}_max"] = lo, hi
        for key, value in layers.items():
            state[f"model_{name}.{key}"] = torch.from_numpy(np.ascontiguousarray(value, dtype=np.float32))
    checkpoint = {"AudioNet": {"normalizer": normalizer,
                               "frequencies": torch.tensor(frequencies, dtype=torch.float32),
                               "dampings": torch.tensor(dampings, dtype=torch.float32),
                               "model_state_dict": state}}
    torch.save(checkpoint, path)
    return scores


def _hidden_layers(n_in: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """The hidden layers of one MLP (see the module docstring): pass-through units 0..n_in-1, random
    features of the embedding in the last layer's other units, ignored random units elsewhere."""
    state = {}
    for layer in range(DEPTH):
        fan_in = n_in if layer == 0 else HIDDEN + (n_in if layer == SKIP_AFTER + 1 else 0)
        weight = rng.normal(0.0, 1.0 / math.sqrt(fan_in), (HIDDEN, fan_in))
        bias = rng.normal(0.0, 0.1, HIDDEN)
        # units 0..n_in-1 read the embedding (layer 0, and layer 5 from the skip input, which comes
        # first) or carry it on unchanged (every other layer)
        weight[:n_in] = 0.0
        weight[:n_in, :n_in] = np.eye(n_in)
        bias[:n_in] = EMBED_OFFSET if layer in (0, SKIP_AFTER + 1) else 0.0
        if layer == DEPTH - 1:  # the read-out's random ReLU features of the embedding
            weight[n_in:] = 0.0
            weight[n_in:, :n_in] = rng.normal(0.0, 3.0 / math.sqrt(n_in), (HIDDEN - n_in, n_in))
            bias[n_in:] = -EMBED_OFFSET * weight[n_in:, :n_in].sum(axis=1) + rng.normal(0.0, 0.3, HIDDEN - n_in)
        state[f"pts_linears.{layer}.weight"], state[f"pts_linears.{layer}.bias"] = weight, bias
    state["views_linears.0.weight"] = rng.normal(0.0, 1.0 / math.sqrt(HIDDEN), (HIDDEN // 2, HIDDEN))
    state["views_linears.0.bias"] = np.zeros(HIDDEN // 2)
    return state


def _last_hidden(layers: dict[str, np.ndarray], features: np.ndarray) -> np.ndarray:
    """The last hidden layer's activations (N, 256) for embedded inputs: its pass-through units hold
    ``features + EMBED_OFFSET`` (carried unchanged from layer 5) and the others read only those."""
    n_in = features.shape[1]
    carried = features + EMBED_OFFSET
    weight, bias = layers[f"pts_linears.{DEPTH - 1}.weight"], layers[f"pts_linears.{DEPTH - 1}.bias"]
    return np.maximum(carried @ weight[:, :n_in].T + bias, 0.0)


# ---------------------------------------------------------------------- geometry
def object_mesh(obj: FixtureObject) -> Mesh:
    """The object's surface in its primitive's frame (centred; a cup's, bowl's, plate's axis is z)."""
    if obj.shape == "cup":
        radius, height, wall = obj.dims
        inner, top, bottom = radius - wall, height / 2, -height / 2
        pieces = [_line((0.0, bottom), (radius, bottom), (0, -1)), _line((radius, bottom), (radius, top), (1, 0)),
                  _line((radius, top), (inner, top), (0, 1)), _line((inner, top), (inner, bottom + wall), (-1, 0)),
                  _line((inner, bottom + wall), (0.0, bottom + wall), (0, 1))]
        return _revolve(pieces)
    if obj.shape == "bowl":
        radius, wall = obj.dims
        inner = radius - wall
        outer_arc = _arc(radius, 0.0, math.pi / 2, outward=True)
        inner_arc = _arc(inner, math.pi / 2, 0.0, outward=False)
        return _revolve([outer_arc, _line((radius, 0.0), (inner, 0.0), (0, 1)), inner_arc])
    if obj.shape == "plate":
        radius, thickness = obj.dims
        top, bottom = thickness / 2, -thickness / 2
        return _revolve([_line((0.0, top), (radius, top), (0, 1)), _line((radius, top), (radius, bottom), (1, 0)),
                         _line((radius, bottom), (0.0, bottom), (0, -1))])
    return _box(obj.dims)


def _line(start: tuple[float, float], end: tuple[float, float], normal: tuple[float, float]) -> np.ndarray:
    """A straight profile piece: (K, 4) rows (r, z, n_r, n_z), about GRID_STEP_M apart."""
    count = max(2, math.ceil(math.dist(start, end) / GRID_STEP_M) + 1)
    t = np.linspace(0.0, 1.0, count)[:, None]
    points = (1 - t) * np.asarray(start) + t * np.asarray(end)
    return np.concatenate([points, np.broadcast_to(np.asarray(normal, float), points.shape)], axis=1)


def _arc(radius: float, start: float, stop: float, *, outward: bool) -> np.ndarray:
    """A piece of the lower half of a sphere: polar angle theta from the bottom pole (0) to the equator."""
    count = max(3, math.ceil(radius * abs(stop - start) / GRID_STEP_M) + 1)
    theta = np.linspace(start, stop, count)
    r, z = radius * np.sin(theta), -radius * np.cos(theta)
    sign = 1.0 if outward else -1.0
    return np.stack([r, z, sign * np.sin(theta), -sign * np.cos(theta)], axis=1)


def _revolve(pieces: list[np.ndarray]) -> Mesh:
    """Revolve profile pieces about z (each piece its own rings, so creases keep sharp normals).

    Triangles wind counter-clockwise seen from the side the normals point to (pybullet culls back faces).
    """
    angles = np.linspace(0.0, 2 * math.pi, RING_SEGMENTS + 1)
    cos, sin = np.cos(angles), np.sin(angles)
    length = sum(float(np.sum(np.hypot(*np.diff(p[:, :2], axis=0).T))) for p in pieces)
    vertices, normals, uv, faces = [], [], [], []
    start, travelled = 0, 0.0
    for piece in pieces:
        r, z, nr, nz = piece.T
        arc = travelled + np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(r), np.diff(z)))])
        travelled = float(arc[-1])
        rings = (len(r), len(cos))
        vertices.append(np.stack([r[:, None] * cos, r[:, None] * sin, np.broadcast_to(z[:, None], rings)],
                                 axis=-1).reshape(-1, 3))
        normals.append(np.stack([nr[:, None] * cos, nr[:, None] * sin, np.broadcast_to(nz[:, None], rings)],
                                axis=-1).reshape(-1, 3))
        uv.append(np.stack(np.broadcast_arrays(angles[None, :] / (2 * math.pi), arc[:, None] / length), axis=-1)
                  .reshape(-1, 2))
        ring = len(angles)
        k, s = np.meshgrid(np.arange(len(r) - 1), np.arange(RING_SEGMENTS), indexing="ij")
        a = (start + k * ring + s).ravel()
        b, c, d = a + 1, a + ring, a + ring + 1
        # the profile's tangent (dr, dz) and the normal (n_r, n_z) fix the winding per piece
        tangent = piece[-1, :2] - piece[0, :2]
        ccw = tangent[1] * piece[0, 2] - tangent[0] * piece[0, 3] > 0  # (a, b, d) faces along (dz, -dr)
        tri = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)]) if ccw else \
            np.concatenate([np.stack([a, d, b], 1), np.stack([a, c, d], 1)])
        faces.append(tri)
        start += len(r) * ring
    return _clean(Mesh(vertices=np.concatenate(vertices), normals=_unit(np.concatenate(normals)),
                       faces=np.concatenate(faces), uv=np.clip(np.concatenate(uv), 0.0, 1.0)))


def _box(size: tuple[float, float, float]) -> Mesh:
    """A box centred at the origin, each face its own vertex grid (sharp edges), planar texture coordinates."""
    half = np.asarray(size, float) / 2
    vertices, normals, uv, faces = [], [], [], []
    start = 0
    for axis in range(3):
        for sign in (1.0, -1.0):
            u_axis, v_axis = (axis + 1) % 3, (axis + 2) % 3  # u x v = +axis
            if sign < 0:
                u_axis, v_axis = v_axis, u_axis  # keep the winding counter-clockwise seen from outside
            nu = max(2, math.ceil(size[u_axis] / GRID_STEP_M) + 1)
            nv = max(2, math.ceil(size[v_axis] / GRID_STEP_M) + 1)
            gu, gv = np.meshgrid(np.linspace(-1, 1, nu), np.linspace(-1, 1, nv), indexing="ij")
            points = np.zeros((nu, nv, 3))
            points[..., axis] = sign * half[axis]
            points[..., u_axis] = gu * half[u_axis]
            points[..., v_axis] = gv * half[v_axis]
            vertices.append(points.reshape(-1, 3))
            normal = np.zeros(3)
            normal[axis] = sign
            normals.append(np.broadcast_to(normal, (nu * nv, 3)))
            uv.append(np.stack([(gu.ravel() + 1) / 2, (gv.ravel() + 1) / 2], axis=1))
            i, j = np.meshgrid(np.arange(nu - 1), np.arange(nv - 1), indexing="ij")
            a = (start + i * nv + j).ravel()
            b, c, d = a + nv, a + 1, a + nv + 1
            faces.append(np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)]))
            start += nu * nv
    return Mesh(vertices=np.concatenate(vertices), normals=np.concatenate(normals), faces=np.concatenate(faces),
                uv=np.concatenate(uv))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)


def _clean(mesh: Mesh) -> Mesh:
    """Drop triangles of zero area (the rings that collapse onto the axis) and the vertices no triangle uses."""
    a, b, c = (mesh.vertices[mesh.faces[:, k]] for k in range(3))
    faces = mesh.faces[np.linalg.norm(np.cross(b - a, c - a), axis=1) > 1e-14]
    used = np.unique(faces)
    renumber = np.full(len(mesh.vertices), -1, np.int64)
    renumber[used] = np.arange(len(used))
    return Mesh(vertices=mesh.vertices[used], normals=mesh.normals[used], faces=renumber[faces],
                uv=None if mesh.uv is None else mesh.uv[used])


def write_appearance(folder: Path, mesh: Mesh, obj: FixtureObject, seed: int) -> None:
    """model.obj with its material library and procedural texture of the object's material."""
    from PIL import Image

    from caver_cli.sim.textures import texture_image

    Image.fromarray(texture_image(obj.texture, obj.color, seed)).save(folder / "texture.png")
    (folder / "model.mtl").write_text("newmtl surface\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nmap_Kd texture.png\n",
                                      encoding="utf-8")
    write_obj(folder / "model.obj", mesh, mtllib="model.mtl", material="surface")
