"""MCD: agreement with pymcd, the vectorised forms against the definition, metric properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from caver_cli.audio.mcd import MCD_CONST, mcd, mcd_matrix, mcd_to_many

SR = 44100


@pytest.fixture(scope="module")
def audio_cfg():
    """The default ``audio:`` section of configs/default.yaml."""
    from caver_cli.config import load_config

    return load_config().audio


def impact(rng: np.random.Generator, n: int = 4851, snr_db: float = 40.0) -> np.ndarray:
    """A synthetic impact: 2-6 exponentially decaying modes, a sharp onset, white noise at snr_db."""
    t = np.arange(n) / SR
    y = np.zeros(n)
    for _ in range(rng.integers(2, 7)):
        f, d, a = rng.uniform(150, 9000), rng.uniform(10, 120), rng.uniform(0.2, 1.0)
        y += a * np.exp(-d * t) * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
    y /= np.abs(y).max()
    y += rng.standard_normal(n) * 10 ** (-snr_db / 20)
    return y.astype(np.float32)


def reference_mcd(x: np.ndarray, y: np.ndarray, include_c0: bool) -> float:
    """The definition, frame by frame in float64."""
    s = 0 if include_c0 else 1
    frames = [math.sqrt(2 * float(np.sum((x[t, s:].astype(float) - y[t, s:]) ** 2))) for t in range(len(x))]
    return 10 / math.log(10) * float(np.mean(frames))


def test_constant_is_kubicheks():
    assert abs(MCD_CONST - 6.141851463713754) < 1e-12


def test_agrees_with_pymcd_on_24_clip_pairs(tmp_path, audio_cfg):
    """Our WORLD/mcep features + MCD with pymcd's convention reproduce pymcd's number on every pair."""
    import soundfile as sf

    pymcd = pytest.importorskip("pymcd.mcd")
    from caver_cli.audio.features import mcep
    from caver_cli.audio.io import load_audio

    rng = np.random.default_rng(7)
    paths = []
    for i in range(12):
        path = tmp_path / f"clip{i}.wav"
        sf.write(path, impact(rng, snr_db=rng.uniform(20, 50)), SR, subtype="FLOAT")
        paths.append(path)
    pairs = [(i, j) for i in range(12) for j in range(i + 1, 12)][:24]
    feats = [mcep(*load_audio(p), audio_cfg) for p in paths]
    theirs_calc = pymcd.Calculate_MCD(MCD_mode="plain")
    for i, j in pairs:
        theirs = theirs_calc.calculate_mcd(str(paths[i]), str(paths[j]))
        ours = mcd(feats[i], feats[j], include_c0=True)
        assert ours == pytest.approx(theirs, rel=1e-3), (i, j, ours, theirs)  # issue asks 2 %
        assert ours > 0.5  # distinct clips: the check is not passing on trivially tiny values


def test_vectorised_forms_match_the_definition():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(7, 23, 14)).astype(np.float32)
    b = rng.normal(size=(5, 23, 14)).astype(np.float32)
    for c0 in (False, True):
        expected = np.array([[reference_mcd(x, y, c0) for y in b] for x in a])
        np.testing.assert_allclose(mcd_matrix(a, b, include_c0=c0), expected, rtol=1e-5)
        np.testing.assert_allclose(mcd_to_many(a[0], b, include_c0=c0), expected[0], rtol=1e-5)
        assert mcd(a[1], b[2], include_c0=c0) == pytest.approx(expected[1, 2], rel=1e-5)


def test_c0_option_changes_only_the_energy_term():
    a = np.zeros((4, 14), np.float32)
    b = a.copy()
    b[:, 0] = 1.0  # energy differs, envelope shape identical
    assert mcd(a, b) == 0.0
    assert mcd(a, b, include_c0=True) == pytest.approx(MCD_CONST)


def test_large_banks_are_chunked_consistently():
    """Sizes that cross the chunk boundaries give the same values as the small-bank path."""
    rng = np.random.default_rng(1)
    bank = rng.normal(size=(3000, 23, 14)).astype(np.float32)
    q = bank[1234]
    d = mcd_to_many(q, bank)
    assert d[1234] == 0.0
    np.testing.assert_allclose(d[[0, 2999]], [mcd(q, bank[0]), mcd(q, bank[2999])], rtol=1e-6)
    m = mcd_matrix(bank[:300], bank)
    np.testing.assert_allclose(m[5], mcd_to_many(bank[5], bank), rtol=1e-5, atol=1e-4)


@pytest.mark.parametrize("bad", [np.zeros(14), np.zeros((0, 14)), np.zeros((5, 1)), np.zeros((2, 5, 14))])
def test_bad_shapes_are_refused(bad):
    with pytest.raises(ValueError):
        mcd(bad, bad)


def test_mismatched_shapes_are_refused():
    with pytest.raises(ValueError, match="shapes differ"):
        mcd(np.zeros((5, 14)), np.zeros((6, 14)))
    with pytest.raises(ValueError, match="expected"):
        mcd_to_many(np.zeros((5, 14)), np.zeros((3, 6, 14)))
    with pytest.raises(ValueError, match="expected"):
        mcd_matrix(np.zeros((2, 5, 14)), np.zeros((3, 5, 13)))


seqs = arrays(np.float32, (6, 14), elements=st.floats(-20, 20, width=32))


@settings(max_examples=60, deadline=None)
@given(x=seqs, y=seqs, z=seqs, c0=st.booleans())
def test_metric_properties(x, y, z, c0):
    """Identity, symmetry, non-negativity and the triangle inequality (MCD is a mean of L2 norms)."""
    assert mcd(x, x, include_c0=c0) == 0.0
    dxy = mcd(x, y, include_c0=c0)
    assert dxy >= 0.0
    assert dxy == pytest.approx(mcd(y, x, include_c0=c0), rel=1e-6, abs=1e-6)
    assert dxy <= mcd(x, z, include_c0=c0) + mcd(z, y, include_c0=c0) + 1e-3


@settings(max_examples=30, deadline=None)
@given(bank=arrays(np.float32, st.tuples(st.integers(1, 12), st.just(5), st.just(14)),
                   elements=st.floats(-20, 20, width=32)))
def test_matrix_is_symmetric_with_zero_diagonal(bank):
    m = mcd_matrix(bank, bank)
    np.testing.assert_allclose(m, m.T, atol=1e-4)
    np.testing.assert_allclose(np.diag(m), 0.0, atol=2e-3)
    np.testing.assert_allclose(m, [mcd_to_many(q, bank) for q in bank], rtol=1e-4, atol=2e-3)
