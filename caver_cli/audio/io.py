"""Reading recordings and checking that a signal can be analysed at all.

Every problem a user can cause (a missing or unreadable file, an empty file, NaN or infinite samples,
digital silence, a rate too low for the 22.05 kHz analysis) raises ``AudioError`` naming the file and
the problem. Resampling is delegated to soxr through librosa (the same resampler ``librosa.load`` uses,
so our features match tools built on librosa, such as pymcd, sample for sample).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from caver_cli.errors import AudioError

MIN_SAMPLE_RATE = 16_000
"""Below this the 22.05 kHz MCEP analysis would see an empty upper band; such files are refused."""

RESAMPLER = "soxr_hq"
"""librosa's default resampler (soxr, high quality): what ``librosa.load(sr=...)`` applies."""


@dataclass(frozen=True)
class AudioFile:
    """A recording as read from disk: mono float32 samples at the file's own rate."""

    y: np.ndarray
    sr: int
    mixed_down: bool
    """True when the file had several channels and ``y`` is their mean (the store records this)."""
    path: Path


def read_audio(path: str | Path) -> AudioFile:
    """Read any file libsndfile understands (WAV, FLAC, OGG, ...), mixing multi-channel audio down to mono."""
    import soundfile as sf

    path = Path(path)
    if path.is_dir():
        raise AudioError(f"{path} is a folder, not an audio file", "Pass a recording inside it")
    if path.exists() and not path.is_file():
        raise AudioError(f"{path} is not a regular file, so not a recording", "Pass a WAV, FLAC or OGG file")
    if not path.is_file():
        raise AudioError(f"{path}: no such audio file", "Check the path")
    try:
        data, sr = sf.read(str(path), dtype="float32", always_2d=True)
    except (sf.LibsndfileError, RuntimeError, TypeError, ValueError) as exc:
        raise AudioError(f"{path}: not a readable audio file ({exc})",
                         "Pass a WAV/FLAC/OGG file that soundfile can open") from exc
    mixed_down = data.shape[1] > 1
    y = data.mean(axis=1, dtype=np.float32) if mixed_down else data[:, 0]
    validate_signal(y, int(sr), source=str(path))
    return AudioFile(y=np.ascontiguousarray(y), sr=int(sr), mixed_down=mixed_down, path=path)


def load_audio(path: str | Path) -> tuple[np.ndarray, int]:
    """``(y, sr)``: float32 mono samples at the file's native rate, validated (see ``read_audio``)."""
    audio = read_audio(path)
    return audio.y, audio.sr


def validate_signal(y: np.ndarray, sr: int, *, source: str = "signal") -> None:
    """Refuse a signal that no analysis can use; ``source`` names it in the message (a file or a stage)."""
    y = np.asarray(y)
    if y.ndim != 1:
        raise AudioError(f"{source}: expected a mono signal (1-D), got shape {y.shape}",
                         "Mix the channels down first (read_audio does this for files)")
    if y.size == 0:
        raise AudioError(f"{source}: the recording is empty (0 samples)", "Record or pass a non-empty file")
    if not np.all(np.isfinite(y)):
        bad = int(np.count_nonzero(~np.isfinite(y)))
        raise AudioError(f"{source}: {bad} sample(s) are NaN or infinite",
                         "The recording is corrupt; re-record or re-export it")
    if not np.any(y):
        raise AudioError(f"{source}: the signal is all zeros (digital silence)",
                         "Check that the microphone is connected and unmuted")
    if sr < MIN_SAMPLE_RATE:
        raise AudioError(f"{source}: sample rate {sr} Hz is below the minimum {MIN_SAMPLE_RATE} Hz",
                         "Record at 44.1 kHz (or at least 16 kHz)")


def resample(y: np.ndarray, sr_from: int, sr_to: int) -> np.ndarray:
    """``y`` at ``sr_to``: soxr high quality, length ``ceil(len(y) * sr_to / sr_from)`` (librosa's rule)."""
    y = np.asarray(y, dtype=np.float32)
    if sr_from == sr_to:
        return y
    import librosa

    return np.ascontiguousarray(librosa.resample(y, orig_sr=sr_from, target_sr=sr_to, res_type=RESAMPLER),
                                dtype=np.float32)
