"""Strikes synthesised per second: 0.5 s of sound from 60 modes, against baselines run in the same process.

    .venv/bin/python benchmarks/bench_acoustics.py

Measures the block-exponential synthesis (``caver_cli.sim.synthesis.render``), a whole
``PartAcoustics.strike`` (jitter, contact, gains, synthesis) and a whole microphone recording, against
(1) a plain per-sample Python loop computing the same signal and (2) the direct dense NumPy formula
(M x N complex exponentials). Prints times, strikes per second, ratios, and the largest difference
between the outputs (they are the same signal).
"""

from __future__ import annotations

import cmath
import math
import time

import numpy as np

from caver_cli.config import load_config
from caver_cli.scenes import Appearance, PartSpec
from caver_cli.sim.acoustics import Excitation, Microphone, SoundSource, load_materials, part_acoustics
from caver_cli.sim.synthesis import SAMPLE_RATE, pulse_integral, render

MODES = 60
DURATION_S = 0.5


def per_sample_loop(lam: np.ndarray, weights: np.ndarray, contact, n_samples: int) -> np.ndarray:
    """The same signal, one sample and one mode at a time in plain Python."""
    q = math.pi / contact.duration_s
    f0 = contact.peak_force_n
    modes = [(complex(lk), complex(wk)) for lk, wk in zip(lam, weights)]
    out = [0.0] * n_samples
    for n in range(n_samples):
        t = n / SAMPLE_RATE
        u = min(t, contact.duration_s)
        acc = 0.0
        for lam_k, w_k in modes:
            up, dn = 1j * q - lam_k, -1j * q - lam_k
            g = f0 / 2j * ((cmath.exp(up * u) - 1.0) / up - (cmath.exp(dn * u) - 1.0) / dn)
            acc += (w_k * cmath.exp(lam_k * t) * g).imag
        out[n] = acc
    return np.array(out)


def dense_numpy(lam: np.ndarray, weights: np.ndarray, contact, n_samples: int) -> np.ndarray:
    """The direct vectorised formula: every mode at every sample (M x N complex exponentials)."""
    t = np.arange(n_samples) / SAMPLE_RATE
    g = pulse_integral(lam, contact, np.minimum(t, contact.duration_s))
    return (weights[:, None] * np.exp(np.outer(lam, t)) * g).sum(axis=0).imag


def timed(fn, repeats: int) -> float:
    """Best-of-3 mean seconds per call."""
    best = math.inf
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(repeats):
            fn()
        best = min(best, (time.perf_counter() - start) / repeats)
    return best


def main() -> None:
    materials = load_materials()
    plate = PartSpec(name="plate", shape="box", size=(0.3, 0.2, 0.002), material="steel",
                     appearance=Appearance(texture="brushed-metal", color=(0.7, 0.7, 0.7)))
    sound = part_acoustics(plate, materials, where="benchmark")
    tool = Excitation.impact_tool()
    rng = np.random.default_rng(0)
    hit, normal = np.array([0.04, 0.03, 0.001]), np.array([0.0, 0.0, 1.0])
    n = round(DURATION_S * SAMPLE_RATE)

    # the part's strongest 60 modes, driven as at this hit
    poles, drive, contact = sound.excite(hit, normal, excitation=tool, speed=tool.speed_m_s)
    lam, weights = poles[:MODES], drive[:MODES]

    fast = timed(lambda: render(lam, weights, contact, n), 200)
    dense = timed(lambda: dense_numpy(lam, weights, contact, n), 5)
    start = time.perf_counter()
    slow_signal = per_sample_loop(lam, weights, contact, n)
    slow = time.perf_counter() - start
    strike = timed(lambda: sound.strike(hit, normal, excitation=tool, rng=rng, duration_s=DURATION_S), 200)
    mic = Microphone(load_config().sim)
    dry = sound.strike(hit, normal, excitation=tool, rng=rng, duration_s=0.4)
    source = SoundSource(dry, mic.position - np.array([0.6, 0.1, 0.6]), 0.1)
    recording = timed(lambda: mic.record([source], duration_s=DURATION_S, rng=rng), 50)

    reference = render(lam, weights, contact, n)
    dense_signal = dense_numpy(lam, weights, contact, n)
    error = max(np.max(np.abs(reference - slow_signal)), np.max(np.abs(reference - dense_signal)))
    scale = np.max(np.abs(reference))
    print(f"synthesis of {DURATION_S} s at {SAMPLE_RATE} Hz with {MODES} modes (steel plate, tool strike)")
    print(f"  per-sample Python loop   {slow * 1e3:9.1f} ms/strike  {1 / slow:9.1f} strikes/s  (baseline)")
    print(f"  dense NumPy (M x N exp)  {dense * 1e3:9.2f} ms/strike  {1 / dense:9.1f} strikes/s  "
          f"{slow / dense:8.0f}x the loop")
    print(f"  block synthesis (render) {fast * 1e3:9.3f} ms/strike  {1 / fast:9.1f} strikes/s  "
          f"{slow / fast:8.0f}x the loop, {dense / fast:5.1f}x dense NumPy")
    print(f"  PartAcoustics.strike     {strike * 1e3:9.3f} ms/strike  {1 / strike:9.1f} strikes/s  "
          f"({len(poles) - 1} modes + contact click; target < 5 ms)")
    print(f"  Microphone.record        {recording * 1e3:9.3f} ms/recording (room, noise, ADC)")
    print(f"  largest difference between the three syntheses: {error / scale:.1e} of the peak")


if __name__ == "__main__":
    main()
