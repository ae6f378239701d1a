"""ObjectFolder on disk: the 2.0 layout (neural objects) and the Real layout (recorded objects).

ObjectFolder 2.0 (``format: objectfolder2``)::

    ROOT/objects.csv            no header: index,name,size,Material,source_url
                                (size: the object's real size in metres, taken as its longest side)
    ROOT/<index>/model.obj      the mesh (any units: it is scaled so that its longest side is ``size``)
    ROOT/<index>/ObjectFile.pth {"AudioNet": ..., "VisionNet": ..., "TouchNet": ...} (only AudioNet is read)

ObjectFolder Real (``format: objectfolder-real``, the benchmark layout)::

    ROOT/audio/<obj>/<contact>.wav      a recorded strike (48 kHz, 16-bit mono, 6 s)
    ROOT/contacts/<obj>/<contact>.npy   where it was struck: x, y, z first (extra values are ignored),
                                        in the mesh's frame and units
    ROOT/meshes/<obj>.obj or ROOT/<obj>/model.obj      the object's mesh
    ROOT/scale.json                     optional {obj: metres per mesh unit} (default 1)
    ROOT/objects.csv                    optional, as in 2.0, for names and materials

ObjectFolder's seven materials map to the paper's six classes: Wood -> wood, Iron and Steel ->
metal, Ceramic -> ceramic, Glass -> glass, Plastic and Polycarbonate -> plastic.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from caver_cli.errors import DatasetError

FORMATS = ("objectfolder2", "objectfolder-real")

OBJECTFOLDER_MATERIALS = {"wood": "wood", "iron": "metal", "steel": "metal", "ceramic": "ceramic",
                          "glass": "glass", "plastic": "plastic", "polycarbonate": "plastic"}
"""ObjectFolder material (lower case) -> material class."""


@dataclass(frozen=True)
class ObjectEntry:
    """One object: its folder key, name, real size (m, None if unknown), material as written and class."""

    index: str
    name: str
    size_m: float | None
    material: str
    category: str


@dataclass(frozen=True)
class Contact:
    """One recorded strike of ObjectFolder Real: its id, where (mesh frame and units) and its wav file."""

    id: str
    point: np.ndarray
    audio: Path


def material_class(name: str, *, where: str) -> str:
    """The class of an ObjectFolder material name (case-insensitive)."""
    try:
        return OBJECTFOLDER_MATERIALS[name.strip().lower()]
    except KeyError:
        known = ", ".join(sorted({k.capitalize() for k in OBJECTFOLDER_MATERIALS}))
        raise DatasetError(f"{where}: unknown material '{name}'", f"ObjectFolder's materials are {known}") from None


def read_objects_csv(path: str | Path) -> list[ObjectEntry]:
    """The objects of an ObjectFolder ``objects.csv`` (no header; 4 or 5 columns)."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"no objects.csv in {path.parent}",
                           "Point at the folder that holds objects.csv and one folder per object")
    entries = []
    with path.open(newline="", encoding="utf-8-sig") as handle:
        for number, row in enumerate(csv.reader(handle), 1):
            if not row or not "".join(row).strip():
                continue
            where = f"{path}:{number}"
            if len(row) < 4:
                raise DatasetError(f"{where}: expected index,name,size,Material[,source_url], got {len(row)} fields")
            index, name, size, material = (field.strip() for field in row[:4])
            try:
                size_m = float(size) if size else None
            except ValueError:
                raise DatasetError(f"{where}: size '{size}' is not a number (metres)") from None
            entries.append(ObjectEntry(index=index, name=name, size_m=size_m, material=material,
                                       category=material_class(material, where=where)))
    if not entries:
        raise DatasetError(f"{path} lists no objects")
    return entries


def parse_selection(text: str | None) -> set[int] | None:
    """``"1-100,120"`` -> the set of object indices (None selects everything)."""
    if text is None or not text.strip():
        return None
    chosen: set[int] = set()
    for part in text.split(","):
        lo, sep, hi = part.strip().partition("-")
        try:
            first, last = int(lo), int(hi) if sep else int(lo)
        except ValueError:
            raise DatasetError(f"--objects '{text}': '{part.strip()}' is not an index or a range",
                               "Example: --objects 1-100,120") from None
        if first > last:
            raise DatasetError(f"--objects '{text}': range {first}-{last} is empty")
        chosen.update(range(first, last + 1))
    return chosen


def detect_format(root: Path) -> str:
    """``objectfolder2`` when ROOT has objects.csv and object folders with ObjectFile.pth; ``objectfolder-real``
    when it has audio/ and contacts/."""
    if (root / "audio").is_dir() and (root / "contacts").is_dir():
        return "objectfolder-real"
    if (root / "objects.csv").is_file():
        return "objectfolder2"
    raise DatasetError(f"{root} is not an ObjectFolder data set: no objects.csv (ObjectFolder 2.0) and no "
                       "audio/ + contacts/ folders (ObjectFolder Real)",
                       "Point at the data set's top folder, or pass --format")


def _selected(index: str, selection: set[int] | None) -> bool:
    return selection is None or (index.isdigit() and int(index) in selection)


class ObjectFolder2:
    """An ObjectFolder 2.0 folder: the selected objects of objects.csv and their files."""

    format = "objectfolder2"

    def __init__(self, root: str | Path, selection: set[int] | None = None) -> None:
        self.root = Path(root)
        if not self.root.is_dir():
            raise DatasetError(f"data set folder not found: {self.root}")
        self.objects = [e for e in read_objects_csv(self.root / "objects.csv") if _selected(e.index, selection)]
        if not self.objects:
            raise DatasetError(f"{self.root}: no object of objects.csv is selected", "Check --objects")

    def mesh_file(self, entry: ObjectEntry) -> Path:
        return self.root / entry.index / "model.obj"

    def checkpoint(self, entry: ObjectEntry) -> Path:
        return self.root / entry.index / "ObjectFile.pth"


class ObjectFolderReal:
    """An ObjectFolder Real folder: objects with recorded strikes and their contact points."""

    format = "objectfolder-real"

    def __init__(self, root: str | Path, selection: set[int] | None = None) -> None:
        self.root = Path(root)
        for sub in ("audio", "contacts"):
            if not (self.root / sub).is_dir():
                raise DatasetError(f"{self.root} has no {sub}/ folder", "ObjectFolder Real needs audio/ and contacts/")
        names = sorted((p.name for p in (self.root / "audio").iterdir() if p.is_dir()),
                       key=lambda s: (not s.isdigit(), int(s) if s.isdigit() else 0, s))
        listed = {e.index: e for e in read_objects_csv(self.root / "objects.csv")} \
            if (self.root / "objects.csv").is_file() else {}
        self.objects = [listed.get(n) or ObjectEntry(index=n, name=n, size_m=None, material="", category="")
                        for n in names if _selected(n, selection)]
        if not self.objects:
            raise DatasetError(f"{self.root}: no object folder under audio/ is selected", "Check --objects")
        self._scales = self._read_scales()

    def _read_scales(self) -> dict[str, float]:
        path = self.root / "scale.json"
        if not path.is_file():
            return {}
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            return {str(k): float(v) for k, v in data.items()}
        except (ValueError, AttributeError, TypeError) as exc:
            raise DatasetError(f"{path}: expected a JSON object of object -> metres per mesh unit ({exc})") from exc

    def scale(self, entry: ObjectEntry) -> float:
        """Metres per mesh unit (scale.json; 1 when absent)."""
        return self._scales.get(entry.index, 1.0)

    def mesh_file(self, entry: ObjectEntry) -> Path:
        for path in (self.root / "meshes" / f"{entry.index}.obj", self.root / entry.index / "model.obj"):
            if path.is_file():
                return path
        raise DatasetError(f"no mesh for object {entry.index}: neither meshes/{entry.index}.obj nor "
                           f"{entry.index}/model.obj exists in {self.root}", "Put each object's mesh there")

    def contacts(self, entry: ObjectEntry) -> list[Contact]:
        """The object's strikes that have both a wav file and a contact point."""
        out = []
        for wav in sorted((self.root / "audio" / entry.index).glob("*.wav")):
            npy = self.root / "contacts" / entry.index / f"{wav.stem}.npy"
            if not npy.is_file():
                continue
            try:
                point = np.asarray(np.load(npy, allow_pickle=False), np.float64).ravel()[:3]
            except (ValueError, OSError) as exc:
                raise DatasetError(f"{npy}: not a readable .npy array ({exc})") from exc
            if point.shape != (3,) or not np.all(np.isfinite(point)):
                raise DatasetError(f"{npy}: a contact needs three finite coordinates, got {point}")
            out.append(Contact(id=wav.stem, point=point, audio=wav))
        return out


def open_dataset(root: str | Path, fmt: str = "auto", objects: str | None = None) -> ObjectFolder2 | ObjectFolderReal:
    """The data set at ``root`` in format ``fmt`` (``auto`` detects it), restricted to ``objects``."""
    root = Path(root)
    if root.is_file():
        raise DatasetError(f"{root} is a file; a data set is a folder", "Pass the ObjectFolder folder you downloaded")
    if not root.is_dir():
        raise DatasetError(f"data set folder not found: {root}", "Pass the folder you downloaded")
    if fmt not in ("auto", *FORMATS):
        raise DatasetError(f"unknown data set format '{fmt}'", f"Use auto, {', '.join(FORMATS)}")
    fmt = detect_format(root) if fmt == "auto" else fmt
    selection = parse_selection(objects)
    return ObjectFolder2(root, selection) if fmt == "objectfolder2" else ObjectFolderReal(root, selection)
