"""The microphone and the room: what the robot's directional microphone records of the strikes.

Each source (a dry strike, Pa at 1 m) arrives after its travel time, attenuated by distance (1/r), and
feeds the room's diffuse reverberation: an exponentially decaying noise tail with the configured RT60,
whose level relative to the direct sound at 1 m is 1 / r_c, the critical distance
r_c = 0.057 sqrt(Q V / RT60) (Sabine; H. Kuttruff, "Room Acoustics", 5th ed., 2009, section 5.4) of a
room of volume V heard through a microphone of directivity factor Q (a cardioid: Q = 3). Background
noise (pink, as room and fan noise is) is added at ``snr_db`` below a fixed reference: the RMS over
100 ms after the peak of a typical strike (the tool on a ceramic mug, 1 m away; ``reference_level``),
so a quiet material stays quiet and a recording with no source is noise only. Optional distractors
(knocks, clatter, voices elsewhere in the room) arrive as a Poisson process. The digital output is
scaled so the typical strike peaks at ``REFERENCE_PEAK_DBFS`` and clips at full scale like an ADC.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from caver_cli.errors import ConfigError
from caver_cli.sim.synthesis import SAMPLE_RATE

if TYPE_CHECKING:
    from caver_cli.config import SimConfig

SOUND_SPEED = 343.0
REFERENCE_PEAK_DBFS = -20.0
"""The typical strike at 1 m peaks here: 20 dB of headroom for loud metals before the ADC clips."""
REFERENCE_WINDOW_S = 0.100
TAIL_PREDELAY_S = 0.003
"""The first reflections arrive a few ms after the direct sound."""
DISTRACTOR_LEVEL_DB = (-20.0, -6.0)
"""Distractor peaks relative to the typical strike's peak (uniform in this range)."""


@dataclass(frozen=True)
class SoundSource:
    """A sound in the room: a dry signal (Pa at 1 m, 44.1 kHz), where it is (world, m), when it starts (s)."""

    signal: np.ndarray
    position: tuple[float, float, float] | np.ndarray
    onset_s: float


@dataclass(frozen=True)
class Reference:
    """The typical strike: its peak and its RMS over ``REFERENCE_WINDOW_S`` after the peak, Pa at 1 m."""

    peak: float
    rms: float


@lru_cache(maxsize=1)
def reference_level() -> Reference:
    """The typical strike: the tool, without jitter, at mid-height on a ceramic mug (radius 4 cm, height
    10 cm, 4 mm wall) of the default material library, heard 1 m away."""
    from caver_cli.sim.acoustics import ModalAcoustics
    from caver_cli.sim.excitation import Excitation
    from caver_cli.sim.materials import load_materials
    from caver_cli.sim.modal import CylindricalShell

    ceramic = load_materials()["ceramic"]
    mug = ModalAcoustics(CylindricalShell((0.04, 0.10), ceramic, thickness=0.004), ceramic, model="shell",
                         label="reference")
    steady = replace(Excitation.impact_tool(), speed_jitter=0.0, position_jitter_m=0.0)
    y = mug.strike(np.array([0.04, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), excitation=steady,
                   rng=np.random.default_rng(0), duration_s=0.5).astype(np.float64)
    peak_at = int(np.argmax(np.abs(y)))
    window = y[peak_at:peak_at + round(REFERENCE_WINDOW_S * SAMPLE_RATE)]
    return Reference(peak=float(np.abs(y[peak_at])), rms=float(np.sqrt(np.mean(window ** 2))))


class Microphone:
    """The recording chain: propagation, room, noise, distractors, ADC (see the module docstring)."""

    sample_rate = SAMPLE_RATE

    def __init__(self, cfg: SimConfig, *, seed: int = 0) -> None:
        """The microphone of a run's ``sim`` config section; ``seed`` fixes the room's reverberation tail."""
        for key in ("room_rt60_s", "room_volume_m3", "microphone_directivity"):
            if not getattr(cfg, key) > 0:
                raise ConfigError(f"sim.{key} must be positive, got {getattr(cfg, key)}")
        if cfg.distractor_rate_hz < 0:
            raise ConfigError(f"sim.distractor_rate_hz must be >= 0, got {cfg.distractor_rate_hz}")
        self.position = np.asarray(cfg.microphone_position, dtype=np.float64)
        self.snr_db = cfg.snr_db
        self.rt60_s = cfg.room_rt60_s
        self.distractor_rate_hz = cfg.distractor_rate_hz
        self.critical_distance_m = 0.057 * math.sqrt(cfg.microphone_directivity * cfg.room_volume_m3 / cfg.room_rt60_s)
        self._tail = self._room_tail(np.random.default_rng(seed))
        ref = reference_level()
        self.gain = 10.0 ** (REFERENCE_PEAK_DBFS / 20.0) / ref.peak
        """Digital full-scale units per pascal."""
        self.noise_rms_pa = ref.rms * 10.0 ** (-cfg.snr_db / 20.0)

    def record(self, sources: list[SoundSource], *, duration_s: float, rng: np.random.Generator) -> np.ndarray:
        """``duration_s`` of 44.1 kHz mono float32 audio: the sources, the room, noise and distractors."""
        n = round(duration_s * SAMPLE_RATE)
        if n <= 0:
            raise ValueError(f"duration_s must be positive, got {duration_s}")
        direct = np.zeros(n)
        arriving = np.zeros(n)  # every source at its arrival time, unattenuated: what feeds the room
        for source in sources:
            if source.onset_s < 0:
                raise ValueError(f"a source's onset_s must be >= 0, got {source.onset_s}")
            distance = max(float(np.linalg.norm(np.asarray(source.position, float) - self.position)), 0.05)
            start = round((source.onset_s + distance / SOUND_SPEED) * SAMPLE_RATE)
            signal = np.asarray(source.signal, dtype=np.float64)[:max(0, n - start)]
            direct[start:start + signal.size] += signal / distance
            arriving[start:start + signal.size] += signal
        if self.distractor_rate_hz > 0:
            distractors = self._distractors(n, rng)  # levels as heard at the microphone
            direct += distractors
            arriving += distractors
        wet = direct + self._reverberate(arriving) / self.critical_distance_m
        wet += self._pink_noise(n, rng) * self.noise_rms_pa
        return np.clip(wet * self.gain, -1.0, 1.0).astype(np.float32)

    def _room_tail(self, rng: np.random.Generator) -> np.ndarray:
        """Unit-energy diffuse tail: noise decaying by 60 dB in RT60, after the first-reflection delay."""
        length = round((TAIL_PREDELAY_S + self.rt60_s) * SAMPLE_RATE)
        t = np.arange(length) / SAMPLE_RATE - TAIL_PREDELAY_S
        envelope = np.where(t >= 0, np.exp(-math.log(1000.0) * np.maximum(t, 0.0) / self.rt60_s), 0.0)
        tail = rng.standard_normal(length) * envelope
        return tail / np.sqrt(np.sum(tail ** 2))

    def _reverberate(self, x: np.ndarray) -> np.ndarray:
        if not np.any(x):
            return x
        size = x.size + self._tail.size - 1
        fft = 1 << (size - 1).bit_length()
        y = np.fft.irfft(np.fft.rfft(x, fft) * np.fft.rfft(self._tail, fft), fft)
        return y[:x.size]

    @staticmethod
    def _pink_noise(n: int, rng: np.random.Generator) -> np.ndarray:
        """Unit-RMS pink (1/f power) noise above 20 Hz, by shaping white noise's spectrum."""
        spectrum = np.fft.rfft(rng.standard_normal(n))
        freqs = np.fft.rfftfreq(n, 1.0 / SAMPLE_RATE)
        spectrum /= np.sqrt(np.maximum(freqs, 20.0))
        spectrum[0] = 0.0
        noise = np.fft.irfft(spectrum, n)
        rms = float(np.sqrt(np.mean(noise ** 2)))
        return noise / rms if rms > 0 else noise

    def _distractors(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Sounds from elsewhere (Poisson arrivals): knocks, clatter (short modal rings) and voices."""
        count = int(rng.poisson(self.distractor_rate_hz * n / SAMPLE_RATE))
        out = np.zeros(n)
        for _ in range(count):  # a handful of events per recording at most
            start = int(rng.integers(0, n))
            length = n - start
            t = np.arange(length) / SAMPLE_RATE
            kind = int(rng.integers(3))
            if kind == 0:    # knock: a heavy, short low-frequency thump
                f, decay = rng.uniform(60, 250), rng.uniform(20, 60)
                event = np.exp(-decay * t) * np.sin(2 * math.pi * f * t)
            elif kind == 1:  # clatter: something struck elsewhere, a few random modes
                f = rng.uniform(400, 6000, 8)[:, None]
                decay = rng.uniform(10, 80, 8)[:, None]
                event = (rng.uniform(0.2, 1.0, 8)[:, None] * np.exp(-decay * t) * np.sin(2 * math.pi * f * t)).sum(0)
            else:            # voice: a smooth band-limited noise burst of 0.1-0.4 s
                span = rng.uniform(0.1, 0.4)
                burst = np.fft.rfft(rng.standard_normal(length))
                freqs = np.fft.rfftfreq(length, 1.0 / SAMPLE_RATE)
                burst *= (freqs > 150) & (freqs < 3000)
                window = np.where(t < span, np.sin(math.pi * np.minimum(t / span, 1.0)), 0.0)
                event = np.fft.irfft(burst, length) * window
            peak = float(np.max(np.abs(event))) or 1.0
            level = 10.0 ** (rng.uniform(*DISTRACTOR_LEVEL_DB) / 20.0) * reference_level().peak
            out[start:] += event * (level / peak)
        return out
