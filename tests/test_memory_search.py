"""AudioVisualMemory: d_v (eq. 2), U(x) (eq. 3), retrieval both ways, weights, normalisation, embeddings."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from caver_cli.config import load_config
from caver_cli.errors import AudioError, ConfigError, EmptyMemoryError
from caver_cli.memory import (
    COMPONENTS,
    AudioVisualMemory,
    read_weights,
    resolve_weights,
    uniform_weights,
    write_weights,
)
from caver_cli.store import Sample, Weights

DIM, FRAMES = 24, 6


@pytest.fixture(scope="module")
def cfg():
    return load_config().memory


def features(n: int, rng: np.random.Generator, scales=(1.0, 2.0, 5.0, 0.5, 10.0)) -> dict[str, np.ndarray]:
    """Clustered non-negative features whose components differ in scale, as real ones do."""
    centres = rng.normal(1.0, 1.0, (8, DIM))
    label = rng.integers(0, 8, n)
    return {c: (s * np.abs(centres[label] + rng.normal(0, 0.4, (n, DIM)))).astype(np.float32)
            for c, s in zip(COMPONENTS, scales)}


def sample(i: int, visual: dict[str, np.ndarray], mcep: np.ndarray, **labels) -> Sample:
    return Sample(ok=True, scene="s", scene_index=0, step=i, strategy="curious", t_start=0.0, t_end=0.0,
                  point=np.array([i, 0.0, 0.0]), object=labels.get("object", f"obj{i % 4}"),
                  part=labels.get("part", f"part{i % 2}"), material=labels.get("material", "wood"),
                  visual={c: v[i] for c, v in visual.items()}, mcep=mcep[i],
                  clip=np.full(10, i, np.float32))


def memory_of(cfg, visual, mcep=None, weights=None) -> AudioVisualMemory:
    n = len(visual[COMPONENTS[0]])
    mcep = np.random.default_rng(99).normal(size=(n, FRAMES, 14)).astype(np.float32) if mcep is None else mcep
    memory = AudioVisualMemory(cfg, weights=weights)
    for i in range(n):
        memory.add(sample(i, visual, mcep), row=10 + i)
    return memory


def brute_force(memory: AudioVisualMemory, queries: dict[str, np.ndarray]) -> np.ndarray:
    """d_v in float64 straight from the formula: sum_k w_k ||q_k - s_k|| / sigma_k."""
    out = 0.0
    for c in COMPONENTS:
        diff = queries[c][:, None, :].astype(np.float64) - memory.visual[c][None].astype(np.float64)
        out = out + memory.weights.values[c] / memory.scales[c] * np.linalg.norm(diff, axis=2)
    return out


def test_uncertainty_is_zero_exactly_for_stored_points(cfg):
    rng = np.random.default_rng(0)
    stored = features(300, rng)
    memory = memory_of(cfg, stored)
    u = memory.uncertainty({c: v[::7] for c, v in stored.items()})
    assert u.shape == (43,) and np.all(u == 0.0)
    nearest = memory.nearest({c: v[5:6] for c, v in stored.items()}, k=1)
    assert nearest.indices[0, 0] == 5


def test_uncertainty_grows_with_visual_difference(cfg):
    rng = np.random.default_rng(1)
    stored = features(200, rng)
    memory = memory_of(cfg, stored)
    direction = {c: rng.normal(size=(1, DIM)).astype(np.float32) for c in COMPONENTS}
    steps = [0.0, 0.02, 0.05, 0.1, 0.3, 1.0, 3.0]
    u = [memory.uncertainty({c: stored[c][3:4] + t * memory.scales[c] * direction[c] for c in COMPONENTS})[0]
         for t in steps]
    assert u[0] == 0.0 and all(b > a for a, b in zip(u, u[1:]))
    lone = memory_of(cfg, {c: v[:1] for c, v in stored.items()})  # one stored sample: U is linear in t
    u1 = [lone.uncertainty({c: stored[c][:1] + t * direction[c] for c in COMPONENTS})[0] for t in (1.0, 2.0, 4.0)]
    assert u1[1] == pytest.approx(2 * u1[0], rel=1e-5) and u1[2] == pytest.approx(4 * u1[0], rel=1e-5)


def test_exact_search_matches_the_formula_in_float64(cfg):
    rng = np.random.default_rng(2)
    stored = features(400, rng)
    queries = features(60, rng)
    memory = memory_of(cfg, stored)
    truth = brute_force(memory, queries)
    found = memory.nearest(queries, k=5)
    assert np.array_equal(found.indices, np.argsort(truth, axis=1, kind="stable")[:, :5])
    assert np.allclose(found.distances, np.sort(truth, axis=1)[:, :5], rtol=1e-5)
    assert np.allclose(memory.uncertainty(queries), truth.min(axis=1), rtol=1e-5)
    assert np.allclose(memory.distance_matrix(queries), truth, rtol=1e-5)


def test_median_normalisation_makes_component_scale_irrelevant(cfg):
    rng = np.random.default_rng(3)
    stored, queries = features(150, rng), features(40, rng)
    scaled = lambda f: {c: v * (1000.0 if c == "patch" else 1.0) for c, v in f.items()}  # noqa: E731
    base = memory_of(cfg, stored).uncertainty(queries)
    assert np.allclose(memory_of(cfg, scaled(stored)).uncertainty(scaled(queries)), base, rtol=1e-4)
    raw = dataclasses.replace(cfg, normalisation="none")
    assert not np.allclose(memory_of(raw, scaled(stored)).uncertainty(scaled(queries)),
                           memory_of(raw, stored).uncertainty(queries), rtol=0.1)
    # median: every component's typical stored-to-stored distance is 1
    memory = memory_of(cfg, stored)
    sub = {c: v[:50] for c, v in stored.items()}
    for c in COMPONENTS:
        one = memory_of(cfg, stored, weights={k: float(k == c) for k in COMPONENTS})
        pairs = one.distance_matrix(sub)[:, :50][np.triu_indices(50, 1)]
        assert 0.5 < np.median(pairs) < 2.0, c
    assert memory.scales["patch"] > 10 * memory.scales["part_crop"]


def test_weights_scale_their_component_and_zero_drops_it(cfg):
    rng = np.random.default_rng(4)
    stored, queries = features(100, rng), features(20, rng)
    only_patch = {c: float(c == "patch") for c in COMPONENTS}
    memory = memory_of(cfg, stored, weights=only_patch)
    changed = dict(queries, obj_mask=queries["obj_mask"] + 100.0)  # a zero-weight component changes
    assert np.array_equal(memory.uncertainty(queries), memory.uncertainty(changed))
    double = memory_of(cfg, stored, weights={c: 2.0 * w for c, w in only_patch.items()})
    assert np.allclose(double.uncertainty(queries), 2 * memory.uncertainty(queries), rtol=1e-6)
    nothing = memory_of(cfg, stored, weights={c: 0.0 for c in COMPONENTS})
    assert np.all(nothing.uncertainty(queries) == 0.0)


def test_vision_to_audio_returns_the_right_sample(cfg):
    rng = np.random.default_rng(5)
    stored = features(60, rng)
    mcep = rng.normal(size=(60, FRAMES, 14)).astype(np.float32)
    memory = memory_of(cfg, stored, mcep)
    target = [4, 17, 33, 59]
    noisy = {c: v[target] + 0.01 * memory.scales[c] * rng.normal(size=(4, DIM)).astype(np.float32)
             for c, v in stored.items()}
    pred = memory.predict_audio(noisy)
    assert pred.indices[:, 0].tolist() == target
    assert np.array_equal(pred.mcep, mcep[target])
    assert np.array_equal(pred.clip[:, 0], np.array(target, np.float32))  # the nearest sample's clip


def test_k_nearest_averages_uniformly_or_by_inverse_distance(cfg):
    rng = np.random.default_rng(6)
    stored = features(50, rng)
    mcep = rng.normal(size=(50, FRAMES, 14)).astype(np.float32)
    memory = memory_of(cfg, stored, mcep)
    queries = features(5, rng)
    uniform = memory.predict_audio(queries, k=3, weighting="uniform")
    assert uniform.indices.shape == (5, 3)
    assert np.allclose(uniform.mcep, mcep[uniform.indices].mean(axis=1), atol=1e-6)
    weighted = memory.predict_audio(queries, k=3, weighting="distance")
    w = 1 / weighted.distances
    expect = np.einsum("nk,nktd->ntd", w / w.sum(1, keepdims=True), mcep[weighted.indices])
    assert np.allclose(weighted.mcep, expect, atol=1e-5)
    exact = memory.predict_audio({c: v[7:8] for c, v in stored.items()}, k=3, weighting="distance")
    assert np.array_equal(exact.mcep[0], mcep[7])  # a stored point predicts its own sound


def test_audio_to_vision_returns_the_right_sample(cfg):
    rng = np.random.default_rng(7)
    stored = features(40, rng)
    mcep = rng.normal(size=(40, FRAMES, 14)).astype(np.float32)
    memory = memory_of(cfg, stored, mcep)
    match = memory.match_audio(mcep[23] + 0.01 * rng.normal(size=(FRAMES, 14)).astype(np.float32), top=3)
    assert match.indices[0] == 23 and len(match.indices) == 3 and np.all(np.diff(match.mcd) >= 0)
    assert np.array_equal(match.points[0], [23.0, 0.0, 0.0])
    assert (match.objects[0], match.parts[0], match.materials[0]) == ("obj3", "part1", "wood")
    assert memory.match_audio(mcep[11]).mcd[0] == 0.0
    with pytest.raises(AudioError, match="query MCEP has shape"):
        memory.match_audio(mcep[0][:3])


def test_embedding_concatenates_normalised_blocks(cfg):
    rng = np.random.default_rng(8)
    stored = features(80, rng)
    mcep = rng.normal(size=(80, FRAMES, 14)).astype(np.float32) * 50.0
    memory = memory_of(cfg, stored, mcep)
    both = memory.embedding()
    assert both.shape == (80, 5 * DIM + FRAMES * 14) and both.dtype == np.float32
    assert memory.embedding("visual").shape == (80, 5 * DIM)
    audio = memory.embedding("audio")
    pairs = np.linalg.norm(audio[:, None] - audio[None], axis=2)[np.triu_indices(80, 1)]
    assert np.median(pairs) == pytest.approx(1.0, rel=1e-3)  # the audio block has unit typical spread
    queries = {c: v[:3] for c, v in stored.items()}
    assert np.allclose(memory.embedding(visual=queries, mcep=mcep[:3]), both[:3], atol=1e-5)


def test_an_empty_memory(cfg):
    memory = AudioVisualMemory(cfg)
    queries = features(4, np.random.default_rng(9))
    assert len(memory) == 0 and np.all(np.isinf(memory.uncertainty(queries)))
    with pytest.raises(EmptyMemoryError):
        memory.predict_audio(queries)
    with pytest.raises(EmptyMemoryError):
        memory.match_audio(np.zeros((FRAMES, 14)))


def test_add_checks_what_it_is_given(cfg):
    rng = np.random.default_rng(10)
    stored = features(3, rng)
    mcep = rng.normal(size=(3, FRAMES, 14)).astype(np.float32)
    memory = memory_of(cfg, stored, mcep)
    assert len(memory) == 3 and memory.rows.tolist() == [10, 11, 12]
    with pytest.raises(ValueError, match="only successful samples"):
        memory.add(dataclasses.replace(sample(0, stored, mcep), ok=False))
    wide = {c: np.zeros((1, DIM + 1), np.float32) for c in COMPONENTS}
    with pytest.raises(ConfigError, match="has 25 dimensions, the memory holds 24"):
        memory.add(sample(0, wide, mcep))
    with pytest.raises(AudioError, match="does not match"):
        memory.add(sample(0, stored, np.zeros((3, FRAMES + 1, 14), np.float32)))
    with pytest.raises(ConfigError, match="has 25 dimensions"):
        memory.uncertainty(wide)


def test_weights_files_round_trip_and_bad_ones_are_errors(tmp_path, cfg):
    path = tmp_path / "weights.yaml"
    fitted = Weights(values={c: 0.5 + i for i, c in enumerate(COMPONENTS)}, provenance={"source": "fit-weights"})
    write_weights(path, fitted)
    back = read_weights(path)
    assert back.values == fitted.values and back.provenance["source"] == "fit-weights"
    assert AudioVisualMemory(dataclasses.replace(cfg, weights=str(path))).weights.values == fitted.values
    for text, fragment in [("weights: {obj_mask: -1, part_mask: 1, obj_crop: 1, part_crop: 1, patch: 1}", ">= 0"),
                           ("weights: {obj_mask: 1}", "missing part_mask"),
                           ("weights: {obj_mask: one}", "must be a number"),
                           ("nothing: 1", "must have a 'weights' mapping")]:
        path.write_text(text)
        with pytest.raises(ConfigError, match=fragment):
            resolve_weights(dataclasses.replace(cfg, weights=str(path)), COMPONENTS)
    extra = {**uniform_weights().values, "sound": 1.0}
    with pytest.raises(ConfigError, match="unknown sound"):
        AudioVisualMemory(cfg, weights=extra)
