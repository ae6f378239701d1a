"""``caver audio inspect`` as a user runs it: table, JSON, PNG, one-line errors."""

from __future__ import annotations

import json

import numpy as np
import soundfile as sf
import yaml

from tests.conftest import run_caver
from tests.test_audio_impact import SR, recording


def song(tmp_path):
    rng = np.random.default_rng(0)
    y, peaks = recording(rng, [0.1, 0.18, 0.5], [25.0, 25.0, 25.0], 1e-3, 1.0)
    path = tmp_path / "song.wav"
    sf.write(path, np.stack([y, y], axis=1), SR, subtype="FLOAT")  # stereo: mixed down
    return path, [p / SR for p in peaks]


def test_inspect_prints_the_strikes_and_writes_a_png(tmp_path):
    path, _ = song(tmp_path)
    png = tmp_path / "plots" / "song.png"
    proc = run_caver("audio", "inspect", str(path), "-o", str(png), check=True)
    assert "3 strike(s)" in proc.stdout and "mixed down" in proc.stdout
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


def test_inspect_json_is_one_document_with_the_strikes(tmp_path):
    path, peaks = song(tmp_path)
    report = json.loads(run_caver("audio", "inspect", str(path), "--json", check=True).stdout)
    assert report["mixed_down"] and report["noise_floor_source"] == "estimated"
    times = [s["time_s"] for s in report["strikes"]]
    assert np.allclose(times, peaks, atol=0.002)
    assert all(s["snr_db"] > 20 for s in report["strikes"])


def test_inspect_uses_the_calibration_and_reports_a_failed_impact(tmp_path):
    path, _ = song(tmp_path)
    calibration = tmp_path / "calibration.yaml"
    calibration.write_text(yaml.safe_dump({"audio": {"noise_floor_dbfs": -20.0, "threshold_db": 6.0}}))
    proc = run_caver("--set", f"audio.calibration={calibration}", "audio", "inspect", str(path), check=True)
    assert "failed impact" in proc.stdout and "(calibration)" in proc.stdout


def test_inspect_errors_are_one_line_exit_2(tmp_path):
    proc = run_caver("audio", "inspect", str(tmp_path / "missing.wav"))
    assert proc.returncode == 2 and "no such audio file" in proc.stderr
    assert proc.stderr.strip().count("\n") == 0
    silent = tmp_path / "silent.wav"
    sf.write(silent, np.zeros(1000, np.float32), SR)
    proc = run_caver("audio", "inspect", str(silent))
    assert proc.returncode == 2 and "all zeros" in proc.stderr and str(silent) in proc.stderr


def test_the_waveform_envelope_keeps_every_peak_at_its_height():
    from caver_cli.audio.report import waveform_envelope

    y = np.random.default_rng(0).normal(scale=1e-3, size=441_000).astype(np.float32)
    y[123_457] = 0.099  # one strike's peak among ten seconds of noise
    starts, low, high = waveform_envelope(y, bins=1000)
    assert len(starts) == 1000 and starts[0] == 0 and high.max() == np.float32(0.099) and low.min() == y.min()
    short = np.array([0.5, -0.25, 0.75])
    assert [a.tolist() for a in waveform_envelope(short)] == [[0, 1, 2], [0.5, -0.25, 0.75], [0.5, -0.25, 0.75]]
