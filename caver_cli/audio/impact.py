"""Impact clips: the paper's peak-aligned window (10 ms before, 100 ms after the peak magnitude)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Clip:
    """A peak-aligned, amplitude-normalised impact clip; the peak sits at sample ``pre``."""

    samples: np.ndarray
    """float32 (L,), peak magnitude 1."""
    padded: bool
    """True when the window ran past an edge of the recording and was filled with zeros."""
    pre: int


def clip_window(sr: int, pre_s: float, post_s: float) -> tuple[int, int]:
    """``(pre, length)`` in samples: ``length = round((pre_s + post_s) * sr)``, the peak at index ``pre``."""
    pre = round(pre_s * sr)
    length = round((pre_s + post_s) * sr)
    if pre < 0 or length <= pre:
        raise ValueError(f"clip window pre={pre_s} s, post={post_s} s is empty at {sr} Hz")
    return pre, length


def extract_clip(y: np.ndarray, sr: int, peak_index: int, *, pre_s: float, post_s: float) -> Clip:
    """Cut the window around ``peak_index`` (zero-padded past the edges) and scale its peak to 1.

    Normalising per clip removes the strike's force and the microphone gain, so clip features
    describe timbre (paper section 3.2); a clip with no signal at all is returned unscaled (zeros).
    """
    y = np.asarray(y, dtype=np.float32)
    if not 0 <= peak_index < y.size:
        raise ValueError(f"peak index {peak_index} outside a signal of {y.size} samples")
    pre, length = clip_window(sr, pre_s, post_s)
    start = peak_index - pre
    lo, hi = max(start, 0), min(start + length, y.size)
    out = np.zeros(length, dtype=np.float32)
    out[lo - start:hi - start] = y[lo:hi]
    peak = float(np.max(np.abs(out)))
    if peak > 0:
        out /= peak
    return Clip(samples=out, padded=(lo != start or hi != start + length), pre=pre)
