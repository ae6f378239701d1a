"""Environments and their scenes (``configs/scenes/<env>.yaml``): which objects stand on the table, when.

An environment (``kitchen``) is a catalogue of objects plus an ordered list of scenes that place
some of them on the table. Each object is made of parts (one pybullet link each) with a shape,
a material, an appearance and an acoustic model. The exploration loop only needs the scene order
and each scene's object names; the simulator also needs the geometry. The format is documented in
``docs/scenes.md``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from caver_cli.config import config_dir, read_yaml
from caver_cli.errors import SceneError
from caver_cli.typed import build

MATERIAL_CLASSES = ("ceramic", "glass", "metal", "plastic", "rubber", "wood")


@dataclass(frozen=True)
class Appearance:
    """How a part looks: a procedural texture and its base colour (RGB in 0..1)."""

    texture: Literal["wood", "brushed-metal", "glazed", "glass", "matte", "glossy", "painted", "fabric"]
    color: tuple[float, float, float]


@dataclass(frozen=True)
class PartSpec:
    """One rigid part of an object: a pybullet link.

    ``size``: box = full extents (x, y, z); cylinder = (radius, height); sphere = (radius,);
    mesh = scale (s,) of the pybullet_data mesh ``mesh``. ``offset``/``rotation`` place the part's
    centre relative to the object origin (the centre of its footprint on the table), rotation as
    roll-pitch-yaw in degrees. ``acoustic`` is the part's acoustic model (see docs/scenes.md); it is
    checked by the simulator's acoustics when the scene loads. ``label`` is what the oracle reports
    beyond the part name (a xylophone bar's pitch, a drum's name).
    """

    name: str
    shape: Literal["box", "cylinder", "sphere", "mesh"]
    size: tuple[float, ...]
    material: str
    appearance: Appearance
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mesh: str | None = None
    acoustic: dict[str, Any] = field(default_factory=dict)
    label: str = ""
    mass_kg: float = 0.2


@dataclass(frozen=True)
class ObjectSpec:
    """An object of the catalogue; ``movable`` objects can be picked (pick-and-place scenes)."""

    name: str
    parts: tuple[PartSpec, ...]
    category: str = ""
    movable: bool = False


@dataclass(frozen=True)
class Placement:
    """Where an object stands in a scene: table-top position (x, y) in metres and yaw in degrees."""

    object: str
    position: tuple[float, float]
    yaw: float = 0.0


@dataclass(frozen=True)
class SceneSpec:
    """One arrangement of objects on the table."""

    name: str
    objects: tuple[Placement, ...]


@dataclass(frozen=True)
class Environment:
    """A named catalogue of objects and the scenes experienced in order."""

    name: str
    description: str
    objects: dict[str, ObjectSpec]
    scenes: tuple[SceneSpec, ...]
    budget_per_scene: int | None = None
    source: str = ""

    def scene(self, index: int) -> SceneSpec:
        return self.scenes[index]

    def scene_objects(self, index: int) -> list[ObjectSpec]:
        return [self.objects[p.object] for p in self.scenes[index].objects]


@dataclass(frozen=True)
class _ObjectFile:
    parts: tuple[PartSpec, ...]
    category: str = ""
    movable: bool = False


@dataclass(frozen=True)
class _EnvironmentFile:
    name: str
    description: str
    objects: dict[str, _ObjectFile]
    scenes: tuple[SceneSpec, ...]
    budget_per_scene: int | None = None


def scenes_dir() -> Path:
    return config_dir() / "scenes"


def environment_names() -> list[str]:
    """Every environment with a file in ``configs/scenes/``."""
    return sorted(p.stem for p in scenes_dir().glob("*.yaml"))


def environment_path(name_or_path: str | Path) -> Path:
    """A scene file path from an environment name (``kitchen``) or an explicit ``.yaml`` path."""
    text = str(name_or_path)
    if text.endswith((".yaml", ".yml")) or "/" in text:
        return Path(text)
    path = scenes_dir() / f"{text}.yaml"
    if not path.is_file():
        raise SceneError(f"unknown scene '{text}'", f"Known scenes: {', '.join(environment_names())}")
    return path


def load_environment(name_or_path: str | Path) -> Environment:
    """Read and check an environment file; errors name the file, the object and the problem."""
    path = environment_path(name_or_path)
    raw = read_yaml(path, error=SceneError)
    env = build(_EnvironmentFile, raw, where="", source=str(path), error=SceneError,
                reference="configs/scenes/kitchen.yaml, a complete scene file")
    objects = {name: ObjectSpec(name=name, parts=o.parts, category=o.category, movable=o.movable)
               for name, o in env.objects.items()}
    result = Environment(name=env.name, description=env.description, objects=objects, scenes=env.scenes,
                         budget_per_scene=env.budget_per_scene, source=str(path))
    check_environment(result)
    return result


ENVIRONMENT_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
"""An environment's name names its default runs and test sets (``runs/<name>-...``): a path-safe word."""


def environment_names_of(scenes: list[str]) -> dict[str, str]:
    """Each ``--scene`` value of a comma-separated list -> its environment's name, refusing two that name
    one environment (their runs and test sets would share the same default paths)."""
    named = {scene: load_environment(scene).name for scene in scenes}
    names = list(named.values())
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise SceneError(f"--scene names the environment '{repeated[0]}' twice",
                         "Give each environment once")
    return named


def check_environment(env: Environment) -> None:
    """Geometry and reference checks that typing alone cannot express."""
    src = env.source
    if not ENVIRONMENT_NAME.fullmatch(env.name):
        raise SceneError(f"{src}: environment name '{env.name}' is not a plain word",
                         "Use letters, digits, '-', '_' and '.' (it names the default run folders)")
    bundled = scenes_dir() / f"{env.name}.yaml"
    if bundled.is_file() and Path(src).resolve() != bundled.resolve():
        raise SceneError(f"{src}: '{env.name}' is the name of the bundled environment {bundled}",
                         "Give your environment its own name: its default runs and test sets are kept by name")
    if not env.scenes:
        raise SceneError(f"{src}: no scenes", "Add at least one scene under 'scenes'")
    scene_names = [scene.name for scene in env.scenes]
    repeated = sorted({n for n in scene_names if scene_names.count(n) > 1})
    if repeated:  # samples, captures and per-scene budgets are kept by scene name
        raise SceneError(f"{src}: scene name '{repeated[0]}' is used twice", "Give every scene its own name")
    for name, obj in env.objects.items():
        if not obj.parts:
            raise SceneError(f"{src}: object '{name}' has no parts")
        seen: set[str] = set()
        for part in obj.parts:
            where = f"{src}: object '{name}', part '{part.name}'"
            if part.name in seen:
                raise SceneError(f"{where}: duplicate part name")
            seen.add(part.name)
            expected = {"box": 3, "cylinder": 2, "sphere": 1, "mesh": 1}[part.shape]
            if len(part.size) != expected:
                raise SceneError(f"{where}: a {part.shape} needs {expected} size value(s), got {len(part.size)}")
            if any(s <= 0 for s in part.size):
                raise SceneError(f"{where}: sizes must be positive, got {list(part.size)}")
            if part.shape == "mesh" and not part.mesh:
                raise SceneError(f"{where}: shape 'mesh' needs a 'mesh' file")
            if any(not 0.0 <= c <= 1.0 for c in part.appearance.color):
                raise SceneError(f"{where}: colour components must lie in 0..1")
            if part.mass_kg <= 0:
                raise SceneError(f"{where}: mass_kg must be positive")
    for scene in env.scenes:
        names = [p.object for p in scene.objects]
        for placed in names:
            if placed not in env.objects:
                raise SceneError(f"{src}: scene '{scene.name}' places unknown object '{placed}'",
                                 f"Objects: {', '.join(sorted(env.objects))}")
        if len(set(names)) != len(names):
            raise SceneError(f"{src}: scene '{scene.name}' places an object twice")
