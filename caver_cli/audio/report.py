"""``caver audio inspect``: what the pipeline finds in a recording, as data and as a PNG."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from caver_cli.errors import CaverError

if TYPE_CHECKING:
    from caver_cli.config import AudioConfig

PLOT_N_FFT = 512
PLOT_HOP = 32  # fine time steps: a clip is only 110 ms long
PLOT_N_MELS = 64


def inspect_recording(path: str | Path, cfg: AudioConfig) -> tuple[dict[str, Any], np.ndarray, list]:
    """Detect the strikes of one file the way the exploration loop does.

    Returns the report (plain data, what ``--json`` prints), the signal at ``cfg.sample_rate`` and
    the strikes.
    """
    from caver_cli.audio.calibration import detection_levels
    from caver_cli.audio.impact import detect_strikes, estimate_noise_floor_dbfs
    from caver_cli.audio.io import read_audio, resample

    audio = read_audio(path)
    y = resample(audio.y, audio.sr, cfg.sample_rate)
    floor, threshold = detection_levels(cfg)
    strikes = detect_strikes(y, cfg.sample_rate, noise_floor_dbfs=floor, threshold_db=threshold,
                             min_separation_s=cfg.min_strike_separation_s)
    report = {
        "path": str(audio.path),
        "file_sample_rate": audio.sr,
        "sample_rate": cfg.sample_rate,
        "duration_s": audio.y.size / audio.sr,
        "mixed_down": audio.mixed_down,
        "noise_floor_dbfs": estimate_noise_floor_dbfs(y, cfg.sample_rate) if floor is None else floor,
        "noise_floor_source": "estimated" if floor is None else ("calibration" if cfg.calibration else "config"),
        "threshold_db": threshold,
        "strikes": [{"time_s": s.time_s, "peak": s.peak, "peak_dbfs": 20 * math.log10(max(s.peak, 1e-12)),
                     "snr_db": s.snr_db} for s in strikes],
    }
    return report, y, strikes


WAVEFORM_BINS = 4000
"""Columns of the waveform plot: far more than it has pixels, far fewer than a recording has samples."""


def waveform_envelope(y: np.ndarray, bins: int = WAVEFORM_BINS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(first sample, minimum, maximum) of each of up to ``bins`` consecutive runs of samples: drawn as a
    band, every peak shows at its true height, which a line through all samples loses once the plotting
    library simplifies it to the pixels' resolution."""
    edges = np.unique(np.linspace(0, y.size, min(bins, y.size) + 1).astype(np.int64))
    starts = edges[:-1]
    return starts, np.minimum.reduceat(y, starts), np.maximum.reduceat(y, starts)


def _band(starts: np.ndarray, values: np.ndarray, end: int) -> tuple[np.ndarray, np.ndarray]:
    """Step-plot coordinates of per-bin values that also draw the last bin up to ``end``."""
    return np.append(starts, end), np.append(values, values[-1:])


def plot_inspection(report: dict[str, Any], y: np.ndarray, strikes: list, cfg: AudioConfig,
                    out: str | Path) -> Path:
    """PNG: the waveform with the strikes marked, and the mel spectrogram of the first strike's clip."""
    import librosa
    from matplotlib.figure import Figure

    from caver_cli.audio.impact import extract_clip

    sr = cfg.sample_rate
    fig = Figure(figsize=(10, 6.5), layout="constrained")
    wave_ax, mel_ax = fig.subplots(2, 1, height_ratios=[1, 1.2])
    t = np.arange(y.size) / sr
    starts, low, high = waveform_envelope(y)
    edges, low = _band(starts, low, y.size)
    high = _band(starts, high, y.size)[1]
    wave_ax.fill_between(edges / sr, low, high, lw=0.5, color="0.2", step="post")
    for i, s in enumerate(strikes, 1):
        wave_ax.axvline(s.time_s, color="tab:red", ls="--", lw=0.8)
        wave_ax.annotate(f"{i}: {s.snr_db:.0f} dB", (s.time_s, 1.0), xycoords=("data", "axes fraction"),
                         xytext=(3, -12), textcoords="offset points", color="tab:red", fontsize=8)
    wave_ax.set(xlabel="time (s)", ylabel="amplitude", xlim=(0, max(t[-1], 1e-3)),
                title=f"{Path(report['path']).name}: {len(strikes)} strike(s), threshold "
                      f"{report['threshold_db']:g} dB over {report['noise_floor_dbfs']:.1f} dBFS")
    if strikes:
        clip = extract_clip(y, sr, strikes[0].index, pre_s=cfg.pre_peak_s, post_s=cfg.post_peak_s)
        mel = librosa.feature.melspectrogram(y=clip.samples, sr=sr, n_fft=PLOT_N_FFT, hop_length=PLOT_HOP,
                                             n_mels=PLOT_N_MELS)
        db = librosa.power_to_db(mel, ref=np.max, top_db=80.0)
        extent = (-cfg.pre_peak_s * 1e3, cfg.post_peak_s * 1e3, 0, PLOT_N_MELS)
        image = mel_ax.imshow(db, origin="lower", aspect="auto", extent=extent, cmap="magma")
        ticks = np.linspace(0, PLOT_N_MELS - 1, 6).round().astype(int)
        freqs = librosa.mel_frequencies(n_mels=PLOT_N_MELS + 2, fmax=sr / 2)[1:-1][ticks]  # band centres
        mel_ax.set_yticks(ticks + 0.5, [f"{f / 1000:.1f}" for f in freqs])
        mel_ax.set(xlabel="time from the peak (ms)", ylabel="frequency (kHz, mel scale)",
                   title="mel spectrogram of strike 1's clip" + (" (zero-padded)" if clip.padded else ""))
        fig.colorbar(image, ax=mel_ax, label="dB re clip maximum")
    else:
        mel_ax.set_axis_off()
        mel_ax.text(0.5, 0.5, "no strike above the threshold: a failed impact", ha="center", va="center")
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out, dpi=120)
    except OSError as exc:
        raise CaverError(f"cannot write the plot {out}: {exc.strerror or exc}", "Choose a writable path") from exc
    return out
