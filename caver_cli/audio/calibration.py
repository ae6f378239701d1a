"""The strike detection levels: from ``caver calibrate``'s calibration file when the config names one,
otherwise from the ``audio:`` config keys.

The calibration file is YAML; this module reads (and ``calibration_section`` builds) its ``audio:``
mapping, and ignores any other top-level section (other calibration stages own those)::

    audio:
      noise_floor_dbfs: -58.3   # background RMS of the room, dBFS (20 log10 rms, full scale = 1)
      threshold_db: 9.0         # a strike's peak 2.5 ms power must exceed the floor by this (dB)

Both keys are required numbers; ``threshold_db`` must be positive and the floor at most 0 dBFS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from caver_cli.errors import ConfigError
from caver_cli.typed import build

if TYPE_CHECKING:
    from caver_cli.config import AudioConfig


@dataclass(frozen=True)
class AudioCalibration:
    """The ``audio:`` mapping of a calibration file."""

    noise_floor_dbfs: float
    threshold_db: float


def detection_levels(cfg: AudioConfig) -> tuple[float | None, float]:
    """``(noise_floor_dbfs, threshold_db)`` for strike detection; a floor of None means estimate it per
    recording. A calibration file (``cfg.calibration``) takes precedence over the config keys."""
    if cfg.calibration is not None:
        levels = read_calibration(cfg.calibration)
        return levels.noise_floor_dbfs, levels.threshold_db
    _check_levels(cfg.noise_floor_dbfs, cfg.threshold_db, "config audio section")
    return cfg.noise_floor_dbfs, cfg.threshold_db


def read_calibration(path: str | Path) -> AudioCalibration:
    """The ``audio:`` levels of a calibration file, with errors naming the file and the key."""
    from caver_cli.config import read_yaml

    path = Path(path)
    data = read_yaml(path)
    if not isinstance(data, dict) or "audio" not in data:
        raise ConfigError(f"{path}: a calibration file needs an 'audio:' mapping",
                          "Rerun `caver calibrate`, or set audio.calibration to null")
    levels = build(AudioCalibration, data["audio"], where="audio", source=str(path))
    _check_levels(levels.noise_floor_dbfs, levels.threshold_db, str(path))
    return levels


def calibration_section(noise_floor_dbfs: float, threshold_db: float) -> dict[str, Any]:
    """The ``audio:`` mapping ``caver calibrate`` writes (checked like a file read back)."""
    _check_levels(noise_floor_dbfs, threshold_db, "calibration")
    return {"audio": {"noise_floor_dbfs": float(noise_floor_dbfs), "threshold_db": float(threshold_db)}}


def _check_levels(noise_floor_dbfs: float | None, threshold_db: float, source: str) -> None:
    if not (math.isfinite(threshold_db) and threshold_db > 0):
        raise ConfigError(f"{source}: threshold_db must be a positive number of dB, got {threshold_db}",
                          "A strike has to rise above the noise floor; typical values are 6-20")
    if noise_floor_dbfs is not None and not (math.isfinite(noise_floor_dbfs) and noise_floor_dbfs <= 0):
        raise ConfigError(f"{source}: noise_floor_dbfs must be a level at most 0 dBFS, got {noise_floor_dbfs}",
                          "Use null to estimate the floor from each recording")
