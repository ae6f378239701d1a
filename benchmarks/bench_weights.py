"""Pairs per second of fit-weights' distance + MCD stage, against a per-pair Python loop in the same run.

Realistic samples: 2000 of them, five 1280-float visual components (MobileNetV2 width) and a 23x14 MCEP
(a 110 ms clip). For every pair the stage computes the five normalised component distances
||f_k(i) - f_k(j)|| / sigma_k and the MCD of the two MCEPs. Ours: ``pair_distances`` + ``paired_mcd``
(gathered rows, chunked, vectorised) on 20000 pairs. Baseline: a loop over pairs calling
``np.linalg.norm`` per component and ``caver_cli.audio.mcd.mcd`` per pair, timed on 1000 pairs. Both
results are checked to agree. Also times one whole ``fit_weights`` (4 folds + the final fit, 20000
training pairs each) for context. Timings are the best of 3 (the machine is shared).
"""

from __future__ import annotations

import dataclasses
import platform
import time

import numpy as np

from caver_cli.audio.mcd import mcd
from caver_cli.config import load_config
from caver_cli.memory import COMPONENTS, AudioVisualMemory, uniform_weights
from caver_cli.store import Sample
from caver_cli.tasks.weights import Pairs, fit_weights, pair_distances, paired_mcd, sample_pairs

N_SAMPLES = 2000
N_PAIRS = 20000
N_LOOP = 1000
REPEATS = 3


def realistic_memory(rng: np.random.Generator) -> AudioVisualMemory:
    config = load_config()
    memory = AudioVisualMemory(config.memory, COMPONENTS, weights=uniform_weights())
    for i in range(N_SAMPLES):
        memory.add(Sample(ok=True, scene="bench", scene_index=0, step=i, strategy="dataset", t_start=0.0, t_end=0.0,
                          object=f"obj{i % 40}", part="whole", material="wood",
                          visual={c: rng.normal(size=1280).astype(np.float32) for c in COMPONENTS},
                          mcep=rng.normal(size=(23, 14)).astype(np.float32)))
    return memory


def loop_distances(visual: dict[str, np.ndarray], pairs: Pairs, scales: dict[str, float]) -> np.ndarray:
    d = np.empty((len(pairs), len(COMPONENTS)))
    for p, (i, j) in enumerate(zip(pairs.i, pairs.j)):
        for k, c in enumerate(COMPONENTS):
            d[p, k] = np.linalg.norm(visual[c][i] - visual[c][j]) / scales[c]
    return d


def loop_mcd(mcep: np.ndarray, pairs: Pairs) -> np.ndarray:
    return np.array([mcd(mcep[i], mcep[j]) for i, j in zip(pairs.i, pairs.j)])


def best(fn, repeats: int = REPEATS) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> None:
    rng = np.random.default_rng(0)
    memory = realistic_memory(rng)
    objects = memory.objects
    pairs = sample_pairs(np.arange(N_SAMPLES), np.arange(N_SAMPLES), objects, N_PAIRS, 0.5, rng)
    scales, visual, mcep = memory.scales, memory.visual, memory.mcep
    few = Pairs(i=pairs.i[:N_LOOP], j=pairs.j[:N_LOOP], within=pairs.within[:N_LOOP])

    t_loop_d, d_loop = best(lambda: loop_distances(visual, few, scales))
    t_loop_m, y_loop = best(lambda: loop_mcd(mcep, few))
    t_ours_d, d_ours = best(lambda: pair_distances(visual, scales, COMPONENTS, pairs))
    t_ours_m, y_ours = best(lambda: paired_mcd(mcep, pairs, include_c0=False))
    np.testing.assert_allclose(d_ours[:N_LOOP], d_loop, rtol=1e-4)
    np.testing.assert_allclose(y_ours[:N_LOOP], y_loop, rtol=1e-4, atol=1e-4)
    cfg = dataclasses.replace(load_config().fit_weights, pairs=N_PAIRS)
    t_fit, _ = best(lambda: fit_weights(memory, cfg, include_c0=False, rng=np.random.default_rng(1)), repeats=1)

    print(f"machine: {platform.machine()}, {platform.processor() or 'cpu'}, python {platform.python_version()}")
    print(f"samples: {N_SAMPLES}, components: {len(COMPONENTS)} x 1280, MCEP 23 x 14; pairs/s, best of {REPEATS}")
    print(f"{'stage':<22}{'loop (baseline)':>18}{'vectorised':>14}{'ratio':>9}")
    for name, loop_s, ours_s in (("5 distances", t_loop_d, t_ours_d), ("MCD", t_loop_m, t_ours_m),
                                 ("distance + MCD", t_loop_d + t_loop_m, t_ours_d + t_ours_m)):
        rate_loop, rate_ours = N_LOOP / loop_s, N_PAIRS / ours_s
        print(f"{name:<22}{rate_loop:>18.0f}{rate_ours:>14.0f}{rate_ours / rate_loop:>8.1f}x")
    print(f"(loop on {N_LOOP} pairs, vectorised on {N_PAIRS}; results agree to 1e-4)")
    print(f"whole fit_weights (4 folds + final fit, {N_PAIRS} training pairs each): {t_fit:.2f} s")


if __name__ == "__main__":
    main()
