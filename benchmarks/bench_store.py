"""Committed appends per second for realistic samples, against np.save of the same arrays per sample.

Realistic sample: five 1280-float visual components (MobileNetV2 width), a 4851-sample clip
(110 ms at 44.1 kHz) and a 23x14 MCEP. Baseline: one ``np.savez`` file per sample (no crash safety,
no single file), timed in the same run. Prints both rates and their ratio.
"""

from __future__ import annotations

import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from caver_cli.store import Sample, SampleStore

N = 300
COMPONENTS = ("obj_mask", "part_mask", "obj_crop", "part_crop", "patch")


def realistic(i: int, rng: np.random.Generator) -> Sample:
    return Sample(ok=True, scene="kitchen-1", scene_index=0, step=i, strategy="curious", t_start=i,
                  t_end=i + 0.5, object="white-ceramic-mug", part="body", material="ceramic",
                  point=rng.normal(size=3), normal=rng.normal(size=3), tool_pose=rng.normal(size=7),
                  visual={c: rng.normal(size=1280).astype(np.float32) for c in COMPONENTS},
                  clip=rng.normal(size=4851).astype(np.float32),
                  mcep=rng.normal(size=(23, 14)).astype(np.float32))


def bench_store(folder: Path, samples: list[Sample], fsync: bool) -> float:
    path = folder / f"store-{fsync}.h5"
    t0 = time.perf_counter()
    with SampleStore.create(path, config={}, seed=0, capacity=64, fsync=fsync) as store:
        for s in samples:
            store.append(s)
            store.commit({"step": s.step})
    return len(samples) / (time.perf_counter() - t0)


def bench_npsave(folder: Path, samples: list[Sample]) -> float:
    out = folder / "npsave"
    out.mkdir()
    t0 = time.perf_counter()
    for s in samples:
        np.savez(out / f"{s.step:06d}.npz", point=s.point, normal=s.normal, tool_pose=s.tool_pose,
                 clip=s.clip, mcep=s.mcep, **s.visual)
    return len(samples) / (time.perf_counter() - t0)


def main() -> None:
    rng = np.random.default_rng(0)
    samples = [realistic(i, rng) for i in range(N)]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        baseline = bench_npsave(folder, samples)
        ours = bench_store(folder, samples, fsync=False)
        durable = bench_store(folder, samples, fsync=True)
    print(f"machine: {platform.machine()}, {platform.processor() or 'cpu'}, python {platform.python_version()}")
    print(f"{N} realistic samples (5 x 1280 visual, 4851 clip, 23x14 MCEP), one commit each")
    print(f"  baseline np.savez per sample : {baseline:8.1f} samples/s")
    print(f"  SampleStore append+commit    : {ours:8.1f} samples/s  ratio {ours / baseline:.2f}x baseline"
          f"  (target >= 100/s: {'met' if ours >= 100 else 'NOT met'})")
    print(f"  SampleStore with fsync       : {durable:8.1f} samples/s  ratio {durable / baseline:.2f}x baseline")


if __name__ == "__main__":
    main()
