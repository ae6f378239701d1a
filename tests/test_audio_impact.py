"""Strike detection, peak-aligned clips and the failed-impact filter, on synthetic impacts in noise.

A synthetic strike is a sum of exponentially decaying modes; its SNR is defined as the detector's is:
peak power over a 5.8 ms window, over the noise power.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from caver_cli.audio.impact import (
    Strike,
    detect_strikes,
    estimate_noise_floor_dbfs,
    extract_clip,
    process_recording,
)
from caver_cli.errors import AudioError, NoImpactError

SR = 44100
WINDOW = round(0.0058 * SR)


@pytest.fixture(scope="module")
def audio_cfg():
    """The default ``audio:`` section of configs/default.yaml."""
    from caver_cli.config import load_config

    return load_config().audio


def modes(rng: np.random.Generator, n: int, *, decay=(30.0, 150.0), count=(2, 6)) -> np.ndarray:
    """An impact of ``n`` samples: decaying modes with random frequencies, amplitudes and phases."""
    t = np.arange(n) / SR
    y = np.zeros(n)
    for _ in range(rng.integers(*count)):
        y += (rng.uniform(0.2, 1) * np.exp(-rng.uniform(*decay) * t)
              * np.sin(2 * np.pi * rng.uniform(150, 9000) * t + rng.uniform(0, 2 * np.pi)))
    return y


def at_snr(strike: np.ndarray, snr_db: float, sigma: float) -> np.ndarray:
    """Scale a clean strike so its peak 5.8 ms power is ``snr_db`` over noise of std ``sigma``."""
    peak_power = np.convolve(strike ** 2, np.ones(WINDOW) / WINDOW, "valid").max()
    return strike * np.sqrt(10 ** (snr_db / 10) * sigma ** 2 / peak_power)


def recording(rng, onsets_s, snrs_db, sigma, length_s, **mode_kw):
    """Noise with strikes added at ``onsets_s``; returns the signal and each strike's true peak sample."""
    n = round(length_s * SR)
    y = rng.standard_normal(n) * sigma
    peaks = []
    for onset, snr in zip(onsets_s, snrs_db):
        i = round(onset * SR)
        strike = at_snr(modes(rng, n - i, **mode_kw), snr, sigma)
        y[i:] += strike
        peaks.append(i + int(np.argmax(np.abs(strike))))
    return y.astype(np.float32), peaks


def detect(y, threshold_db=6.0, floor=None, separation=0.05) -> list[Strike]:
    return detect_strikes(y, SR, noise_floor_dbfs=floor, threshold_db=threshold_db, min_separation_s=separation)


def assert_found(strikes: list[Strike], y: np.ndarray, peaks: list[int]) -> None:
    """One detection per strike, each on the strike's peak (or on an equally large neighbouring one)."""
    assert len(strikes) == len(peaks), ([s.time_s for s in strikes], [p / SR for p in peaks])
    for s, p in zip(strikes, peaks):
        assert abs(s.index - p) <= 0.002 * SR or abs(y[s.index]) >= 0.9 * abs(y[p]), (s, p)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), count=st.integers(1, 6),
       gaps=st.lists(st.floats(0.08, 0.4), min_size=6, max_size=6), snr_db=st.floats(10, 40),
       sigma_db=st.floats(-80, -20))
def test_finds_every_strike_at_10_db_snr_or_more(seed, count, gaps, snr_db, sigma_db):
    """Strikes 80..400 ms apart, 10..40 dB SNR (each within 2 dB of the recording's level)."""
    rng = np.random.default_rng(seed)
    onsets = 0.1 + np.concatenate([[0.0], np.cumsum(gaps[:count - 1])])
    snrs = snr_db + rng.uniform(-2, 2, count).clip(10 - snr_db, None)
    y, peaks = recording(rng, onsets, snrs, 10 ** (sigma_db / 20), onsets[-1] + 0.3)
    strikes = detect(y)
    assert_found(strikes, y, peaks)
    assert all(s.snr_db > 6.0 for s in strikes)


def test_strikes_80_ms_apart_at_10_db_separate():
    rng = np.random.default_rng(3)
    onsets = 0.1 + 0.08 * np.arange(8)
    y, peaks = recording(rng, onsets, [10.0] * 8, 1e-3, 1.0)
    strikes = detect(y)
    assert_found(strikes, y, peaks)
    # the Hann-weighted frame and the earlier strikes' tails read a little above the nominal 10 dB
    assert all(9.0 < s.snr_db < 14.0 for s in strikes), [s.snr_db for s in strikes]


def noise(kind: str, n: int, rng: np.random.Generator) -> np.ndarray:
    if kind == "white":
        return rng.standard_normal(n)
    if kind == "laplace":
        return rng.laplace(size=n)
    if kind == "lowpass":  # one-pole low-pass: most power below ~350 Hz
        from scipy.signal import lfilter

        return lfilter([1.0], [1.0, -0.95], rng.standard_normal(n))
    spectrum = np.fft.rfft(rng.standard_normal(n))  # pink: power falls as 1/f
    f = np.fft.rfftfreq(n, 1 / SR)
    f[0] = f[1]
    return np.fft.irfft(spectrum / np.sqrt(f), n)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), kind=st.sampled_from(["white", "laplace", "lowpass", "pink"]),
       length_s=st.floats(0.05, 5.0), level_db=st.floats(-90, -10))
def test_no_strike_in_pure_noise(seed, kind, length_s, level_db):
    rng = np.random.default_rng(seed)
    w = noise(kind, round(length_s * SR), rng)
    y = (w / w.std() * 10 ** (level_db / 20)).astype(np.float32)
    assert detect(y) == []


def test_long_beating_tails_are_one_strike():
    """Bells and bowls ring for seconds in split mode pairs that beat at 1..60 Hz: one strike, bar a few.

    A slow beat whose notch dips to the noise floor can climb out of it as a weak "new" swell (see the
    impact module's known limits); measured here on 80 tails: at most 5 % report an extra strike, and
    the real strike is always the first one found.
    """
    extra = 0
    for seed in range(80):
        rng = np.random.default_rng(seed)
        n = round(rng.uniform(0.8, 3.0) * SR)
        start = round(0.12 * n)
        t = np.arange(n - start) / SR
        ring = np.zeros(n - start)
        for f in [rng.uniform(300, 1500), rng.uniform(2500, 8000)][:rng.integers(1, 3)]:
            df, d, a = rng.uniform(1, 60), rng.uniform(0.3, 5), rng.uniform(0.5, 1)
            ring += np.exp(-d * t) * (np.sin(2 * np.pi * f * t)
                                      + a * np.sin(2 * np.pi * (f + df) * t + rng.uniform(0, 2 * np.pi)))
        y = rng.standard_normal(n) * 1e-4
        y[start:] += at_snr(ring, rng.uniform(20, 60), 1e-4)
        strikes = detect(y.astype(np.float32))
        # a pair that starts out of phase peaks later, as its modes come into phase
        assert strikes and start <= strikes[0].index < start + 0.03 * SR, (seed, strikes)
        extra += len(strikes) - 1
    assert extra <= 4


def test_a_tune_on_ringing_bars_finds_every_note():
    """Notes 150 ms apart on bars that ring for a second: each strike adds new energy on the last one."""
    rng = np.random.default_rng(4)
    n = round(1.6 * SR)
    y = rng.standard_normal(n) * 1e-3
    starts = [round((0.1 + 0.15 * k) * SR) for k in range(8)]
    for i in starts:
        t = np.arange(n - i) / SR
        f = rng.uniform(400, 2000)
        note = np.exp(-rng.uniform(3, 8) * t) * (np.sin(2 * np.pi * f * t)
                                                 + 0.3 * np.sin(2 * np.pi * 3.9 * f * t) * np.exp(-30 * t))
        y[i:] += at_snr(note, 30, 1e-3)
    strikes = detect(y.astype(np.float32))
    assert len(strikes) == 8
    assert np.all(np.abs(np.array([s.index for s in strikes]) - starts) < 0.01 * SR)


def test_strikes_closer_than_the_separation_merge_into_the_stronger():
    rng = np.random.default_rng(5)
    y, peaks = recording(rng, [0.1, 0.13], [20.0, 30.0], 1e-3, 0.5)
    strikes = detect(y, separation=0.05)
    assert len(strikes) == 1 and abs(strikes[0].index - peaks[1]) < 0.005 * SR
    assert len(detect(y, separation=0.02)) == 2


def test_threshold_is_the_failed_impact_filter():
    rng = np.random.default_rng(6)
    y, _ = recording(rng, [0.2], [15.0], 1e-3, 0.6)
    assert len(detect(y, threshold_db=10.0)) == 1
    assert detect(y, threshold_db=20.0) == []


def test_a_given_noise_floor_replaces_the_estimate():
    rng = np.random.default_rng(7)
    y, _ = recording(rng, [0.2], [20.0], 1e-3, 0.6)
    estimated = estimate_noise_floor_dbfs(y, SR)
    assert estimated == pytest.approx(-60.0, abs=1.5)
    assert len(detect(y, floor=estimated)) == 1
    assert detect(y, floor=estimated + 25.0) == []  # a room calibrated 25 dB louder: this strike is too weak


def test_a_recording_that_starts_with_the_strike_still_finds_it():
    rng = np.random.default_rng(8)
    y, peaks = recording(rng, [0.0], [40.0], 1e-4, 0.3)
    assert_found(detect(y), y, peaks)


def test_noiseless_signals_are_handled():
    t = np.arange(SR // 2) / SR
    y = np.zeros(SR // 2)
    y[4410:] = np.exp(-40 * t[:-4410]) * np.sin(2 * np.pi * 900 * t[:-4410])
    strikes = detect(y)
    assert len(strikes) == 1 and abs(strikes[0].index - 4410) < 50


def test_detection_refuses_bad_signals():
    with pytest.raises(AudioError, match="NaN"):
        detect(np.array([0.1, np.nan] * 1000))
    with pytest.raises(AudioError, match="mono"):
        detect(np.zeros((2, 1000)) + 0.1)


def test_clip_is_peak_aligned_normalised_and_padded_at_the_edges():
    y = np.linspace(-1, 1, 10_000).astype(np.float32) * 0.1
    y[5000] = 0.5
    clip = extract_clip(y, SR, 5000, pre_s=0.01, post_s=0.1)
    assert clip.samples.shape == (4851,) and clip.pre == 441 and not clip.padded
    assert clip.samples[441] == 1.0 and np.abs(clip.samples).max() == 1.0
    np.testing.assert_allclose(clip.samples[:441], y[4559:5000] / 0.5, rtol=1e-6)
    early = extract_clip(y, SR, 100, pre_s=0.01, post_s=0.1)
    assert early.padded and np.all(early.samples[:341] == 0)
    late = extract_clip(y, SR, 9990, pre_s=0.01, post_s=0.1)
    assert late.padded and np.all(late.samples[441 + 10:] == 0)
    assert not np.any(extract_clip(np.zeros(100), SR, 50, pre_s=0.01, post_s=0.1).samples)
    with pytest.raises(ValueError):
        extract_clip(y, SR, 10_000, pre_s=0.01, post_s=0.1)


def test_process_recording_keeps_the_strongest_strike(audio_cfg):
    rng = np.random.default_rng(9)
    y, peaks = recording(rng, [0.1, 0.3], [20.0, 35.0], 1e-3, 0.5)
    out = process_recording(y, SR, audio_cfg)
    assert out.n_strikes == 2 and abs(out.time_s - peaks[1] / SR) < 0.002
    assert out.clip.shape == (4851,) and out.clip.dtype == np.float32
    assert np.argmax(np.abs(out.clip)) == 441 and np.abs(out.clip).max() == pytest.approx(1.0)
    assert out.mcep.shape == (23, 14) and not out.padded
    assert out.snr_db == pytest.approx(35.0, abs=2.0)


def test_process_recording_resamples_other_rates(audio_cfg):
    from caver_cli.audio.io import resample
    from caver_cli.audio.mcd import mcd

    rng = np.random.default_rng(10)
    y, _ = recording(rng, [0.1], [30.0], 1e-3, 0.4)
    direct = process_recording(y, SR, audio_cfg)
    for sr in (16000, 48000, 96000):
        other = process_recording(resample(y, SR, sr), sr, audio_cfg)
        assert other.clip.shape == direct.clip.shape and other.mcep.shape == direct.mcep.shape
        # 16 kHz drops everything above 8 kHz, which moves the largest sample a little
        assert abs(other.time_s - direct.time_s) < (0.005 if sr == 16000 else 0.0005)
        if sr > SR:
            assert mcd(other.mcep, direct.mcep) < 1.0


def test_failed_impact_raises_no_impact_error(audio_cfg):
    rng = np.random.default_rng(11)
    with pytest.raises(NoImpactError, match="failed impact"):
        process_recording((rng.standard_normal(SR // 2) * 1e-3).astype(np.float32), SR, audio_cfg)
    y, _ = recording(rng, [0.2], [12.0], 1e-3, 0.5)
    process_recording(y, SR, audio_cfg)
    with pytest.raises(NoImpactError):
        process_recording(y, SR, replace(audio_cfg, threshold_db=20.0))


@pytest.mark.parametrize(("signal", "sr", "match"), [
    (np.zeros(1000, np.float32), SR, "all zeros"),
    (np.full(1000, np.inf, np.float32), SR, "NaN or infinite"),
    (np.zeros(0, np.float32), SR, "empty"),
    (np.ones(1000, np.float32), 8000, "below the minimum"),
])
def test_process_recording_refuses_unusable_signals(audio_cfg, signal, sr, match):
    with pytest.raises(AudioError, match=match):
        process_recording(signal, sr, audio_cfg)
