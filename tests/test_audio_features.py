"""MCEP and classification features: shapes, settings, gain invariance, determinism."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from caver_cli.audio.features import (
    classification_features,
    classification_shape,
    mcep,
    mcep_batch,
    mcep_shape,
    mcep_shape_for,
)
from caver_cli.audio.impact import extract_clip
from caver_cli.audio.mcd import mcd

SR = 44100


@pytest.fixture(scope="module")
def audio_cfg():
    """The default ``audio:`` section of configs/default.yaml."""
    from caver_cli.config import load_config

    return load_config().audio


def impact(seed: int, n: int = 4851) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / SR
    y = sum(rng.uniform(0.2, 1) * np.exp(-rng.uniform(10, 120) * t) * np.sin(2 * np.pi * rng.uniform(150, 9000) * t)
            for _ in range(4))
    return (y + 1e-3 * rng.standard_normal(n)).astype(np.float32)


def test_mcep_shape_matches_the_store_layout(audio_cfg):
    shape = mcep_shape(audio_cfg)
    assert shape == (23, 14)  # 110 ms at 44.1 kHz -> 2426 samples at 22.05 kHz -> 23 WORLD frames
    feats = mcep(impact(0), SR, audio_cfg)
    assert feats.shape == shape and feats.dtype == np.float32 and np.all(np.isfinite(feats))


@settings(max_examples=25, deadline=None)
@given(sr=st.sampled_from([16000, 22050, 32000, 44100, 48000, 96000]), n=st.integers(200, 12000))
def test_mcep_shape_is_known_before_computing_it(audio_cfg, sr, n):
    """Any clip length at any rate: the store can allocate the row before the analysis runs."""
    clip = np.random.default_rng(n).standard_normal(n).astype(np.float32)
    assert mcep(clip, sr, audio_cfg).shape == mcep_shape_for(n, sr, audio_cfg)


def test_mcep_follows_the_config(audio_cfg):
    from dataclasses import replace

    cfg = replace(audio_cfg, mcep_order=24, frame_period_ms=10.0)
    out = mcep(impact(1), SR, cfg)
    assert out.shape == mcep_shape(cfg) == (12, 25)


def test_mcep_is_deterministic_and_batch_matches(audio_cfg):
    clips = np.stack([impact(s) for s in range(3)])
    batch = mcep_batch(clips, SR, audio_cfg)
    assert batch.shape == (3, *mcep_shape(audio_cfg))
    for clip, row in zip(clips, batch):
        np.testing.assert_array_equal(mcep(clip, SR, audio_cfg), row)


def test_mcep_separates_different_sounds(audio_cfg):
    a, b = mcep(impact(2), SR, audio_cfg), mcep(impact(3), SR, audio_cfg)
    assert mcd(a, b) > 1.0


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), gain_db=st.floats(-40, 20))
def test_normalised_clip_mcep_does_not_depend_on_gain(audio_cfg, seed, gain_db):
    """The same strike recorded louder or softer gives the same MCEP once the clip is normalised."""
    y = impact(seed, n=8000)
    peak = int(np.argmax(np.abs(y)))
    ref = extract_clip(y, SR, peak, pre_s=0.01, post_s=0.1).samples
    scaled = extract_clip(y * np.float32(10 ** (gain_db / 20)), SR, peak, pre_s=0.01, post_s=0.1).samples
    a, b = mcep(ref, SR, audio_cfg), mcep(scaled, SR, audio_cfg)
    assert mcd(a, b, include_c0=True) < 0.01


@pytest.mark.parametrize("bad", [np.zeros(0, np.float32), np.zeros((2, 100), np.float32)])
def test_mcep_refuses_non_clips(audio_cfg, bad):
    with pytest.raises(ValueError):
        mcep(bad, SR, audio_cfg)
    with pytest.raises(ValueError):
        classification_features(bad, SR)


def test_classification_features_have_a_fixed_shape():
    out = classification_features(impact(4), SR)
    assert out.shape == classification_shape(4851) == (96, 19)
    assert out.dtype == np.float32 and np.all(np.isfinite(out))
    silent_tail = np.zeros(4851, np.float32)
    silent_tail[:100] = impact(5)[:100]
    assert classification_features(silent_tail, SR).shape == (96, 19)


def test_classification_features_tell_materials_apart():
    """A low ringing tone and a bright short click differ most in their chroma/mel blocks."""
    t = np.arange(4851) / SR
    low = (np.exp(-5 * t) * np.sin(2 * np.pi * 440 * t)).astype(np.float32)
    high = (np.exp(-80 * t) * np.sin(2 * np.pi * 7000 * t)).astype(np.float32)
    fl, fh = classification_features(low, SR), classification_features(high, SR)
    mel_l, mel_h = fl[32:].mean(axis=1), fh[32:].mean(axis=1)
    assert np.argmax(mel_l) < np.argmax(mel_h)
    chroma_a = fl[20:32].mean(axis=1)
    assert int(np.argmax(chroma_a)) == 9  # A (librosa chroma starts at C)
