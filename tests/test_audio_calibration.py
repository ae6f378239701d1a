"""Where the detection levels come from: a calibration file's audio: mapping, else the config."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import yaml

from caver_cli.audio.calibration import calibration_section, detection_levels, read_calibration
from caver_cli.errors import ConfigError, NoImpactError


@pytest.fixture(scope="module")
def audio_cfg():
    """The default ``audio:`` section of configs/default.yaml."""
    from caver_cli.config import load_config

    return load_config().audio


def write(path, data) -> str:
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return str(path)


def test_without_calibration_the_config_keys_apply(audio_cfg):
    assert detection_levels(audio_cfg) == (None, 6.0)  # configs/default.yaml: estimate the floor per recording
    assert detection_levels(replace(audio_cfg, noise_floor_dbfs=-55.0, threshold_db=12.0)) == (-55.0, 12.0)


def test_a_calibration_file_replaces_the_config_keys(tmp_path, audio_cfg):
    path = write(tmp_path / "calibration.yaml",
                 {**calibration_section(-58.5, 9.0), "robot": {"tool_offset_m": 0.01}})
    assert read_calibration(path).noise_floor_dbfs == -58.5
    assert detection_levels(replace(audio_cfg, calibration=path)) == (-58.5, 9.0)


def test_the_calibrated_level_decides_a_failed_impact(tmp_path, audio_cfg):
    from caver_cli.audio.impact import process_recording

    rng = np.random.default_rng(0)
    sr = 44100
    t = np.arange(sr // 4) / sr
    y = rng.standard_normal(sr // 2) * 1e-3  # -60 dBFS background
    y[sr // 4:] += 0.02 * np.exp(-40 * t) * np.sin(2 * np.pi * 1500 * t)  # ~20 dB above it
    quiet = write(tmp_path / "quiet.yaml", calibration_section(-60.0, 6.0))
    loud = write(tmp_path / "loud.yaml", calibration_section(-30.0, 6.0))
    assert process_recording(y, sr, replace(audio_cfg, calibration=quiet)).n_strikes == 1
    with pytest.raises(NoImpactError, match="-30.0 dBFS"):
        process_recording(y, sr, replace(audio_cfg, calibration=loud))


@pytest.mark.parametrize(("content", "match"), [
    ("audio: [1, 2\n", "invalid YAML"),
    ({"robot": {}}, "needs an 'audio:' mapping"),
    ("- 1\n- 2\n", "needs an 'audio:' mapping"),
    ({"audio": {"threshold_db": 9.0}}, "missing key 'audio.noise_floor_dbfs'"),
    ({"audio": {"noise_floor_dbfs": "quiet", "threshold_db": 9.0}}, "must be a number"),
    ({"audio": {"noise_floor_dbfs": -50.0, "threshold_db": 9.0, "gain": 2}}, "unknown key 'audio.gain'"),
    ({"audio": {"noise_floor_dbfs": -50.0, "threshold_db": 0.0}}, "threshold_db must be a positive"),
    ({"audio": {"noise_floor_dbfs": 3.0, "threshold_db": 9.0}}, "at most 0 dBFS"),
])
def test_bad_calibration_files_are_config_errors_naming_the_file(tmp_path, audio_cfg, content, match):
    path = write(tmp_path / "calibration.yaml", content)
    with pytest.raises(ConfigError, match=match) as info:
        detection_levels(replace(audio_cfg, calibration=path))
    assert "calibration.yaml" in info.value.message


def test_a_missing_calibration_file_is_a_config_error(tmp_path, audio_cfg):
    with pytest.raises(ConfigError, match="file not found"):
        detection_levels(replace(audio_cfg, calibration=str(tmp_path / "none.yaml")))


def test_bad_config_levels_are_config_errors(audio_cfg):
    with pytest.raises(ConfigError, match="threshold_db"):
        detection_levels(replace(audio_cfg, threshold_db=-1.0))
    with pytest.raises(ConfigError, match="noise_floor_dbfs"):
        detection_levels(replace(audio_cfg, noise_floor_dbfs=float("nan")))
    with pytest.raises(ConfigError):
        calibration_section(-40.0, float("inf"))
