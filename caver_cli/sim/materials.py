"""The material library (``configs/materials.yaml``): elastic and damping constants of each material.

A material's density, Young's modulus and Poisson ratio set where its modes lie (frequencies scale
with sqrt(E / rho)); its Rayleigh pair (alpha, beta) sets how fast they decay; its contact modulus sets
how long the tool stays in contact, which shapes how bright a strike sounds (Hertz contact).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from caver_cli.errors import MaterialError


@dataclass(frozen=True)
class Material:
    """One material. SI units; ``category`` is one of ``caver_cli.scenes.MATERIAL_CLASSES``."""

    name: str
    category: str
    density: float
    youngs_modulus: float
    poisson: float
    alpha: float
    """Rayleigh mass-proportional damping, 1/s."""
    beta: float
    """Rayleigh stiffness-proportional damping, s."""
    contact_modulus: float
    """Indentation modulus E / (1 - nu^2) of the surface, Pa (the Hertz contact's stiffness)."""

    @property
    def shear_modulus(self) -> float:
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson))

    def decay_rate(self, omega: np.ndarray) -> np.ndarray:
        """Rayleigh damping ``d = 0.5 (alpha + beta w^2)`` (1/s) of modes at angular frequencies ``omega``."""
        omega = np.asarray(omega, dtype=np.float64)
        return 0.5 * (self.alpha + self.beta * omega * omega)


@dataclass(frozen=True)
class _MaterialEntry:
    """A material as written in ``materials.yaml`` (``contact_modulus`` may be left out)."""

    category: str
    density: float
    youngs_modulus: float
    poisson: float
    alpha: float
    beta: float
    contact_modulus: float | None = None


@dataclass(frozen=True)
class _MaterialFile:
    materials: dict[str, _MaterialEntry]


class MaterialLibrary(Mapping[str, Material]):
    """Materials by name, read from one file; looking up an unknown name raises ``MaterialError``."""

    def __init__(self, materials: dict[str, Material], source: str) -> None:
        self._materials = dict(materials)
        self.source = source

    def __getitem__(self, name: str) -> Material:
        return self.get_material(name)

    def __iter__(self) -> Iterator[str]:
        return iter(self._materials)

    def __len__(self) -> int:
        return len(self._materials)

    def get_material(self, name: str, *, where: str = "") -> Material:
        """The material ``name``; ``where`` (a scene location) prefixes the error of an unknown name."""
        try:
            return self._materials[name]
        except KeyError:
            prefix = f"{where}: " if where else ""
            raise MaterialError(f"{prefix}unknown material '{name}'",
                                f"Known materials ({self.source}): {', '.join(sorted(self._materials))}") from None


def default_materials_path() -> Path:
    from caver_cli.config import config_dir

    return config_dir() / "materials.yaml"


def load_materials(path: Path | None = None) -> MaterialLibrary:
    """Read and check a material file (default: ``configs/materials.yaml``)."""
    from caver_cli.config import read_yaml
    from caver_cli.scenes import MATERIAL_CLASSES
    from caver_cli.typed import build

    path = Path(path) if path is not None else default_materials_path()
    raw = read_yaml(path, error=MaterialError)
    parsed = build(_MaterialFile, raw, where="", source=str(path), error=MaterialError,
                   reference="configs/materials.yaml")
    if not parsed.materials:
        raise MaterialError(f"{path}: no materials", "Add entries under 'materials'")
    materials = {}
    for name, entry in parsed.materials.items():
        where = f"{path}: material '{name}'"
        if entry.category not in MATERIAL_CLASSES:
            raise MaterialError(f"{where}: category '{entry.category}' is not one of the six classes",
                                f"Use one of: {', '.join(MATERIAL_CLASSES)}")
        for key in ("density", "youngs_modulus", "contact_modulus"):
            value = getattr(entry, key)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise MaterialError(f"{where}: {key} must be a positive number, got {value}")
        if not 0.0 <= entry.poisson < 0.5:
            raise MaterialError(f"{where}: poisson must lie in [0, 0.5), got {entry.poisson}",
                                "Rubber-like materials: use 0.49")
        if entry.alpha < 0 or entry.beta < 0 or entry.alpha + entry.beta == 0:
            raise MaterialError(f"{where}: Rayleigh damping needs alpha >= 0, beta >= 0, not both 0, "
                                f"got alpha={entry.alpha}, beta={entry.beta}")
        contact = entry.contact_modulus or entry.youngs_modulus / (1.0 - entry.poisson ** 2)
        materials[name] = Material(name=name, category=entry.category, density=entry.density,
                                   youngs_modulus=entry.youngs_modulus, poisson=entry.poisson,
                                   alpha=entry.alpha, beta=entry.beta, contact_modulus=contact)
    return MaterialLibrary(materials, str(path))
