"""Evaluation time of MCD curves: 10 stores of 100 successful samples against a 120-strike test set, the
vectorised curve (``caver_cli.tasks.evaluate.curve``) against rebuilding the memory for every k and
predicting test point by test point (``curve_by_memory``, the per-sample loop), in the same run.

The stores are synthetic but full size: five 1280-float visual components, 23x14 MCEPs, five scenes of
20 samples, objects whose features and sounds are correlated. The loop is timed on one store (it is the
same work for each) and scaled to ten; both curves are checked to agree.
"""

from __future__ import annotations

import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from caver_cli.config import load_config
from caver_cli.store import Sample, SampleStore, Weights
from caver_cli.tasks.evaluate import curve, curve_by_memory
from caver_cli.vision.features import COMPONENTS

STORES, SAMPLES, TESTS, OBJECTS, SCENES = 10, 100, 120, 12, 5


def _sample(i: int, scene: int, obj: int, rng: np.random.Generator, centres: np.ndarray) -> Sample:
    return Sample(ok=True, scene=f"s{scene}", scene_index=scene, step=i, strategy="curious", t_start=i, t_end=i,
                  object=f"o{obj}", part="body", material="wood",
                  visual={c: (centres[obj] + rng.normal(scale=0.5, size=1280)).astype(np.float32) for c in COMPONENTS},
                  mcep=(centres[obj][:14] + rng.normal(scale=0.3, size=(23, 14))).astype(np.float32))


def make_stores(folder: Path) -> tuple[list[Path], object]:
    rng = np.random.default_rng(0)
    centres = rng.normal(scale=2.0, size=(OBJECTS, 1280))
    paths = []
    for s in range(STORES):
        path = folder / f"run{s}.h5"
        with SampleStore.create(path, config={}, seed=s, run={"environment": "bench", "strategy": "curious"},
                                capacity=128) as store:
            store.set_weights(Weights(dict.fromkeys(COMPONENTS, 1.0), {"source": "uniform"}))
            for i in range(SAMPLES):
                scene = i * SCENES // SAMPLES
                store.append(_sample(i, scene, int(rng.integers(OBJECTS)), rng, centres))
            store.commit()
            if s == 0:
                tests = [_sample(j, j * SCENES // TESTS, j % OBJECTS, rng, centres) for j in range(TESTS)]
                store.put_testset("bench", tests)
                table = store.testset("bench")
        paths.append(path)
    return paths, table


def main() -> None:
    cfg = load_config()
    with tempfile.TemporaryDirectory() as tmp:
        paths, table = make_stores(Path(tmp))
        t0 = time.perf_counter()
        fast = [curve(p, table, cfg.memory, include_c0=False) for p in paths]
        t_fast = time.perf_counter() - t0
        t0 = time.perf_counter()
        slow = curve_by_memory(paths[0], table, cfg.memory, include_c0=False)
        t_slow_one = time.perf_counter() - t0
    np.testing.assert_allclose(fast[0].mcd, slow, rtol=1e-5)
    t_slow = t_slow_one * STORES
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
    print(f"{STORES} stores x {SAMPLES} samples (5 x 1280 visual, 23x14 MCEP), {TESTS} test strikes, "
          f"curves for k = 1..{SAMPLES}")
    print(f"  per-sample loop (memory rebuilt per k) : {t_slow:8.2f} s (one store {t_slow_one:.2f} s, x{STORES})")
    print(f"  vectorised curve                       : {t_fast:8.2f} s  -> {t_slow / t_fast:.0f}x faster, curves equal")


if __name__ == "__main__":
    main()
