"""Reading recordings: formats, mixing down, and one clear error per unusable file."""

from __future__ import annotations

import numpy as np
import pytest
import soundfile as sf

from caver_cli.audio.io import AudioFile, load_audio, read_audio, resample
from caver_cli.errors import AudioError

SR = 44100


def tone(n: int = 4410, sr: int = SR, f: float = 1000.0) -> np.ndarray:
    return (0.5 * np.sin(2 * np.pi * f * np.arange(n) / sr)).astype(np.float32)


def test_reads_mono_wav_at_its_own_rate(tmp_path):
    path = tmp_path / "a.wav"
    sf.write(path, tone(sr=48000), 48000, subtype="PCM_16")
    audio = read_audio(path)
    assert isinstance(audio, AudioFile) and audio.sr == 48000 and not audio.mixed_down
    assert audio.y.dtype == np.float32 and audio.y.shape == (4410,) and audio.path == path
    np.testing.assert_allclose(audio.y, tone(sr=48000), atol=1e-4)
    y, sr = load_audio(path)
    assert sr == 48000 and np.array_equal(y, audio.y)


def test_stereo_is_mixed_down_and_says_so(tmp_path):
    path = tmp_path / "st.flac"
    left, right = tone(), tone(f=3000.0)
    sf.write(path, np.stack([left, right], axis=1), SR)
    audio = read_audio(path)
    assert audio.mixed_down and audio.y.ndim == 1
    np.testing.assert_allclose(audio.y, (left + right) / 2, atol=1e-4)


def _write_float(path, data, sr=SR):
    sf.write(path, data, sr, subtype="FLOAT")
    return path


def _write_bytes(path, data: bytes):
    path.write_bytes(data)
    return path


@pytest.mark.parametrize(("make", "match"), [
    (lambda p: p / "missing.wav", "no such audio file"),
    (lambda p: _write_bytes(p / "notes.wav", b"not audio"), "not a readable audio file"),
    (lambda p: _write_bytes(p / "zero.wav", b""), "not a readable audio file"),
    (lambda p: _write_float(p / "empty.wav", np.zeros(0, np.float32)), "empty"),
    (lambda p: _write_float(p / "nan.wav", np.array([0.1, np.nan, 0.2] * 100, np.float32)), "NaN or infinite"),
    (lambda p: _write_float(p / "inf.wav", np.array([0.1, np.inf] * 100, np.float32)), "NaN or infinite"),
    (lambda p: _write_float(p / "silent.wav", np.zeros(1000, np.float32)), "all zeros"),
    (lambda p: _write_float(p / "phone.wav", tone(sr=8000), sr=8000), "8000 Hz is below the minimum 16000"),
])
def test_every_unusable_file_is_one_audio_error_naming_it(tmp_path, make, match):
    path = make(tmp_path)
    with pytest.raises(AudioError, match=match) as info:
        load_audio(path)
    assert str(path) in info.value.message and info.value.hint


def test_a_directory_is_not_an_audio_file(tmp_path):
    with pytest.raises(AudioError, match="is a folder, not an audio file"):
        load_audio(tmp_path)


def test_resample_keeps_the_signal_and_follows_librosas_length_rule():
    y = tone(n=4851)
    down = resample(y, SR, 22050)
    assert down.dtype == np.float32 and down.shape == (2426,)  # ceil(4851 / 2)
    np.testing.assert_allclose(np.abs(down[200:-200]).max(), 0.5, rtol=0.01)
    assert resample(y, SR, SR) is not None and np.array_equal(resample(y, SR, SR), y)
    up = resample(tone(n=1600, sr=16000), 16000, SR)
    assert up.shape == (4410,)
    # the 1 kHz tone is still 1 kHz: its spectrum peaks there
    spectrum = np.abs(np.fft.rfft(up))
    assert abs(np.argmax(spectrum) * SR / up.size - 1000) < 15
