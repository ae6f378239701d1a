"""The simulator's ears: what a strike on a part sounds like (physically based modal impact synthesis).

``part_acoustics(part, materials, where=...)`` checks a part's ``acoustic`` entry and builds its sound
model once; ``PartAcoustics.strike(hit, normal, excitation=..., rng=...)`` returns the dry sound
pressure (Pa at 1 m, 44.1 kHz float32) of one strike at a point of the part; ``Microphone.record``
places strikes in the room and records them with noise. The models, their parameters as written in
scene files and the physics are in ``docs/acoustics.md``.

A modal part's strike: the striker's speed and hit point vary a little (drawn from ``rng``); a Hertz
contact on the part's material gives the force pulse; each mode is driven by its shape at the hit point
and by how the normal meets its motion, decays at d = 0.5 (alpha + beta w^2), and radiates by its
frequency and the part's size. The part's rigid-body acceleration adds the short click of the contact.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from caver_cli.errors import SceneError
from caver_cli.scenes import PartSpec
from caver_cli.sim import modal
from caver_cli.sim.excitation import Contact, Excitation
from caver_cli.sim.instruments import DRUMS, XYLOPHONE_PITCHES, membrane_tension, pitch_hz, snare_wires
from caver_cli.sim.materials import Material, MaterialLibrary, load_materials
from caver_cli.sim.microphone import Microphone, SoundSource
from caver_cli.sim.synthesis import SAMPLE_RATE, render

__all__ = [
    "DRUMS", "MODELS", "SAMPLE_RATE", "XYLOPHONE_PITCHES", "Contact", "Excitation", "Material", "MaterialLibrary",
    "Microphone", "ModalAcoustics", "PartAcoustics", "SoundSource", "load_materials", "part_acoustics",
]

MODELS = ("bar", "plate", "shell", "block", "membrane", "xylophone_bar", "drum", "recorded")

MAX_MODES = 64
"""Modes kept per part: those with the most radiated energy under a tool strike, averaged over the part."""
F_MIN_HZ, F_MAX_HZ = 20.0, 20_000.0
MAX_STRIKE_S = 3.0
"""Longest natural strike length (when ``duration_s`` is not given)."""

AIR_DENSITY = 1.204   # kg/m^3, 20 C
SOUND_SPEED = 343.0   # m/s
REFERENCE_DISTANCE_M = 1.0

# automatic model when the acoustic entry names none: aspect ratios of the part
LONG_RATIO = 3.0      # longest side >= 3x the next (box) or length >= 3x the diameter (cylinder): a bar
THIN_RATIO = 0.2      # thinnest side <= 0.2x the next (box) or height <= 0.2x the diameter: a plate

_KEYS: dict[str, dict[str, bool]] = {  # model -> its own keys -> required
    "bar": {}, "plate": {"thickness": False}, "block": {},
    "shell": {"thickness": True},
    "membrane": {"tension": True, "areal_density": True},
    "xylophone_bar": {"pitch": False, "overtone_ratio": False},
    "drum": {"drum": False},
    "recorded": {"folder": True, "gain_db": False},
}
_COMMON = ("model", "shape", "size")
_SHAPES = {"bar": ("box", "cylinder"), "plate": ("box", "cylinder"), "shell": ("box", "cylinder", "sphere"),
           "block": ("box", "cylinder", "sphere"), "membrane": ("cylinder",), "xylophone_bar": ("box",),
           "drum": ("cylinder",), "recorded": ("box", "cylinder", "sphere", "mesh")}
_SIZE_COUNT = {"box": 3, "cylinder": 2, "sphere": 1, "mesh": 1}


class PartAcoustics(ABC):
    """A part's sound model: built once per part (modes cached), struck many times."""

    model: str
    label: str
    material: Material

    @abstractmethod
    def strike(self, hit_local: np.ndarray, normal_local: np.ndarray, *, excitation: Excitation,
               rng: np.random.Generator, duration_s: float | None = None) -> np.ndarray:
        """The dry sound (Pa at 1 m, float32 at 44.1 kHz, contact at sample 0) of one strike at
        ``hit_local`` (m, part frame) with contact normal ``normal_local``; ``duration_s`` fixes the length
        (default: until the slowest mode has decayed by 60 dB)."""


@dataclass(frozen=True)
class Modes:
    """The kept modes of a part: damped frequencies (Hz) and decay rates (1/s), strongest first."""

    frequency_hz: np.ndarray
    decay_rate: np.ndarray


class ModalAcoustics(PartAcoustics):
    """Modal synthesis of a geometry primitive (see ``caver_cli.sim.modal``)."""

    def __init__(self, primitive: modal.Primitive, material: Material, *, model: str, label: str,
                 extra_damping: float = 0.0, snare_level: float = 0.0) -> None:
        self.primitive = primitive
        self.material = material
        self.model = model
        self.label = label
        self.snare_level = snare_level
        omega0 = primitive.omega
        decay = material.decay_rate(omega0) + extra_damping
        underdamped = decay < omega0
        omega_d = np.sqrt(np.where(underdamped, omega0 ** 2 - decay ** 2, 0.0))
        audible = underdamped & (omega_d >= 2 * math.pi * F_MIN_HZ) & (omega_d <= 2 * math.pi * F_MAX_HZ)
        candidates = np.nonzero(audible)[0]
        pressure = self._radiation(omega_d[candidates])
        nominal = self.contact(Excitation.impact_tool(), Excitation.impact_tool().speed_m_s)
        force = 1.0 / (1.0 + (omega_d[candidates] * nominal.duration_s / math.pi) ** 2)
        energy = (pressure * force) ** 2 / decay[candidates]
        order = np.argsort(energy)[::-1][:MAX_MODES]
        self._index = candidates[order]
        self._omega = omega_d[self._index]
        self._decay = decay[self._index]
        self._lam = -self._decay + 1j * self._omega
        self._pressure = pressure[order]
        self._rigid = self._rigid_pole() if primitive.kind != "membrane" else None

    @property
    def modes(self) -> Modes:
        return Modes(frequency_hz=self._omega / (2 * math.pi), decay_rate=self._decay.copy())

    def strike(self, hit_local: np.ndarray, normal_local: np.ndarray, *, excitation: Excitation,
               rng: np.random.Generator, duration_s: float | None = None) -> np.ndarray:
        speed = excitation.draw_speed(rng)
        hit = excitation.jitter_point(hit_local, normal_local, rng)
        lam, weights, contact = self.excite(hit, normal_local, excitation=excitation, speed=speed)
        n = self._length(duration_s, contact)
        y = render(lam, weights, contact, n)
        if self.snare_level > 0 and n:
            y += snare_wires(self.snare_level * self._snare_drive(hit, normal_local, y), n, SAMPLE_RATE, rng)
        return y.astype(np.float32)

    def excite(self, hit: np.ndarray, normal: np.ndarray, *, excitation: Excitation,
               speed: float) -> tuple[np.ndarray, np.ndarray, Contact]:
        """What a strike at exactly ``hit`` and ``speed`` drives: poles (M,) (the kept modes, strongest
        first, then the rigid-body click), their weights (Pa at 1 m per unit force integral) and the
        contact; ``synthesis.render`` turns them into sound."""
        contact = self.contact(excitation, speed)
        gains = self.primitive.gains(hit, normal)[self._index]
        weights = gains * self._pressure * self._lam / (self._omega * self.primitive.mass)
        if self._rigid is None:
            return self._lam, weights, contact
        return np.append(self._lam, self._rigid[0]), np.append(weights, self._rigid[1]), contact

    def contact(self, excitation: Excitation, speed: float) -> Contact:
        """The Hertz contact of ``excitation`` at ``speed`` on this part (with a head's or sheet's give)."""
        stiffness = None
        if isinstance(self.primitive, modal.Membrane):
            stiffness = self.primitive.point_stiffness(excitation.tip_radius_m)
        return excitation.contact(surface_modulus=self.material.contact_modulus, struck_mass=self.primitive.mass,
                                  speed=speed, extra_stiffness=stiffness,
                                  point_impedance=self.primitive.point_impedance)

    def _radiation(self, omega: np.ndarray) -> np.ndarray:
        """Pressure amplitude at 1 m per unit RMS surface velocity: rho c sqrt(S sigma / 4 pi) / r, with
        the radiation efficiency sigma = (ka)^2 / (1 + (ka)^2) of a source of the part's area
        (a = sqrt(S / 4 pi)): small parts radiate their low modes poorly."""
        area = self.primitive.area
        ka = omega / SOUND_SPEED * math.sqrt(area / (4 * math.pi))
        sigma = ka ** 2 / (1.0 + ka ** 2)
        return AIR_DENSITY * SOUND_SPEED * np.sqrt(area * sigma / (4 * math.pi)) / REFERENCE_DISTANCE_M

    def _rigid_pole(self) -> tuple[complex, complex]:
        """The part's rigid-body acceleration radiated as a sphere of equal volume (radius a) would:
        P(s) = K s F(s) / (tau^2 s^2 + 2 tau s + 2), K = rho a^3 / (c r M), tau = a / c (the oscillating
        rigid sphere; Morse & Ingard 1968, section 7.2): a click as short as the contact, one complex pole."""
        a = (3.0 * self.primitive.volume / (4.0 * math.pi)) ** (1.0 / 3.0)
        tau = a / SOUND_SPEED
        gain = AIR_DENSITY * a ** 3 / (SOUND_SPEED * REFERENCE_DISTANCE_M * self.primitive.mass)
        pole = (-1.0 + 1.0j) / tau
        return pole, gain * pole / tau

    def _length(self, duration_s: float | None, contact: Contact) -> int:
        if duration_s is not None:
            return max(0, round(duration_s * SAMPLE_RATE))
        slowest = float(self._decay.min()) if self._decay.size else 1e3
        return round(min(MAX_STRIKE_S, contact.duration_s + math.log(1000.0) / slowest) * SAMPLE_RATE)

    def _snare_drive(self, hit: np.ndarray, normal: np.ndarray, head: np.ndarray) -> float:
        """Snare wire level: the head's peak times how strongly the hit drives the head's (0,1) mode
        (whose volume velocity pushes the snare head), relative to a centre hit."""
        gains = self.primitive.gains(hit, normal)
        centre = self.primitive.gains(np.zeros(3), np.array([0.0, 0.0, 1.0]))
        fundamental = int(np.argmin(self.primitive.omega))
        return float(np.max(np.abs(head))) * abs(gains[fundamental]) / abs(centre[fundamental])


def part_acoustics(part: PartSpec, materials: MaterialLibrary, *, where: str,
                   base_dir: Path | None = None) -> PartAcoustics:
    """Check ``part.acoustic`` and build the part's sound model (errors name ``where``).

    ``base_dir`` resolves a recorded model's relative ``folder`` (pass the scene file's directory);
    default: the current directory.
    """
    spec = dict(part.acoustic or {})
    model = spec.get("model")
    if model is not None and model not in MODELS:
        raise SceneError(f"{where}: unknown acoustic model '{model}'", f"Use one of: {', '.join(MODELS)}")
    shape, size = _geometry(part, spec, where)
    if model is None:
        model = _default_model(shape, size, where)
    _check_keys(spec, model, where)
    if shape not in _SHAPES[model]:
        raise SceneError(f"{where}: acoustic model '{model}' needs a {' or '.join(_SHAPES[model])} part, "
                         f"got a {shape}", "Set acoustic 'shape' and 'size' to the shape it stands for")
    material = materials.get_material(part.material, where=where)
    if model == "recorded":
        from caver_cli.sim.recorded import RecordedAcoustics

        return RecordedAcoustics.from_spec(spec, material, label=part.label, where=where, base_dir=base_dir)
    return _build_modal(model, shape, size, spec, material, part.label, where)


def _build_modal(model: str, shape: str, size: tuple[float, ...], spec: dict[str, Any], material: Material,
                 label: str, where: str) -> ModalAcoustics:
    if model == "bar":
        return ModalAcoustics(modal.FreeBar(shape, size, material), material, model=model, label=label)
    if model == "plate":
        return ModalAcoustics(_plate(shape, size, spec, material, where), material, model=model, label=label)
    if model == "block":
        return ModalAcoustics(modal.SolidBlock(shape, size, material), material, model=model, label=label)
    if model == "shell":
        thickness = _positive(spec, "thickness", where)
        limit = min(size) / 2 if shape == "box" else size[0] / 2
        if thickness >= limit:
            raise SceneError(f"{where}: shell thickness {thickness} m is not thin: it must be below {limit:g} m",
                             "A solid part is a 'block'")
        kind = {"box": modal.HollowBox, "cylinder": modal.CylindricalShell, "sphere": modal.SphericalShell}[shape]
        return ModalAcoustics(kind(size, material, thickness=thickness), material, model=model, label=label)
    if model == "membrane":
        primitive = modal.Membrane(size, tension=_positive(spec, "tension", where),
                                   areal_density=_positive(spec, "areal_density", where))
        return ModalAcoustics(primitive, material, model=model, label=label)
    if model == "xylophone_bar":
        return _xylophone_bar(size, spec, material, label, where)
    return _drum(size, spec, material, label, where)


def _plate(shape: str, size: tuple[float, ...], spec: dict[str, Any], material: Material,
           where: str) -> modal.Primitive:
    """A rectangular (box) or circular (cylinder) plate; ``thickness`` replaces the thinnest side (box)
    or the height (cylinder) when the part is drawn thicker than it is (a dinner plate's rim)."""
    if shape == "box":
        drawn = min(size)
        thickness = _positive(spec, "thickness", where) if "thickness" in spec else drawn
        if thickness > drawn:
            raise SceneError(f"{where}: plate thickness {thickness} m exceeds the part's thinnest side {drawn} m")
        sides = list(size)
        sides[int(np.argmin(size))] = thickness
        return modal.FreePlate(tuple(sides), material)
    thickness = _positive(spec, "thickness", where) if "thickness" in spec else size[1]
    if thickness > size[1]:
        raise SceneError(f"{where}: plate thickness {thickness} m exceeds the part's height {size[1]} m")
    return modal.CircularPlate((size[0], thickness), material)


def _xylophone_bar(size: tuple[float, ...], spec: dict[str, Any], material: Material, label: str,
                   where: str) -> ModalAcoustics:
    pitch = _named(spec, "pitch", label, where, hint="Give 'pitch: E5' or label the part 'E5'")
    try:
        frequency = pitch_hz(pitch)
    except ValueError as exc:
        raise SceneError(f"{where}: {exc}", "Examples: C5, F#5, Bb4") from None
    if not F_MIN_HZ <= frequency <= F_MAX_HZ / 4:
        raise SceneError(f"{where}: pitch {pitch} ({frequency:.0f} Hz) is outside what a bar can play here",
                         f"Use a pitch between {F_MIN_HZ:.0f} Hz and {F_MAX_HZ / 4:.0f} Hz")
    ratio = float(spec.get("overtone_ratio", 3.0))
    if ratio not in (3.0, 4.0):
        raise SceneError(f"{where}: overtone_ratio must be 3 (xylophone) or 4 (marimba), got {ratio}")
    primitive = modal.TunedBar(size, material, omega_1=2 * math.pi * frequency, ratio=ratio)
    return ModalAcoustics(primitive, material, model="xylophone_bar", label=pitch)


def _drum(size: tuple[float, ...], spec: dict[str, Any], material: Material, label: str,
          where: str) -> ModalAcoustics:
    name = _named(spec, "drum", label, where, hint=f"Give 'drum: snare' or label the part with one of: "
                                                   f"{', '.join(DRUMS)}")
    if name not in DRUMS:
        raise SceneError(f"{where}: unknown drum '{name}'", f"Drums: {', '.join(DRUMS)}")
    preset = DRUMS[name]
    radius = size[0]
    if preset.kind == "membrane":
        # tune the damped (heard) fundamental: w0^2 = w^2 + d(w0)^2
        target = 2 * math.pi * preset.fundamental_hz
        omega0 = target
        for _ in range(4):
            omega0 = math.hypot(target, float(material.decay_rate(omega0)) + preset.extra_damping)
        primitive: modal.Primitive = modal.Membrane(
            size, tension=membrane_tension(preset, radius) * (omega0 / target) ** 2,
            areal_density=preset.areal_density)
    else:
        primitive = modal.CircularPlate((radius, preset.thickness_m), material)
    return ModalAcoustics(primitive, material, model="drum", label=name, extra_damping=preset.extra_damping,
                          snare_level=preset.snare_level)


def _geometry(part: PartSpec, spec: dict[str, Any], where: str) -> tuple[str, tuple[float, ...]]:
    """The shape and size the acoustics uses: the part's own, or the entry's ``shape``/``size``."""
    shape, size = part.shape, tuple(part.size)
    if "shape" in spec or "size" in spec:
        if "shape" not in spec or "size" not in spec:
            raise SceneError(f"{where}: acoustic 'shape' and 'size' go together")
        shape, size = spec["shape"], spec["size"]
        if shape not in ("box", "cylinder", "sphere"):
            raise SceneError(f"{where}: acoustic shape must be box, cylinder or sphere, got {shape!r}")
        if not isinstance(size, (list, tuple)) or not all(_is_number(s) for s in size):
            raise SceneError(f"{where}: acoustic size must be a list of numbers, got {size!r}")
        size = tuple(float(s) for s in size)
    elif shape == "mesh" and spec.get("model") != "recorded":
        raise SceneError(f"{where}: a mesh part needs acoustic 'model', 'shape' and 'size'",
                         "Example: acoustic: {model: shell, shape: cylinder, size: [0.04, 0.1], thickness: 0.003}")
    if len(size) != _SIZE_COUNT[shape]:
        raise SceneError(f"{where}: a {shape} needs {_SIZE_COUNT[shape]} size value(s), got {len(size)}")
    if any(not (math.isfinite(s) and s > 0) for s in size):
        raise SceneError(f"{where}: sizes must be positive, got {list(size)}")
    return shape, size


def _default_model(shape: str, size: tuple[float, ...], where: str) -> str:
    """bar for long parts, plate for thin ones, block for compact ones (thresholds above)."""
    if shape == "box":
        small, mid, big = sorted(size)
        if big >= LONG_RATIO * mid:
            return "bar"
        return "plate" if small <= THIN_RATIO * mid else "block"
    if shape == "cylinder":
        diameter, height = 2.0 * size[0], size[1]
        if height >= LONG_RATIO * diameter:
            return "bar"
        return "plate" if height <= THIN_RATIO * diameter else "block"
    return "block"


def _check_keys(spec: dict[str, Any], model: str, where: str) -> None:
    allowed = _KEYS[model]
    for key in spec:
        if key not in allowed and key not in _COMMON:
            raise SceneError(f"{where}: unknown acoustic key '{key}' for model '{model}'",
                             f"Keys of '{model}': {', '.join([*_COMMON, *allowed])}")
    for key, required in allowed.items():
        if required and key not in spec:
            raise SceneError(f"{where}: acoustic model '{model}' needs '{key}'", "See docs/acoustics.md")


def _positive(spec: dict[str, Any], key: str, where: str) -> float:
    value = spec[key]
    if not _is_number(value) or not (math.isfinite(value) and value > 0):
        raise SceneError(f"{where}: acoustic '{key}' must be a positive number, got {value!r}")
    return float(value)


def _named(spec: dict[str, Any], key: str, label: str, where: str, *, hint: str) -> str:
    """A name given as an acoustic key or as the part's label (they must agree when both are given)."""
    value = spec.get(key)
    if value is not None and not isinstance(value, str):
        raise SceneError(f"{where}: acoustic '{key}' must be a name, got {value!r}")
    if value and label and value != label:
        raise SceneError(f"{where}: acoustic {key} '{value}' differs from the part's label '{label}'",
                         "The label is what the oracle reports: make them equal or drop one")
    name = value or label
    if not name:
        raise SceneError(f"{where}: no {key} given", hint)
    return name


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)
