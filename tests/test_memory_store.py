"""AudioVisualMemory from a SampleStore (ok samples only, in order), weights precedence, FAISS vs exact."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from caver_cli.config import load_config
from caver_cli.memory import COMPONENTS, AudioVisualMemory, write_weights
from caver_cli.store import SampleStore, Weights


@pytest.fixture(scope="module")
def cfg():
    return load_config().memory


@pytest.fixture
def store(tmp_path, sample_factory):
    """12 attempts, every 4th a failure; visual components obj_crop and patch (conftest's samples)."""
    path = tmp_path / "run.h5"
    with SampleStore.create(path, config={}, seed=0) as s:
        for i in range(12):
            s.append(sample_factory(i))
        s.commit()
    with SampleStore.open(path, "r+") as s:
        yield s


def test_from_store_keeps_ok_samples_in_order(store, cfg, sample_factory):
    memory = AudioVisualMemory.from_store(store, cfg)
    ok_rows = [i for i in range(12) if sample_factory(i).ok]
    assert len(memory) == 9 and memory.rows.tolist() == ok_rows
    assert memory.components == ("obj_crop", "patch")  # paper order of what the store holds
    assert np.array_equal(memory.visual["patch"], np.stack([sample_factory(i).visual["patch"] for i in ok_rows]))
    assert np.array_equal(memory.mcep[2], sample_factory(ok_rows[2]).mcep)
    assert memory.objects.tolist() == [sample_factory(i).object for i in ok_rows]
    assert np.allclose(memory.points, np.stack([sample_factory(i).point for i in ok_rows]))
    first = AudioVisualMemory.from_store(store, cfg, first=4)
    assert first.rows.tolist() == ok_rows[:4]
    stored = {c: memory.visual[c][5:6] for c in memory.components}
    assert memory.uncertainty(stored)[0] == 0.0


def test_growing_matches_loading(store, cfg, sample_factory):
    grown = AudioVisualMemory.from_store(store, cfg, first=5)
    for i in range(12):
        s = sample_factory(i)
        if s.ok and i not in grown.rows:
            grown.add(s, row=i)
    loaded = AudioVisualMemory.from_store(store, cfg)
    queries = {c: np.random.default_rng(0).normal(size=(7, 16)).astype(np.float32) for c in loaded.components}
    assert np.array_equal(grown.rows, loaded.rows)
    assert np.array_equal(grown.uncertainty(queries), loaded.uncertainty(queries))


def test_weights_come_from_argument_then_config_then_store_then_uniform(store, cfg, tmp_path):
    assert AudioVisualMemory.from_store(store, cfg).weights.provenance == {"source": "uniform"}
    store.set_weights(Weights(values={"obj_crop": 2.0, "patch": 3.0}, provenance={"source": "store"}))
    assert AudioVisualMemory.from_store(store, cfg).weights.values == {"obj_crop": 2.0, "patch": 3.0}
    path = tmp_path / "w.yaml"
    write_weights(path, Weights(values={"obj_crop": 5.0, "patch": 7.0}, provenance={}))
    from_file = AudioVisualMemory.from_store(store, dataclasses.replace(cfg, weights=str(path)))
    assert from_file.weights.values == {"obj_crop": 5.0, "patch": 7.0}
    explicit = AudioVisualMemory.from_store(store, dataclasses.replace(cfg, weights=str(path)),
                                            weights={"obj_crop": 1.0, "patch": 0.0})
    assert explicit.weights.values == {"obj_crop": 1.0, "patch": 0.0}


def test_a_store_without_successes_gives_an_empty_memory(tmp_path, cfg, sample_factory):
    with SampleStore.create(tmp_path / "empty.h5", config={}, seed=0) as s:
        s.append(sample_factory(3))  # a failed attempt
        s.commit()
        memory = AudioVisualMemory.from_store(s, cfg)
    assert len(memory) == 0 and memory.components == COMPONENTS


# ---------------------------------------------------------------------- FAISS
def _clustered(n: int, rng: np.random.Generator, centres: np.ndarray) -> dict[str, np.ndarray]:
    label = rng.integers(0, len(centres), n)
    return {c: np.abs(centres[label] + rng.normal(0, 0.3, (n, centres.shape[1]))).astype(np.float32)
            for c in COMPONENTS}


def _memory(cfg, visual):
    from caver_cli.store import Sample

    memory = AudioVisualMemory(cfg)
    for i in range(len(visual["patch"])):
        memory.add(Sample(ok=True, scene="s", scene_index=0, step=i, strategy="curious", t_start=0, t_end=0,
                          visual={c: v[i] for c, v in visual.items()}, mcep=np.zeros((4, 14), np.float32)))
    return memory


def test_faiss_backend_agrees_with_exact_search(cfg):
    pytest.importorskip("faiss")
    rng = np.random.default_rng(0)
    centres = rng.normal(0.5, 1.0, (20, 32))
    stored, queries = _clustered(600, rng, centres), _clustered(200, rng, centres)
    exact = _memory(cfg, stored)
    flat = _memory(dataclasses.replace(cfg, backend="faiss", faiss_index="Flat", faiss_rerank=600), stored)
    u = exact.uncertainty(queries)
    assert np.allclose(flat.uncertainty(queries), u, rtol=1e-6)  # every sample re-ranked: exact
    assert np.array_equal(flat.nearest(queries, k=3).indices, exact.nearest(queries, k=3).indices)
    hnsw = _memory(dataclasses.replace(cfg, backend="faiss", faiss_index="HNSW32", faiss_rerank=32), stored)
    approx = hnsw.uncertainty(queries)
    assert np.all(approx >= u * (1 - 1e-6))  # a subset's minimum is never below the true one
    assert np.mean(np.isclose(approx, u, rtol=1e-6)) > 0.9
    assert np.all(hnsw.uncertainty({c: v[:50] for c, v in stored.items()}) == 0.0)


def test_faiss_index_string_errors_are_config_errors(cfg):
    pytest.importorskip("faiss")
    from caver_cli.errors import ConfigError

    rng = np.random.default_rng(1)
    stored = _clustered(20, rng, rng.normal(size=(3, 8)))
    memory = _memory(dataclasses.replace(cfg, backend="faiss", faiss_index="NoSuchIndex"), stored)
    with pytest.raises(ConfigError, match="not a FAISS index_factory string"):
        memory.uncertainty(stored)
