"""The microphone chain: levels, distance, noise at the configured SNR, onset, room, distractors."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from caver_cli.config import load_config
from caver_cli.errors import ConfigError
from caver_cli.sim.acoustics import Excitation, Microphone, ModalAcoustics, SoundSource, load_materials
from caver_cli.sim.microphone import REFERENCE_PEAK_DBFS, REFERENCE_WINDOW_S, reference_level
from caver_cli.sim.modal import CylindricalShell

SR = 44100


@pytest.fixture(scope="module")
def sim():
    return load_config().sim


@pytest.fixture(scope="module")
def mug():
    ceramic = load_materials()["ceramic"]
    return ModalAcoustics(CylindricalShell((0.04, 0.1), ceramic, thickness=0.004), ceramic, model="shell", label="")


def steady_strike(mug) -> np.ndarray:
    tool = replace(Excitation.impact_tool(), speed_jitter=0.0, position_jitter_m=0.0)
    return mug.strike(np.array([0.04, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), excitation=tool,
                      rng=np.random.default_rng(0), duration_s=0.5)


def at_distance(mic: Microphone, metres: float) -> np.ndarray:
    return mic.position + np.array([0.0, 0.0, -metres])


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.asarray(x, float) ** 2)))


def test_no_source_records_only_noise_at_the_configured_level(sim):
    mic = Microphone(sim)
    y = mic.record([], duration_s=0.5, rng=np.random.default_rng(1))
    assert y.dtype == np.float32 and y.shape == (SR // 2,)
    expected = reference_level().rms * mic.gain * 10 ** (-sim.snr_db / 20)
    assert rms(y) == pytest.approx(expected, rel=0.05)


def test_the_snr_is_that_of_a_typical_strike_over_the_noise(sim, mug):
    for snr in (20.0, 35.0):
        mic = Microphone(replace(sim, snr_db=snr, room_rt60_s=0.01))
        dry = steady_strike(mug)
        y = mic.record([SoundSource(dry, at_distance(mic, 1.0), 0.1)], duration_s=0.6, rng=np.random.default_rng(2))
        noise = mic.record([], duration_s=0.6, rng=np.random.default_rng(3))
        peak = int(np.argmax(np.abs(y)))
        window = y[peak:peak + round(REFERENCE_WINDOW_S * SR)]
        measured = 20 * np.log10(rms(window) / rms(noise))
        assert measured == pytest.approx(snr, abs=1.0)
        assert 20 * np.log10(np.abs(y).max()) == pytest.approx(REFERENCE_PEAK_DBFS, abs=1.0)


def test_sound_falls_off_with_distance_and_arrives_late(sim, mug):
    mic = Microphone(replace(sim, snr_db=120.0))
    dry = steady_strike(mug)
    near = mic.record([SoundSource(dry, at_distance(mic, 0.5), 0.1)], duration_s=0.5, rng=np.random.default_rng(4))
    far = mic.record([SoundSource(dry, at_distance(mic, 2.0), 0.1)], duration_s=0.5, rng=np.random.default_rng(4))
    assert np.abs(near).max() / np.abs(far).max() == pytest.approx(4.0, rel=0.15)  # 1/r, plus the room
    onset = round((0.1 + 0.5 / 343.0) * SR)
    assert np.abs(near[:onset - 1]).max() < 1e-4 * np.abs(near).max()   # silence before the strike
    assert np.abs(near[onset:onset + 50]).max() > 0.05 * np.abs(near).max()
    late = round((2.0 - 0.5) / 343.0 * SR)
    assert np.argmax(np.abs(far) > 0.01 * np.abs(far).max()) >= onset + late - 2


def test_the_room_adds_a_tail_that_decays_with_rt60(sim, mug):
    dry = steady_strike(mug)[:200]  # a click: what remains after it is the room
    lengths = {}
    for rt60 in (0.05, 0.3):
        mic = Microphone(replace(sim, snr_db=150.0, room_rt60_s=rt60))
        y = mic.record([SoundSource(dry, at_distance(mic, 1.0), 0.05)], duration_s=0.6, rng=np.random.default_rng(5))
        tail = y[round(0.06 * SR):].astype(float)
        lengths[rt60] = np.count_nonzero(np.abs(tail) > 1e-3 * np.abs(y).max())
    assert lengths[0.3] > 3 * lengths[0.05]


def test_distractors_arrive_only_when_asked(sim):
    quiet = Microphone(sim).record([], duration_s=2.0, rng=np.random.default_rng(6))
    busy = Microphone(replace(sim, distractor_rate_hz=5.0)).record([], duration_s=2.0, rng=np.random.default_rng(6))
    assert np.abs(busy).max() > 10 * np.abs(quiet).max()
    assert np.abs(busy).max() < 10 ** (REFERENCE_PEAK_DBFS / 20)  # quieter than a typical strike


def test_recordings_are_deterministic_and_clip_like_an_adc(sim, mug):
    mic = Microphone(sim)
    source = SoundSource(steady_strike(mug) * 1000.0, at_distance(mic, 1.0), 0.1)  # absurdly loud
    a = mic.record([source], duration_s=0.5, rng=np.random.default_rng(7))
    b = mic.record([source], duration_s=0.5, rng=np.random.default_rng(7))
    assert np.array_equal(a, b)
    assert np.abs(a).max() == pytest.approx(1.0)


def test_bad_microphone_settings_are_config_errors(sim):
    with pytest.raises(ConfigError, match="room_rt60_s"):
        Microphone(replace(sim, room_rt60_s=0.0))
    with pytest.raises(ConfigError, match="distractor_rate_hz"):
        Microphone(replace(sim, distractor_rate_hz=-1.0))
