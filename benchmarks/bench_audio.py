"""The audio pipeline's speed against pymcd and plain baselines, run in the same process.

    .venv/bin/python benchmarks/bench_audio.py [--pairs 60] [--bank 100000]

1. MCEP extraction per 110 ms clip (ms, clips/s): ours (DIO + StoneMask + CheapTrick + mcep) against
   pymcd's ``wav2mcep_numpy`` on the same 22.05 kHz signal.
2. A 200 x 200 MCD matrix from 200 wav files: ours (read and featurise each file once, then one
   vectorised ``mcd_matrix``) against pymcd's ``calculate_mcd`` per pair (a random sample of pairs timed,
   scaled to the 40,000 pairs), both with pymcd's convention (c0 included, plain frames). The values of the
   sampled pairs are compared too: the speed-up is for the same numbers. A second ratio isolates the
   distance step (pymcd's per-pair frame loop on cached features against ``mcd_matrix``).
3. One query against 100,000 stored (23, 14) MCEPs: ``mcd_to_many`` against the direct one-line NumPy
   expression (whole-bank temporaries) and a Python loop of ``mcd`` calls (timed on 2,000, scaled).
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from caver_cli.audio.features import mcep, mcep_shape
from caver_cli.audio.io import load_audio, resample
from caver_cli.audio.mcd import MCD_CONST, mcd, mcd_matrix, mcd_to_many
from caver_cli.config import load_config

SR = 44100


def impact(rng: np.random.Generator, n: int) -> np.ndarray:
    """A synthetic impact clip: decaying modes with a sharp onset 10 ms in, and background noise."""
    t = np.arange(n) / SR
    y = np.zeros(n)
    onset = round(0.01 * SR)
    for _ in range(rng.integers(2, 8)):
        f, d, a = rng.uniform(150, 9000), rng.uniform(10, 120), rng.uniform(0.2, 1.0)
        y[onset:] += a * np.exp(-d * t[:n - onset]) * np.sin(2 * np.pi * f * t[:n - onset])
    y /= np.abs(y).max()
    return (y + 10 ** (-rng.uniform(25, 50) / 20) * rng.standard_normal(n)).astype(np.float32)


def best_time(fn, repeats: int = 3) -> float:
    """Best wall time of ``repeats`` calls, seconds."""
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=60, help="pymcd pairs timed for the 200 x 200 matrix")
    parser.add_argument("--bank", type=int, default=100_000, help="stored MCEPs for the query benchmark")
    args = parser.parse_args()
    import soundfile as sf
    from pymcd.mcd import Calculate_MCD

    cfg = load_config().audio
    rng = np.random.default_rng(0)
    frames, dims = mcep_shape(cfg)
    length = round((cfg.pre_peak_s + cfg.post_peak_s) * SR)
    theirs = Calculate_MCD(MCD_mode="plain")

    # 1. MCEP extraction per clip
    clips = [impact(rng, length) for _ in range(50)]
    at_22k = [resample(c, SR, cfg.mcep_sample_rate) for c in clips]
    ours_s = best_time(lambda: [mcep(c, SR, cfg) for c in clips]) / len(clips)
    pymcd_s = best_time(lambda: [theirs.wav2mcep_numpy(c) for c in at_22k]) / len(clips)
    print(f"MCEP per {length}-sample clip: ours {ours_s * 1e3:.2f} ms ({1 / ours_s:.0f} clips/s, "
          f"resampling included); pymcd wav2mcep_numpy {pymcd_s * 1e3:.2f} ms (no resampling); "
          f"ratio {pymcd_s / ours_s:.2f}x")

    # 2. 200 x 200 matrix from 200 files
    with tempfile.TemporaryDirectory() as tmp:
        paths = [Path(tmp) / f"strike{i:03d}.wav" for i in range(200)]
        for p in paths:
            sf.write(p, impact(rng, length), SR, subtype="FLOAT")

        def ours_matrix() -> np.ndarray:
            bank = np.stack([mcep(*load_audio(p), cfg) for p in paths])
            return mcd_matrix(bank, bank, include_c0=True)

        start = time.perf_counter()
        matrix = ours_matrix()
        ours_total = time.perf_counter() - start
        pairs = [(int(i), int(j)) for i, j in rng.integers(0, 200, size=(args.pairs, 2))]
        start = time.perf_counter()
        values = [theirs.calculate_mcd(str(paths[i]), str(paths[j])) for i, j in pairs]
        pymcd_pair = (time.perf_counter() - start) / len(pairs)
        worst = max(abs(matrix[i, j] - v) / max(v, 1e-9) for (i, j), v in zip(pairs, values) if v > 0)
        pymcd_total = pymcd_pair * 200 * 200
        print(f"200 x 200 MCD from 200 wav files: ours {ours_total:.2f} s (read + MCEP once per file + "
              f"mcd_matrix); pymcd {pymcd_pair * 1e3:.1f} ms/pair x 40000 = {pymcd_total:.0f} s; "
              f"ratio {pymcd_total / ours_total:.0f}x (target >= 100x); largest relative difference on "
              f"{len(pairs)} sampled pairs {worst:.1e}")

        bank = np.stack([mcep(*load_audio(p), cfg) for p in paths]).astype(np.float64)
        path = [(t, t) for t in range(frames)]

        def pymcd_distances() -> None:
            for a in bank:
                for b in bank:
                    n, cost = theirs.calculate_mcd_distance(a, b, path)
                    _ = theirs.log_spec_dB_const * cost / n

        loop_s = best_time(pymcd_distances, repeats=1)
        matrix_s = best_time(lambda: mcd_matrix(bank, bank, include_c0=True), repeats=5)
        print(f"  distance step alone on cached features: ours mcd_matrix {matrix_s * 1e3:.1f} ms; "
              f"pymcd's per-pair frame loop {loop_s * 1e3:.0f} ms; ratio {loop_s / matrix_s:.0f}x")

    # 3. one query against a large bank
    bank = rng.normal(size=(args.bank, frames, dims)).astype(np.float32)
    query = bank[12345]
    ours_q = min(best_time(lambda: mcd_to_many(query, bank), repeats=1) for _ in range(10))
    direct_q = best_time(
        lambda: MCD_CONST * np.sqrt(((bank[:, :, 1:] - query[:, 1:]) ** 2).sum(-1)).mean(1), repeats=5)
    sample = 2000
    loop_q = best_time(lambda: [mcd(query, b) for b in bank[:sample]], repeats=1) * args.bank / sample
    print(f"one query against {args.bank} stored ({frames}, {dims}) MCEPs: mcd_to_many {ours_q * 1e3:.1f} ms "
          f"(target < 50 ms); direct NumPy expression {direct_q * 1e3:.1f} ms (ratio {direct_q / ours_q:.1f}x); "
          f"Python loop of mcd() {loop_q * 1e3:.0f} ms, scaled from {sample} (ratio {loop_q / ours_q:.0f}x)")


if __name__ == "__main__":
    main()
