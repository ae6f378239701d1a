"""The recorded acoustic model: a part that sounds like a folder of real recordings.

A part with ``acoustic: {model: recorded, folder: path/to/wavs}`` answers each strike with one of the
folder's recordings, chosen by the strike's ``rng``, resampled to 44.1 kHz and scaled so the folder's
median peak equals the typical strike's (plus ``gain_db``); the microphone then adds distance, room and
noise like for any other source. ObjectFolder Real's ``audio/<object>/`` folders can be used as they are.
The folder is checked when the scene loads; files are read at the first strike and kept.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from caver_cli.errors import AudioError, SceneError
from caver_cli.sim.acoustics import PartAcoustics
from caver_cli.sim.excitation import Excitation
from caver_cli.sim.materials import Material
from caver_cli.sim.synthesis import SAMPLE_RATE

AUDIO_SUFFIXES = (".wav", ".flac", ".ogg")


class RecordedAcoustics(PartAcoustics):
    """A part whose strikes are real recordings (see the module docstring)."""

    model = "recorded"

    def __init__(self, files: list[Path], material: Material, *, label: str, gain_db: float, where: str) -> None:
        self.files = files
        self.material = material
        self.label = label
        self.gain_db = gain_db
        self.where = where
        self._clips: list[np.ndarray] | None = None

    @classmethod
    def from_spec(cls, spec: dict[str, Any], material: Material, *, label: str, where: str,
                  base_dir: Path | None) -> RecordedAcoustics:
        import soundfile as sf

        folder = spec["folder"]
        if not isinstance(folder, str) or not folder:
            raise SceneError(f"{where}: acoustic 'folder' must be a path, got {folder!r}")
        path = Path(folder).expanduser()
        if not path.is_absolute():
            path = (base_dir or Path.cwd()) / path
        if not path.is_dir():
            raise SceneError(f"{where}: recording folder {path} does not exist",
                             "Relative folders are resolved against the scene file's directory")
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in AUDIO_SUFFIXES)
        if not files:
            raise SceneError(f"{where}: no {'/'.join(AUDIO_SUFFIXES)} files in {path}")
        for file in files:
            try:
                sf.info(str(file))
            except (RuntimeError, sf.LibsndfileError) as exc:
                raise SceneError(f"{where}: {file} is not a readable audio file ({exc})") from exc
        gain = spec.get("gain_db", 0.0)
        if isinstance(gain, bool) or not isinstance(gain, (int, float)):
            raise SceneError(f"{where}: acoustic 'gain_db' must be a number, got {gain!r}")
        return cls(files, material, label=label, gain_db=float(gain), where=where)

    def strike(self, hit_local: np.ndarray, normal_local: np.ndarray, *, excitation: Excitation,
               rng: np.random.Generator, duration_s: float | None = None) -> np.ndarray:
        """One of the recordings (chosen by ``rng``), its level varied like the striker's force."""
        clips = self._load()
        clip = clips[int(rng.integers(len(clips)))]
        level = float(np.exp(excitation.speed_jitter * rng.standard_normal()))
        out = clip * level
        if duration_s is not None:
            n = max(0, round(duration_s * SAMPLE_RATE))
            out = np.pad(out, (0, max(0, n - out.size)))[:n]
        return out.astype(np.float32)

    def _load(self) -> list[np.ndarray]:
        if self._clips is None:
            from caver_cli.audio.io import read_audio, resample
            from caver_cli.sim.microphone import reference_level

            clips = []
            for file in self.files:
                try:
                    audio = read_audio(file)
                except AudioError as exc:
                    raise SceneError(f"{self.where}: {exc.message}", exc.hint) from exc
                clips.append(resample(audio.y, audio.sr, SAMPLE_RATE).astype(np.float64))
            median_peak = float(np.median([np.max(np.abs(c)) for c in clips]))
            scale = reference_level().peak * 10.0 ** (self.gain_db / 20.0) / median_peak
            self._clips = [c * scale for c in clips]
        return self._clips
