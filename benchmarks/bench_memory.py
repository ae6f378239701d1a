"""Perception and memory speed, each against a baseline timed in the same run.

1. Visual features for one 320x240 capture with 6 objects and 300 candidates (procedural tabletop
   scene, MobileNetV2 with its ImageNet weights): VisualEncoder.encode cold (first call of the
   process: includes oneDNN's one-off kernel set-up), warm (new capture) and cached (same capture),
   against a naive encoder that runs the backbone per candidate with nothing shared or batched
   (timed on 15 candidates, scaled linearly to 300). Target: warm <= 1.5 s.
2. U(x) for 1,000 candidates against 10,000 stored samples with five 1280-d components: the exact
   GEMM-based search against a naive loop over stored samples (timed on 200 of them, scaled
   linearly to 10,000; its answers are checked against the exact search on the same 200), and
   the achieved fraction of this machine's float32 GEMM rate measured here (target >= 50 %).
3. If faiss is installed: the FAISS backend (Flat and HNSW32 + exact re-ranking) on the same data.

Run: .venv/bin/python benchmarks/bench_memory.py
"""

from __future__ import annotations

import dataclasses
import os
import platform
import time

import numpy as np

from caver_cli.config import load_config
from caver_cli.memory import COMPONENTS, AudioVisualMemory
from caver_cli.store import Sample

N_STORED, N_QUERY, DIM = 10_000, 1_000, 1280
NAIVE_STORED = 200
NAIVE_CANDIDATES = 15


def best_of(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


# ---------------------------------------------------------------------- 1. features
def bench_features() -> None:
    from caver_cli.vision.candidates import make_candidates
    from caver_cli.vision.features import VisualEncoder
    from caver_cli.vision.pointcloud import scene_cloud
    from caver_cli.vision.segment import SimSegmenter
    from caver_cli.vision.synthetic import demo_shapes, render

    cfg = dataclasses.replace(load_config().vision, candidates_per_object=50)
    obs = render(demo_shapes(6), depth_noise_m=0.001).observation
    def perceive():
        seg = SimSegmenter().segment(obs)
        rng = np.random.default_rng(0)
        return seg, make_candidates(obs, seg, cfg, rng, scene_cloud(obs, cfg, rng))

    t0 = time.perf_counter()
    seg, candidates = perceive()
    t_perception_cold = time.perf_counter() - t0
    t_perception = best_of(perceive)
    encoder = VisualEncoder(cfg)
    t0 = time.perf_counter()
    encoder.encode(obs, seg, candidates)
    t_cold = time.perf_counter() - t0

    def warm() -> None:
        encoder._cache.clear()
        encoder.encode(obs, seg, candidates)

    t_warm = best_of(warm)
    t_cached = best_of(lambda: encoder.encode(obs, seg, candidates))
    t_naive = best_of(lambda: naive_features(encoder, obs, seg, candidates[:NAIVE_CANDIDATES]), 2)
    t_naive *= len(candidates) / NAIVE_CANDIDATES
    print(f"features: {obs.rgb.shape[1]}x{obs.rgb.shape[0]} capture, {len(seg.objects)} objects, "
          f"{len(seg.part_masks)} parts, {len(candidates)} candidates, backbone {encoder.backbone.name}")
    print(f"  perception (segment + cloud + candidates)   {t_perception * 1e3:8.0f} ms   "
          f"(first call, with imports: {t_perception_cold * 1e3:.0f} ms)")
    print(f"  encode, cold (first call of the process)    {t_cold * 1e3:8.0f} ms")
    print(f"  encode, warm (new capture)                  {t_warm * 1e3:8.0f} ms   target <= 1500 ms: "
          f"{'met' if t_warm <= 1.5 else 'MISSED'}")
    print(f"  encode, cached (same capture)               {t_cached * 1e3:8.1f} ms")
    print(f"  naive per-candidate encoder (scaled)        {t_naive * 1e3:8.0f} ms   "
          f"warm speed-up x{t_naive / t_warm:.1f}")


def naive_features(encoder, obs, seg, candidates) -> None:
    """The baseline: every candidate's five components from scratch, one image per backbone call."""
    import torch.nn.functional as F

    bb, cfg = encoder.backbone, encoder.cfg
    image = bb.prepare(obs.rgb)
    for c in candidates:
        h, w = obs.depth.shape
        scale = cfg.dense_size / max(h, w)
        fmap = bb.dense(F.interpolate(image, size=(round(h * scale), round(w * scale)), mode="bilinear"))
        for mask in (seg.object_mask(c.object), seg.part_mask(c.object, c.part)):
            small = F.interpolate(torch_mask(mask), size=fmap.shape[2:], mode="area")
            _ = (fmap * small).sum(dim=(2, 3)) / small.sum().clamp_min(1e-9)
            encoder._crops(image, mask[None])
        encoder._patches(image, obs, [c])


def torch_mask(mask):
    import torch

    return torch.from_numpy(mask.astype(np.float32))[None, None]


# ---------------------------------------------------------------------- 2. memory
def clustered(n: int, rng: np.random.Generator, centres: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Non-negative (post-ReLU-like) features around a few cluster centres, per component."""
    label = rng.integers(0, 50, n)
    return {c: np.maximum(0, centres[c][label] + rng.normal(0, 0.3, (n, DIM))).astype(np.float32)
            for c in COMPONENTS}


def gemm_floor(rng: np.random.Generator):
    """A callable doing the search's matrix products alone: five float32 1000x1280 @ 1280x10000 GEMMs."""
    a = [rng.random((N_QUERY, DIM), dtype=np.float32) for _ in COMPONENTS]
    b = [rng.random((N_STORED, DIM), dtype=np.float32) for _ in COMPONENTS]
    out = np.empty((N_QUERY, N_STORED), np.float32)
    return lambda: [np.matmul(x, y.T, out=out) for x, y in zip(a, b)]


def build_memory(cfg, stored: dict[str, np.ndarray], rng: np.random.Generator) -> AudioVisualMemory:
    memory = AudioVisualMemory(cfg)
    mcep = rng.normal(size=(23, 14)).astype(np.float32)
    for i in range(len(stored[COMPONENTS[0]])):
        memory.add(Sample(ok=True, scene="s", scene_index=0, step=i, strategy="curious", t_start=0.0,
                          t_end=0.0, visual={c: stored[c][i] for c in COMPONENTS}, mcep=mcep), row=i)
    return memory


def naive_uncertainty(queries: dict[str, np.ndarray], stored: dict[str, np.ndarray],
                      coef: dict[str, float], count: int) -> np.ndarray:
    """The baseline: a Python loop over stored samples, d_v to every query by direct differences."""
    best = np.full(len(queries[COMPONENTS[0]]), np.inf)
    for s in range(count):
        d = np.zeros(len(best))
        for c in COMPONENTS:
            d += coef[c] * np.linalg.norm(queries[c] - stored[c][s], axis=1)
        np.minimum(best, d, out=best)
    return best


def bench_memory() -> None:
    rng = np.random.default_rng(0)
    cfg = load_config().memory
    centres = {c: rng.normal(0.5, 0.5, (50, DIM)) for c in COMPONENTS}
    stored = clustered(N_STORED, rng, centres)
    queries = clustered(N_QUERY, rng, centres)
    memory = build_memory(cfg, stored, rng)
    t0 = time.perf_counter()
    _ = memory.scales  # prepare the stored side once (sigma_k, centring, scaling), as after every add
    t_prepare = time.perf_counter() - t0
    u_exact = memory.uncertainty(queries)
    # the floor and the search, interleaved so that both see the same load on this shared machine
    floor = gemm_floor(rng)
    t_gemm, t_exact = np.inf, np.inf
    for _ in range(5):
        t_gemm = min(t_gemm, best_of(floor, 1))
        t_exact = min(t_exact, best_of(lambda: memory.uncertainty(queries), 1))
    flops = 2.0 * N_QUERY * N_STORED * DIM * len(COMPONENTS)
    rate, achieved = flops / t_gemm, flops / t_exact

    coef = {c: memory.weights.values[c] / memory.scales[c] for c in COMPONENTS}
    t0 = time.perf_counter()
    u_naive = naive_uncertainty(queries, stored, coef, NAIVE_STORED)
    t_naive = (time.perf_counter() - t0) * N_STORED / NAIVE_STORED
    subset = AudioVisualMemory(dataclasses.replace(cfg, normalisation="none"), weights=coef)
    subset._extend(visual={c: v[:NAIVE_STORED] for c, v in stored.items()}, mcep=memory.mcep[:NAIVE_STORED],
                   clip=None, point=memory.points[:NAIVE_STORED],
                   labels={k: [""] * NAIVE_STORED for k in ("object", "part", "material")},
                   rows=list(range(NAIVE_STORED)))
    err = float(np.max(np.abs(subset.uncertainty(queries) - u_naive) / u_naive))

    print(f"U(x): {N_QUERY} candidates x {N_STORED} stored, {len(COMPONENTS)} x {DIM}-d components")
    print(f"  floor: the 5 float32 GEMMs alone ({N_QUERY}x{DIM} @ {DIM}x{N_STORED})  {t_gemm * 1e3:8.0f} ms   "
          f"{rate / 1e9:.1f} GFLOP/s (this machine's GEMM rate)")
    print(f"  prepare stored side (once per change)          {t_prepare * 1e3:8.0f} ms")
    print(f"  exact U(x), numpy GEMM + exact re-scoring     {t_exact * 1e3:8.0f} ms   "
          f"{achieved / 1e9:.1f} GFLOP/s = {100 * achieved / rate:.0f} % of the GEMM rate (target >= 50 %)")
    print(f"  naive loop over stored samples (scaled)        {t_naive * 1e3:8.0f} ms   "
          f"exact is x{t_naive / t_exact:.0f} faster; max relative difference on {NAIVE_STORED} stored: "
          f"{err:.1e}")
    bench_faiss(cfg, stored, queries, u_exact, t_exact, rng)


def bench_faiss(cfg, stored, queries, u_exact, t_exact, rng) -> None:
    try:
        import faiss  # noqa: F401
    except ImportError:
        print("  faiss: not installed (pip install 'caver[faiss]'), skipped")
        return
    for index in ("Flat", "HNSW32"):
        memory = build_memory(dataclasses.replace(cfg, backend="faiss", faiss_index=index), stored, rng)
        t0 = time.perf_counter()
        memory.uncertainty({c: v[:1] for c, v in queries.items()})  # builds the index
        t_build = time.perf_counter() - t0
        t = best_of(lambda m=memory: m.uncertainty(queries), 2)
        u = memory.uncertainty(queries)
        same = float(np.mean(np.isclose(u, u_exact, rtol=1e-6)))
        never_below = bool(np.all(u >= u_exact * (1 - 1e-6)))
        print(f"  faiss {index:<7} build {t_build * 1e3:6.0f} ms, query {t * 1e3:6.0f} ms (x{t_exact / t:.2f} of "
              f"exact's speed); U equal to exact for {100 * same:.1f} % of candidates, never below: {never_below}")


def main() -> None:
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"numpy {np.__version__}")
    bench_features()
    bench_memory()


if __name__ == "__main__":
    main()
