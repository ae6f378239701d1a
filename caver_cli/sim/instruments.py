"""Instruments of the music scenes: named pitches for xylophone bars, and the drum kit's presets.

A xylophone bar's pitch and a drum's name are the part's label (what the oracle reports). Pitches use
scientific notation and twelve-tone equal temperament with A4 = 440 Hz. Drum heads are ideal
membranes tuned to a typical fundamental for their size; cymbals are free circular plates.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

XYLOPHONE_PITCHES = ("C5", "D5", "E5", "F5", "G5", "A5", "B5", "C6")
"""The default xylophone: the C major scale from C5 to C6."""

_NOTE = re.compile(r"^([A-Ga-g])([#b]?)(-?\d)$")
_SEMITONE = {"C": 0, "D": 2, "E": 4, "F": 5, "G": 7, "A": 9, "B": 11}


def pitch_hz(name: str) -> float:
    """Frequency of a note such as ``C5``, ``F#4`` or ``Bb5`` (A4 = 440 Hz, equal temperament)."""
    match = _NOTE.match(name.strip())
    if not match:
        raise ValueError(f"'{name}' is not a pitch name (letter, optional # or b, octave: C5, F#4, Bb5)")
    letter, accidental, octave = match.groups()
    midi = 12 * (int(octave) + 1) + _SEMITONE[letter.upper()] + {"#": 1, "b": -1, "": 0}[accidental]
    return 440.0 * 2.0 ** ((midi - 69) / 12.0)


@dataclass(frozen=True)
class DrumPreset:
    """One drum of the kit.

    ``membrane`` drums: the part is a cylinder whose top face (local z = +h/2) is the head; the head's
    tension is set from ``fundamental_hz`` and the part's radius. ``plate`` drums (cymbals): a free
    circular plate of ``thickness_m`` (the part's height is only its look). ``extra_damping`` (1/s) is
    added to the material's alpha: air radiation and muffling, which dominate a drum's decay.
    ``snare_level`` is the level of the snare wires' buzz relative to the head (0: no wires).
    """

    name: str
    kind: str
    fundamental_hz: float = 0.0
    areal_density: float = 0.0
    thickness_m: float = 0.0
    extra_damping: float = 0.0
    snare_level: float = 0.0


# Heads: single-ply polyester film ~0.25 kg/m^2, kick heads heavier (Fletcher & Rossing 1998, ch. 18);
# fundamentals typical of tuned full-size kits (kick 20", toms 10"/12"/16", snare 14"), whatever the
# part's radius (a table-top kit sounds like a real one; its radius only places the modes' nodes).
DRUMS: dict[str, DrumPreset] = {
    "kick": DrumPreset("kick", "membrane", fundamental_hz=55.0, areal_density=0.35, extra_damping=30.0),
    "snare": DrumPreset("snare", "membrane", fundamental_hz=210.0, areal_density=0.26, extra_damping=20.0,
                        snare_level=0.6),
    "tom-high": DrumPreset("tom-high", "membrane", fundamental_hz=175.0, areal_density=0.26, extra_damping=6.0),
    "tom-low": DrumPreset("tom-low", "membrane", fundamental_hz=130.0, areal_density=0.26, extra_damping=6.0),
    "floor-tom": DrumPreset("floor-tom", "membrane", fundamental_hz=82.0, areal_density=0.30, extra_damping=6.0),
    "hihat": DrumPreset("hihat", "plate", thickness_m=0.0012, extra_damping=40.0),
    "cymbal": DrumPreset("cymbal", "plate", thickness_m=0.0010),
}

FIRST_BESSEL_ZERO = 2.404825557695773
"""j_01: the fundamental of a membrane of radius a is j_01 c / (2 pi a)."""

SNARE_BAND_HZ = (2_000.0, 9_000.0)
"""The snare wires' buzz: a broad band where the wires' rattle carries its energy."""
SNARE_T60_S = 0.25
SNARE_DELAY_S = 0.0015
"""The snare head moves after the batter head: the air in the shell takes ~1.5 ms to push it."""


def membrane_tension(preset: DrumPreset, radius: float) -> float:
    """Tension (N/m) that tunes a head of ``radius`` to ``preset.fundamental_hz``."""
    speed = 2.0 * math.pi * preset.fundamental_hz * radius / FIRST_BESSEL_ZERO
    return preset.areal_density * speed ** 2


def snare_wires(level: float, n_samples: int, sr: int, rng: np.random.Generator) -> np.ndarray:
    """The snare wires' buzz: band-limited noise (``SNARE_BAND_HZ``) with an exponential decay.

    ``level`` is its peak amplitude. Filtering is one real FFT (vectorised, no loop).
    """
    noise = rng.standard_normal(n_samples)
    spectrum = np.fft.rfft(noise)
    freqs = np.fft.rfftfreq(n_samples, 1.0 / sr)
    low, high = SNARE_BAND_HZ
    spectrum *= (freqs >= low) & (freqs <= high)
    band = np.fft.irfft(spectrum, n_samples)
    t = np.arange(n_samples) / sr - SNARE_DELAY_S
    envelope = np.where(t >= 0, np.exp(-math.log(1000.0) * np.maximum(t, 0.0) / SNARE_T60_S), 0.0)
    buzz = band * envelope
    peak = float(np.max(np.abs(buzz))) or 1.0
    return buzz * (level / peak)
