"""Fitting the distance weights: pairs, per-pair distances and MCD, the regressions, and the meaning of the
weights at run time (the memory's d_v with fitted weights is the fitted d_v)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from caver_cli.audio.mcd import mcd
from caver_cli.config import load_config
from caver_cli.errors import ConfigError, FitError
from caver_cli.memory import COMPONENTS, AudioVisualMemory, uniform_weights
from caver_cli.store import Sample, Weights
from caver_cli.tasks.weights import (
    Pairs,
    check_config,
    fit_least_squares,
    fit_nnls,
    fit_weights,
    pair_distances,
    paired_mcd,
    sample_pairs,
    spearman,
)

CFG = load_config()


def synthetic_memory(n_objects: int = 8, per_object: int = 12, seed: int = 0,
                     weights: Weights | None = None) -> AudioVisualMemory:
    """Objects whose sound is set by a hidden 'shape' that obj_mask sees (plus noise), obj_crop sees
    weakly, and patch does not see at all; part = whole object, as on ObjectFolder."""
    rng = np.random.default_rng(seed)
    memory = AudioVisualMemory(CFG.memory, COMPONENTS, weights=weights or uniform_weights())
    step = 0
    sound_of_shape = rng.normal(size=(4, 22 * 14))  # the same physics for every object
    for o in range(n_objects):
        shape = rng.normal(size=4)
        timbre = (shape @ sound_of_shape).reshape(22, 14) * 0.3
        mask = np.concatenate([shape, np.zeros(28)]) * 3 + 0.3 * rng.normal(size=32)
        crop = rng.normal(size=32) + np.concatenate([shape, np.zeros(28)])
        for _ in range(per_object):
            point = rng.normal(size=(22, 14)) * 0.15
            visual = {"obj_mask": mask + 0.05 * rng.normal(size=32), "obj_crop": crop + 0.05 * rng.normal(size=32),
                      "patch": rng.normal(size=32) * rng.lognormal(0.0, 0.8)}  # local look: unrelated to sound
            visual["part_mask"], visual["part_crop"] = visual["obj_mask"], visual["obj_crop"]
            memory.add(Sample(ok=True, scene="s", scene_index=0, step=step, strategy="dataset", t_start=0.0,
                              t_end=0.0, object=f"obj{o}", part="whole", material="wood",
                              visual={k: v.astype(np.float32) for k, v in visual.items()},
                              mcep=(timbre + point).astype(np.float32)))
            step += 1
    return memory


def test_pairs_respect_objects_and_pools():
    objects = np.repeat(np.array(["a", "b", "c", "d"]), 5)
    rng = np.random.default_rng(1)
    pairs = sample_pairs(np.arange(20), np.arange(20), objects, 1000, 0.3, rng)
    assert len(pairs) == 1000 and pairs.within.sum() == 300
    assert np.all(pairs.i != pairs.j)
    assert np.all((objects[pairs.i] == objects[pairs.j]) == pairs.within)
    # a fold's held-out pairs: i among the held-out samples, j anywhere
    held = np.arange(15, 20)
    pairs = sample_pairs(held, np.arange(20), objects, 400, 0.5, rng)
    assert np.isin(pairs.i, held).all() and not np.isin(pairs.j, held).all() and np.all(pairs.i != pairs.j)
    assert np.unique(pairs.j[~pairs.within]).size == 15  # partners spread over the other objects
    # one object only: every pair lies within it; one sample per object: every pair across
    assert sample_pairs(np.arange(5), np.arange(5), objects, 50, 0.2, rng).within.all()
    assert not sample_pairs(np.array([0, 5, 10]), np.array([0, 5, 10]), objects, 50, 0.9, rng).within.any()
    with pytest.raises(FitError, match="no pair can be formed"):
        sample_pairs(np.array([0]), np.array([0]), objects, 10, 0.5, rng)


def test_pair_distances_and_mcd_match_the_definitions():
    memory = synthetic_memory(n_objects=3, per_object=4)
    rng = np.random.default_rng(2)
    pairs = Pairs(i=rng.integers(0, 12, 50), j=rng.integers(0, 12, 50), within=np.zeros(50, bool))
    scales = memory.scales
    d = pair_distances(memory.visual, scales, COMPONENTS, pairs)
    for p in (0, 17, 49):
        for k, c in enumerate(COMPONENTS):
            want = np.linalg.norm(memory.visual[c][pairs.i[p]].astype(float) - memory.visual[c][pairs.j[p]]) / scales[c]
            assert d[p, k] == pytest.approx(want, rel=1e-5)
    y = paired_mcd(memory.mcep, pairs, include_c0=False)
    y0 = paired_mcd(memory.mcep, pairs, include_c0=True)
    for p in (0, 17, 49):
        assert y[p] == pytest.approx(mcd(memory.mcep[pairs.i[p]], memory.mcep[pairs.j[p]]), abs=1e-4)
        assert y0[p] == pytest.approx(mcd(memory.mcep[pairs.i[p]], memory.mcep[pairs.j[p]], include_c0=True), abs=1e-4)


def test_fitted_weights_mean_the_same_in_the_memory():
    """d_v that the memory computes at run time with the fitted weights is exactly the fitted sum_k w_k d_k."""
    memory = synthetic_memory(n_objects=4, per_object=5)
    w = {"obj_mask": 2.0, "part_mask": 2.0, "obj_crop": 0.5, "part_crop": 0.5, "patch": 0.1}
    weighted = synthetic_memory(n_objects=4, per_object=5, weights=Weights(values=w, provenance={}))
    assert weighted.scales == pytest.approx(memory.scales)  # the same normalisation as in the fit
    queries = {c: memory.visual[c][:3] for c in COMPONENTS}
    matrix = weighted.distance_matrix(queries)
    i, j = np.repeat(np.arange(3), len(memory)), np.tile(np.arange(len(memory)), 3)
    d = pair_distances(memory.visual, memory.scales, COMPONENTS, Pairs(i=i, j=j, within=np.zeros(len(i), bool)))
    np.testing.assert_allclose(matrix.ravel(), d @ np.array([w[c] for c in COMPONENTS]), rtol=1e-5, atol=1e-5)


def test_nnls_and_least_squares_recover_a_planted_relation():
    rng = np.random.default_rng(3)
    d = rng.random((2000, 3))
    y = 4.0 + 2.0 * d[:, 0] + 0.5 * d[:, 2] - 1.0 * d[:, 1] + 0.01 * rng.normal(size=2000)
    ls = fit_least_squares(d, y)
    np.testing.assert_allclose(ls.weights, [2.0, -1.0, 0.5], atol=0.01)
    assert ls.intercept == pytest.approx(4.0, abs=0.01)
    nn = fit_nnls(d, y)
    assert np.all(nn.weights >= 0) and nn.weights[1] == 0.0
    residual = y - nn.predict(d)
    assert abs(residual.mean()) < 1e-9  # the free intercept is optimal for the constrained weights


def test_fit_finds_the_informative_component_and_beats_uniform():
    memory = synthetic_memory()
    cfg = dataclasses.replace(CFG.fit_weights, pairs=6000)
    fit = fit_weights(memory, cfg, include_c0=False, rng=np.random.default_rng(4))
    w = dict(zip(fit.components, fit.nnls.weights))
    assert w["obj_mask"] == w["part_mask"] and w["obj_crop"] == w["part_crop"]  # indistinguishable: shared
    assert fit.shared == [["obj_mask", "part_mask"], ["obj_crop", "part_crop"]]
    assert w["obj_mask"] > 5 * max(w["patch"], 1e-9) and w["obj_mask"] > w["obj_crop"]
    held = fit.scores["held_out"]
    assert held["nnls"]["spearman"] > held["uniform"]["spearman"] + 0.02
    assert held["nnls"]["r2"] > held["uniform"]["r2"] + 0.1
    assert fit.summary()["worse_than_uniform"] is False
    overfitted = {"held_out": {**held, "nnls": {**held["nnls"], "r2": held["uniform"]["r2"] - 0.01}}}
    assert dataclasses.replace(fit, scores={**fit.scores, **overfitted}).summary()["worse_than_uniform"] is True
    assert len(held["nnls"]["spearman_folds"]) == fit.counts["folds"] == 4
    assert fit.counts["pairs"] == 6000 and fit.counts["within_object_pairs"] == 3000
    assert 0 < fit.counts["distinct_pairs"] <= fit.counts["samples"] * (fit.counts["samples"] - 1) // 2
    weights = fit.weights({"source": "fit-weights"})
    assert weights.provenance["scores"]["held_out"]["uniform"]["spearman"] == held["uniform"]["spearman"]
    assert set(weights.values) == set(COMPONENTS) and all(v >= 0 for v in weights.values.values())


def test_fit_is_deterministic_for_a_seed():
    memory = synthetic_memory(n_objects=5, per_object=6)
    cfg = dataclasses.replace(CFG.fit_weights, pairs=500)
    a, b = (fit_weights(memory, cfg, include_c0=False, rng=np.random.default_rng(9)) for _ in range(2))
    np.testing.assert_array_equal(a.nnls.weights, b.nnls.weights)
    assert a.scores == b.scores


def test_too_few_objects_and_bad_settings_are_one_line():
    memory = synthetic_memory(n_objects=2, per_object=6)
    with pytest.raises(FitError) as info:
        fit_weights(memory, CFG.fit_weights, include_c0=False, rng=np.random.default_rng(0))
    assert "needs at least 3 objects, the samples cover 2" in info.value.one_line()
    assert "fit_weights.split=samples" in info.value.one_line()
    samples = dataclasses.replace(CFG.fit_weights, split="samples", pairs=200)
    fit = fit_weights(memory, samples, include_c0=False, rng=np.random.default_rng(0))
    assert fit.counts["objects"] == 2 and np.isfinite(fit.scores["held_out"]["nnls"]["spearman"])
    with pytest.raises(ConfigError, match=r"fit_weights.within_object_fraction must lie in \[0, 1\], got 1.5"):
        check_config(dataclasses.replace(CFG.fit_weights, within_object_fraction=1.5))
    with pytest.raises(ConfigError, match="fit_weights.folds must be at least 2"):
        check_config(dataclasses.replace(CFG.fit_weights, folds=1))


def test_spearman_is_nan_for_constant_input():
    assert np.isnan(spearman(np.ones(5), np.arange(5.0)))
    assert spearman(np.arange(5.0), np.arange(5.0) ** 3) == pytest.approx(1.0)
