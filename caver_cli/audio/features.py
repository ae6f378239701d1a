"""Audio descriptors of an impact clip.

``mcep``: the paper's MCD features (section 4): resample to 22.05 kHz, WORLD spectral envelope
(pyworld DIO + StoneMask + CheapTrick; frame period 5 ms, FFT 512), 13th-order mel-cepstrum with
alpha 0.65 (pysptk), a fixed (T, 14) array per clip. The analysis options are exactly those of the
PyPI package pymcd 0.2.1 (``maxiter=0, etype=1, eps=1e-8, min_det=0, itype=3`` on the CheapTrick power
envelope, i.e. the cepstrum of the log power envelope), so MCD values are comparable to pymcd's.

``classification_features``: MFCC, chroma and log-mel spectrogram stacked as one (channels, frames)
image, the input of the paper's audio-only material classifier (section 4.2).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from caver_cli.audio.impact import clip_window
from caver_cli.audio.io import resample

if TYPE_CHECKING:
    from caver_cli.config import AudioConfig

# pysptk.sptk.mcep options that are not the paper's knobs; fixed to pymcd's values (see module doc)
MCEP_MAXITER = 0
MCEP_ETYPE = 1
MCEP_EPS = 1e-8
MCEP_MIN_DET = 0.0
MCEP_ITYPE = 3

# classification features: 20 MFCC + 12 chroma + 64 log-mel bands = 96 channels, ~5.8 ms hop at 44.1 kHz
N_MFCC = 20
N_CHROMA = 12
N_MELS = 64
N_FFT = 1024
HOP = 256


def _sptk_and_world():
    """pysptk and pyworld, imported without pysptk's pkg_resources deprecation warning on every run
    (pysptk 1.0.1 imports pkg_resources for its version; setuptools<81 keeps it working)."""
    import warnings

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="pkg_resources is deprecated", category=UserWarning)
        import pysptk
        import pyworld
    return pysptk, pyworld


def mcep(clip: np.ndarray, sr: int, cfg: AudioConfig) -> np.ndarray:
    """The (T, order + 1) float32 mel-cepstrum sequence of one clip sampled at ``sr``."""
    pysptk, pyworld = _sptk_and_world()

    x = np.asarray(clip, dtype=np.float32)
    if x.ndim != 1 or x.size == 0:
        raise ValueError(f"mcep expects a non-empty 1-D clip, got shape {x.shape}")
    fs = cfg.mcep_sample_rate
    x = resample(x, sr, fs).astype(np.float64)
    f0, times = pyworld.dio(x, fs, frame_period=cfg.frame_period_ms)
    f0 = pyworld.stonemask(x, f0, times, fs)
    envelope = pyworld.cheaptrick(x, f0, times, fs, fft_size=cfg.fft_size)
    coeffs = pysptk.sptk.mcep(envelope, order=cfg.mcep_order, alpha=cfg.mcep_alpha, maxiter=MCEP_MAXITER,
                              etype=MCEP_ETYPE, eps=MCEP_EPS, min_det=MCEP_MIN_DET, itype=MCEP_ITYPE)
    return np.ascontiguousarray(coeffs, dtype=np.float32)


def mcep_batch(clips: np.ndarray, sr: int, cfg: AudioConfig) -> np.ndarray:
    """``mcep`` of every row of ``clips`` (N, L): an (N, T, order + 1) float32 array."""
    clips = np.asarray(clips, dtype=np.float32)
    if clips.ndim != 2:
        raise ValueError(f"mcep_batch expects clips of shape (N, L), got {clips.shape}")
    out = np.empty((clips.shape[0], *mcep_shape_for(clips.shape[1], sr, cfg)), dtype=np.float32)
    for i, clip in enumerate(clips):
        out[i] = mcep(clip, sr, cfg)
    return out


def mcep_shape(cfg: AudioConfig) -> tuple[int, int]:
    """(T, order + 1) of a clip cut by ``cfg`` at ``cfg.sample_rate``: the store's ``audio/mcep`` row."""
    _, length = clip_window(cfg.sample_rate, cfg.pre_peak_s, cfg.post_peak_s)
    return mcep_shape_for(length, cfg.sample_rate, cfg)


def mcep_shape_for(n_samples: int, sr: int, cfg: AudioConfig) -> tuple[int, int]:
    """(T, order + 1) of ``mcep`` for a clip of ``n_samples`` at ``sr``: WORLD's frame count after
    resampling to the MCEP rate (``ceil(n * rate / sr)`` samples)."""
    n = n_samples if sr == cfg.mcep_sample_rate else math.ceil(n_samples * cfg.mcep_sample_rate / sr)
    frames = int(1000.0 * n / cfg.mcep_sample_rate / cfg.frame_period_ms) + 1
    return frames, cfg.mcep_order + 1


def classification_features(clip: np.ndarray, sr: int) -> np.ndarray:
    """MFCC (20), chroma (12) and log-mel (64, dB re full scale) stacked: float32 (96, frames).

    ``frames = 1 + len(clip) // 256``, so every clip of one config has the same shape. Each block keeps
    its natural scale (the classifier standardises per channel from its training set).
    """
    import librosa

    x = np.asarray(clip, dtype=np.float32)
    if x.ndim != 1 or x.size == 0:
        raise ValueError(f"classification_features expects a non-empty 1-D clip, got shape {x.shape}")
    power = np.abs(librosa.stft(x, n_fft=N_FFT, hop_length=HOP)) ** 2
    mel = librosa.feature.melspectrogram(S=power, sr=sr, n_mels=N_MELS)
    log_mel = librosa.power_to_db(mel, ref=1.0, top_db=None)
    mfcc = librosa.feature.mfcc(S=log_mel, n_mfcc=N_MFCC)
    chroma = librosa.feature.chroma_stft(S=power, sr=sr, n_chroma=N_CHROMA, tuning=0.0)
    return np.concatenate([mfcc, chroma, log_mel]).astype(np.float32)


def classification_shape(n_samples: int) -> tuple[int, int]:
    """(channels, frames) of ``classification_features`` for a clip of ``n_samples``."""
    return N_MFCC + N_CHROMA + N_MELS, 1 + n_samples // HOP
