"""Strikes in a recording, and the paper's peak-aligned impact clip (10 ms before, 100 ms after the peak).

Detection is a whitened onset detector. Content below 20 Hz is removed and the recording is cut into
5.8 ms frames every 1 ms (Blackman-Harris window: its low side lobes keep loud tones out of quiet bands). The
background's spectrum is the mean spectrum of the quietest 10 % of the recording's 10 ms blocks; every
band is measured relative to it, so in white noise the statistics below are plain power ratios and in
coloured noise (a room's rumble, pink noise) the same after whitening: a loud low-frequency background
neither fires false strikes nor hides a strike in the quiet bands.

A strike is new energy. Per band, a frame's power counts as new when it is at least ``RISE`` (3 dB) above
the loudest power of that band 8..50 ms earlier; the frame's novelty is that new power, summed over the
bands that rose and taken relative to the background. A strike is a local maximum of the novelty whose
new power is at least ``threshold_db`` over the background -- the failed-impact filter: a recording with
none is a failed strike. An impact adds its energy within a few milliseconds, so it is new in every
band it excites, also on top of an earlier strike that still rings (a song). The ringing tail of a strike
never is: where its modes beat, a band's power swells slowly (over tens of ms) or back to a level it
had within the last 50 ms, so tails do not count as strikes however long they ring. Known limits, both
measured in tests/test_audio_impact.py: a slow beat (a few Hz) whose notch dips to the noise floor
climbs out of it as a genuinely new swell and is then and again reported as a weak extra strike (about
1 % of seconds-long bell-like tails); and a cluster of three or more near-equal, barely damped modes
within one 170 Hz band re-aligns into louder swells more often. The strike itself is always found.

Candidates closer than ``min_separation_s`` merge, the stronger kept. A strike's sample index is the
largest magnitude from 8 ms before its novelty peak to the end of that frame: the clip's alignment point.

``noise_floor_dbfs`` is the background RMS in dBFS (``20 log10(rms)``, full scale = amplitude 1). Given
as ``None`` it is estimated from the recording's quietest 10 % (so a recording should open with some
background, as a microphone window opened before the tool fires does); given (by ``caver calibrate``) it
sets the level while the recording still supplies the background's spectral shape. ``snr_db`` of a
strike is the whitened power of its peak frame above the background, over the background, in dB.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from caver_cli.errors import NoImpactError

if TYPE_CHECKING:
    from caver_cli.config import AudioConfig

FRAME_S = 0.0058
"""Analysis frame (256 samples at 44.1 kHz): ~64 independent bands, fine enough in time."""
HOP_S = 0.001
SUBSONIC_HZ = 20.0
"""Content below this (DC drift, building rumble) is removed before detection, as a microphone's
high-pass would; left in, the window's wide main lobe would carry it into the lowest bands."""
BLOCK_S = 0.010
"""Blocks the background is estimated from."""
QUIET_FRACTION = 0.10
"""Share of the quietest blocks taken as background."""
REFERENCE_GAP_S = 0.008
"""A frame is compared with the band powers at least this long before it (a frame plus the attack)."""
LOOKBACK_S = 0.050
"""...and at most this long before it (longer than the beat period of a tail's fast wobbles)."""
RISE = 2.0
"""A band's power must at least double (3 dB) over those 8..50 ms to count as new."""
MIN_POWER = 1e-14
"""-140 dBFS: the floor used where the background is digital silence."""


@dataclass(frozen=True)
class Strike:
    """One detected impact."""

    index: int
    """Sample of the peak magnitude (the clip's alignment point)."""
    time_s: float
    peak: float
    """Absolute amplitude at ``index`` (DC removed)."""
    snr_db: float
    """Whitened power of the peak frame above the background, over the background, in dB."""


@dataclass(frozen=True)
class Clip:
    """A peak-aligned, amplitude-normalised impact clip; the peak sits at sample ``pre``."""

    samples: np.ndarray
    """float32 (L,), peak magnitude 1."""
    padded: bool
    """True when the window ran past an edge of the recording and was filled with zeros."""
    pre: int


@dataclass(frozen=True)
class ImpactClip:
    """What one strike recording contributes to the store: the clip of its strongest strike and its MCEP."""

    clip: np.ndarray
    """float32 (L,) at ``cfg.sample_rate``, peak 1."""
    mcep: np.ndarray
    """float32 (T, order + 1)."""
    peak: float
    """The strike's absolute peak amplitude before normalisation (at ``cfg.sample_rate``)."""
    snr_db: float
    padded: bool
    time_s: float
    """Where the strike's peak lies in the recording."""
    n_strikes: int
    """How many strikes the recording held (more than one: a bounce or a background knock)."""


def estimate_noise_floor_dbfs(y: np.ndarray, sr: int) -> float:
    """Background RMS in dBFS: the mean power of the quietest 10 % of 10 ms blocks (DC removed)."""
    x = _centred(y)
    n = max(1, round(BLOCK_S * sr))
    blocks = max(1, x.size // n)
    power = np.mean(x[: blocks * n].reshape(blocks, -1) ** 2, axis=1)
    quiet = np.sort(power)[: max(1, math.ceil(QUIET_FRACTION * blocks))]
    return 10.0 * math.log10(max(float(quiet.mean()), MIN_POWER))


def detect_strikes(y: np.ndarray, sr: int, *, noise_floor_dbfs: float | None, threshold_db: float,
                   min_separation_s: float) -> list[Strike]:
    """Every strike in the mono signal ``y`` (see the module doc), in time order."""
    from scipy.signal import find_peaks

    from caver_cli.audio.io import validate_signal

    validate_signal(np.asarray(y), sr)
    x = _without_subsonic(y, sr)
    frame, hop = max(8, round(FRAME_S * sr)), max(1, round(HOP_S * sr))
    if x.size < frame:
        return []
    bands = _band_power(x, frame, hop)
    background = _background(bands, max(1, round(BLOCK_S * sr / hop)))
    if noise_floor_dbfs is not None:  # calibrated level, the recording's spectral shape
        measured = 10.0 ** (estimate_noise_floor_dbfs(x, sr) / 10.0)
        background *= 10.0 ** (noise_floor_dbfs / 10.0) / measured
    inverse = (1.0 / np.maximum(background, MIN_POWER)).astype(np.float32)
    gap = max(1, round(REFERENCE_GAP_S * sr / hop))
    reference = _reference(bands, gap, max(1, round(LOOKBACK_S * sr / hop)) - gap)
    rising = bands >= RISE * reference
    novelty = ((bands - reference) * rising) @ inverse / bands.shape[1]  # new power / background
    power = bands @ inverse / bands.shape[1]  # power / background (1 = background)

    peaks, _ = find_peaks(novelty, height=10.0 ** (threshold_db / 10.0))
    kept = _merge(peaks, novelty, round(min_separation_s * sr / hop))
    starts = [max(0, p - gap) * hop for p in kept]
    strikes = []
    for i, p in enumerate(kept):
        # the peak magnitude lies between the rise and the end of the peak frame, before the next strike
        hi = min(x.size, p * hop + frame + gap * hop, *starts[i + 1:i + 2])
        index = starts[i] + int(np.argmax(np.abs(x[starts[i]:hi])))
        snr = 10.0 * math.log10(max(float(power[p]) - 1.0, MIN_POWER))
        strikes.append(Strike(index=index, time_s=index / sr, peak=float(abs(x[index])), snr_db=snr))
    return strikes


def clip_window(sr: int, pre_s: float, post_s: float) -> tuple[int, int]:
    """``(pre, length)`` in samples: ``length = round((pre_s + post_s) * sr)``, the peak at index ``pre``."""
    pre = round(pre_s * sr)
    length = round((pre_s + post_s) * sr)
    if pre < 0 or length <= pre:
        raise ValueError(f"clip window pre={pre_s} s, post={post_s} s is empty at {sr} Hz")
    return pre, length


def extract_clip(y: np.ndarray, sr: int, peak_index: int, *, pre_s: float, post_s: float) -> Clip:
    """Cut the window around ``peak_index`` (zero-padded past the edges) and scale its peak to 1.

    Normalising per clip removes the strike's force and the microphone gain, so clip features
    describe timbre (paper section 3.2); a clip with no signal at all is returned unscaled (zeros).
    """
    y = np.asarray(y, dtype=np.float32)
    if not 0 <= peak_index < y.size:
        raise ValueError(f"peak index {peak_index} outside a signal of {y.size} samples")
    pre, length = clip_window(sr, pre_s, post_s)
    start = peak_index - pre
    lo, hi = max(start, 0), min(start + length, y.size)
    out = np.zeros(length, dtype=np.float32)
    out[lo - start:hi - start] = y[lo:hi]
    peak = float(np.max(np.abs(out)))
    if peak > 0:
        out /= peak
    return Clip(samples=out, padded=(lo != start or hi != start + length), pre=pre)


def process_recording(y: np.ndarray, sr: int, cfg: AudioConfig) -> ImpactClip:
    """One strike recording -> the clip and MCEP of its strongest strike (paper section 4).

    The signal is validated, resampled to ``cfg.sample_rate`` and its DC offset removed. Raises
    ``NoImpactError`` when no strike clears the detection threshold: the paper's failed-impact filter.
    """
    from caver_cli.audio.calibration import detection_levels
    from caver_cli.audio.features import mcep
    from caver_cli.audio.io import resample, validate_signal

    validate_signal(np.asarray(y), sr, source="recording")
    x = _centred(resample(y, sr, cfg.sample_rate))
    floor, threshold = detection_levels(cfg)
    strikes = detect_strikes(x, cfg.sample_rate, noise_floor_dbfs=floor, threshold_db=threshold,
                             min_separation_s=cfg.min_strike_separation_s)
    if not strikes:
        where = "estimated from the recording" if floor is None else f"{floor:.1f} dBFS"
        raise NoImpactError(f"failed impact: no strike rises {threshold:g} dB above the noise floor ({where})",
                            "Check the tool and microphone; if real strikes are missed, rerun `caver calibrate` "
                            "or lower audio.threshold_db")
    best = max(strikes, key=lambda s: s.peak)
    clip = extract_clip(x, cfg.sample_rate, best.index, pre_s=cfg.pre_peak_s, post_s=cfg.post_peak_s)
    return ImpactClip(clip=clip.samples, mcep=mcep(clip.samples, cfg.sample_rate, cfg), peak=best.peak,
                      snr_db=best.snr_db, padded=clip.padded, time_s=best.time_s, n_strikes=len(strikes))


def _centred(y: np.ndarray) -> np.ndarray:
    """float64 copy with the DC offset (the mean) removed."""
    x = np.asarray(y, dtype=np.float64)
    return x - x.mean()


def _without_subsonic(y: np.ndarray, sr: int) -> np.ndarray:
    """float64 ``y`` less its mean, high-passed at ``SUBSONIC_HZ``: drift and rumble are no impact."""
    from scipy.signal import butter, sosfilt, sosfilt_zi

    x = _centred(y)
    sos = butter(2, SUBSONIC_HZ, btype="highpass", fs=sr, output="sos")
    filtered, _ = sosfilt(sos, x, zi=sosfilt_zi(sos) * x[0])  # started settled: no step at sample 0
    return filtered


def _band_power(x: np.ndarray, frame: int, hop: int) -> np.ndarray:
    """Power spectrum of every frame, DC left out: float32 (frames, frame // 2).

    The 4-term Blackman-Harris window's -92 dB side lobes keep a loud tone's leakage out of distant,
    quiet bands; there, whitening would magnify its beating into false onsets.
    """
    from scipy.fft import rfft
    from scipy.signal.windows import blackmanharris

    frames = np.lib.stride_tricks.sliding_window_view(x, frame)[::hop]
    window = blackmanharris(frame, sym=False).astype(np.float32)
    spectrum = rfft(frames.astype(np.float32) * window, axis=1)[:, 1:]
    return (spectrum.real ** 2 + spectrum.imag ** 2).astype(np.float32)


def _background(bands: np.ndarray, per_block: int) -> np.ndarray:
    """Mean band powers of the quietest ``QUIET_FRACTION`` of blocks of ``per_block`` frames: (bands,)."""
    blocks = max(1, bands.shape[0] // per_block)
    block_power = bands[: blocks * per_block].reshape(blocks, -1, bands.shape[1]).mean(axis=1, dtype=np.float64)
    quiet = np.argsort(block_power.sum(axis=1))[: max(1, math.ceil(QUIET_FRACTION * blocks))]
    return block_power[quiet].mean(axis=0)


def _reference(bands: np.ndarray, gap: int, span: int) -> np.ndarray:
    """Per band, the loudest power ``gap .. gap + span - 1`` frames earlier (0 before the recording)."""
    from scipy.ndimage import maximum_filter1d

    trailing = maximum_filter1d(bands, size=span, axis=0, origin=(span - 1) // 2, mode="constant", cval=0.0)
    out = np.zeros_like(bands)
    out[gap:] = trailing[:-gap]
    return out


def _merge(frames: np.ndarray, strength: np.ndarray, min_gap: int) -> list[int]:
    """Keep the strongest candidates, dropping any closer than ``min_gap`` frames to a kept one."""
    kept: list[int] = []
    for f in sorted(frames.tolist(), key=lambda f: -strength[f]):
        if all(abs(f - k) >= min_gap for k in kept):
            kept.append(f)
    return sorted(kept)
