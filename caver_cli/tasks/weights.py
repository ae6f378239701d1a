"""Aligning audio and visual distances (paper section 3.2): weights w_k so that d_v predicts the MCD.

    d_v(x_i, x_j) = sum_k w_k d_k(i, j),    d_k(i, j) = || f_k(x_i) - f_k(x_j) ||_2 / sigma_k

``sigma_k`` is the memory's own normalisation (``memory.normalisation``: the median pairwise
distance of component k over the samples, computed by ``AudioVisualMemory``), so fitted weights mean
at run time exactly what they meant here: the memory divides by its own sigma_k and multiplies by
w_k. Fitting on unnormalised distances would instead bake this data set's feature scales into w.

Pairs of samples are drawn within one object (``fit_weights.within_object_fraction``) and across two.
On training pairs, MCD (dB, the configured c0 convention) is regressed on the K distances with an
intercept: non-negative least squares (d_v must stay a non-negative sum of distances; these are the
weights written) and plain least squares (the paper's "linear regression", reported beside it; its
weights may be negative). Components whose distances are identical on every training pair (on
ObjectFolder, part = whole object, so part_mask == obj_mask and part_crop == obj_crop) cannot be told
apart: they are fitted as one and share its weight equally.

Held-out scores come from cross-validation over ``fit_weights.folds`` folds (``split: objects``:
every object is held out once with the others of its fold; ``samples``: single points). A fold fits
on pairs of its training samples only and is scored on pairs that involve a held-out sample (its
partner may be any sample): how well d_v ranks a new object's distances to what the memory already
holds. Scores are R^2 of the MCD each model predicts and the Spearman rank correlation between d_v
and MCD (what nearest-neighbour retrieval and U(x) depend on: both ignore the scale and offset of
d_v), averaged over the folds. "uniform" is w_k = 1 (every normalised component counts equally, the
memory's default); its R^2 uses the best affine map of its d_v fitted on the fold's training pairs.
The weights written are the fit on pairs of all samples.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from caver_cli.errors import ConfigError, FitError
from caver_cli.store import Weights

if TYPE_CHECKING:
    from caver_cli.config import CaverConfig, FitWeightsConfig
    from caver_cli.memory import AudioVisualMemory

MIN_PAIRS = 10
_PAIR_BLOCK = 256  # pairs gathered at once (256 x 1280 float32 = 1.3 MB: cache-sized)


@dataclass(frozen=True)
class Pairs:
    """Sample index pairs (P,) and whether each lies within one object."""

    i: np.ndarray
    j: np.ndarray
    within: np.ndarray

    def __len__(self) -> int:
        return len(self.i)


@dataclass(frozen=True)
class LinearFit:
    """MCD ~ intercept + weights . d (dB)."""

    weights: np.ndarray
    intercept: float

    def predict(self, distances: np.ndarray) -> np.ndarray:
        return distances @ self.weights + self.intercept


@dataclass(frozen=True)
class WeightFit:
    """A fit and its scores: ``scores[split][model][metric]`` with split ``held_out`` (mean over the folds;
    ``spearman_folds`` lists each fold's) or ``train`` (the final fit on its own pairs), model ``uniform``,
    ``nnls`` or ``least_squares``, metric ``r2`` or ``spearman``."""

    components: tuple[str, ...]
    scales: dict[str, float]
    nnls: LinearFit
    least_squares: LinearFit
    shared: list[list[str]]
    scores: dict[str, dict[str, dict[str, float]]]
    counts: dict[str, int]

    def weights(self, provenance: dict[str, Any]) -> Weights:
        """The non-negative weights as a weights file's content, with the fit's provenance."""
        values = {c: float(w) for c, w in zip(self.components, self.nnls.weights)}
        return Weights(values=values, provenance={**provenance, **self.summary()})

    @property
    def worse_than_uniform(self) -> bool:
        """Whether the written weights predict held-out MCD worse (lower R^2) than uniform ones: too few
        samples or objects to fit them, and a script should know."""
        held = self.scores["held_out"]
        return bool(held["nnls"]["r2"] < held["uniform"]["r2"])

    def summary(self) -> dict[str, Any]:
        """Plain data: what a weights file's provenance and a ``--json`` report carry."""
        return {"normalisation_sigma": {c: float(s) for c, s in self.scales.items()},
                "intercept_db": float(self.nnls.intercept),
                "least_squares": {"weights": {c: float(w) for c, w in zip(self.components, self.least_squares.weights)},
                                  "intercept_db": float(self.least_squares.intercept)},
                "shared": [list(g) for g in self.shared],
                "counts": dict(self.counts),
                "worse_than_uniform": self.worse_than_uniform,
                "scores": {s: {m: {k: _plain(v) for k, v in metrics.items()} for m, metrics in models.items()}
                           for s, models in self.scores.items()}}


def check_config(cfg: FitWeightsConfig) -> None:
    """Reject fit_weights values that cannot work, naming the key."""
    problems = []
    if cfg.pairs < MIN_PAIRS:
        problems.append(f"fit_weights.pairs must be at least {MIN_PAIRS}, got {cfg.pairs}")
    if not 0.0 <= cfg.within_object_fraction <= 1.0:
        problems.append(f"fit_weights.within_object_fraction must lie in [0, 1], got {cfg.within_object_fraction}")
    for key, least in (("folds", 2), ("views", 1), ("points_per_view", 1)):
        if getattr(cfg, key) < least:
            problems.append(f"fit_weights.{key} must be at least {least}, got {getattr(cfg, key)}")
    for key in ("max_object_size_m", "depth_tolerance_m", "render_s", "contact_tolerance_m"):
        if not getattr(cfg, key) > 0:
            problems.append(f"fit_weights.{key} must be positive, got {getattr(cfg, key)}")
    if problems:
        raise ConfigError(problems[0], "Fix it in your --config file or --set")


# ---------------------------------------------------------------------- pairs
def assign_folds(objects: np.ndarray, cfg: FitWeightsConfig, rng: np.random.Generator) -> np.ndarray:
    """Fold number (N,) of every sample: whole objects, or single samples, dealt round-robin in random order."""
    objects = np.asarray(objects)
    names, code = np.unique(objects, return_inverse=True)
    if cfg.split == "objects":
        if len(names) < 3:
            raise FitError(f"holding out whole objects needs at least 3 objects, the samples cover {len(names)}",
                           "Add objects, or --set fit_weights.split=samples")
        folds = min(cfg.folds, len(names))
        of_object = np.empty(len(names), np.int64)
        of_object[rng.permutation(len(names))] = np.arange(len(names)) % folds
        return of_object[code]
    if len(objects) < 2 * cfg.folds:
        raise FitError(f"{len(objects)} samples are too few for {cfg.folds} folds", "Collect more samples")
    return rng.permutation(len(objects)) % cfg.folds


def sample_pairs(first: np.ndarray, partners: np.ndarray, objects: np.ndarray, n: int, within_fraction: float,
                 rng: np.random.Generator) -> Pairs:
    """``n`` pairs (i, j): i from the sample indices ``first``, j != i from ``partners``; a
    ``within_fraction`` share with j on i's object, the rest on another object (all of one kind when
    the other is impossible). i is uniform over the samples that can take part, j uniform given i."""
    first, partners = np.unique(first), np.unique(partners)
    _, code = np.unique(np.asarray(objects), return_inverse=True)
    pools = {int(g): partners[code[partners] == g] for g in np.unique(code[partners])}
    same = np.array([len(pools.get(int(g), ())) for g in code[first]], np.int64)
    same -= np.isin(first, partners)  # i is not its own partner
    can_within = first[same >= 1]
    can_across = first[len(partners) - same - np.isin(first, partners) >= 1]
    if not len(can_within) and not len(can_across):
        raise FitError(f"no pair can be formed from {len(first)} and {len(partners)} samples", "Collect more samples")
    n_within = 0 if not len(can_within) else (n if not len(can_across) else int(round(n * within_fraction)))
    i_parts, j_parts = [], []
    if n_within:
        a = rng.choice(can_within, size=n_within)
        b = np.empty(n_within, np.int64)
        for g in np.unique(code[a]):
            rows = np.flatnonzero(code[a] == g)
            pool = pools[int(g)]
            inside = np.isin(a[rows], pool)
            pick = np.floor(rng.random(len(rows)) * (len(pool) - inside)).astype(np.int64)
            b[rows] = pool[pick + (inside & (pick >= np.searchsorted(pool, a[rows])))]  # step over i itself
        i_parts.append(a)
        j_parts.append(b)
    if n > n_within:
        a = rng.choice(can_across, size=n - n_within)
        b = rng.choice(partners, size=n - n_within)
        while np.any(clash := code[a] == code[b]):  # redraw partners on i's object (each i has others)
            b[clash] = rng.choice(partners, size=int(clash.sum()))
        i_parts.append(a)
        j_parts.append(b)
    i, j = np.concatenate(i_parts), np.concatenate(j_parts)
    return Pairs(i=i, j=j, within=code[i] == code[j])


def pair_distances(visual: dict[str, np.ndarray], scales: dict[str, float], components: Sequence[str],
                   pairs: Pairs) -> np.ndarray:
    """d_k(i, j) of every pair and component: float64 (P, K)."""
    out = np.empty((len(pairs), len(components)))
    for k, c in enumerate(components):
        x = np.ascontiguousarray(visual[c], np.float32)
        for start, diff in _pair_differences(x, pairs):
            out[start:start + len(diff), k] = np.sqrt(np.einsum("ij,ij->i", diff, diff))
        out[:, k] /= scales[c]
    return out


def paired_mcd(mcep: np.ndarray, pairs: Pairs, *, include_c0: bool) -> np.ndarray:
    """MCD (dB) between the MCEPs of each pair: float64 (P,) (the definition of ``caver_cli.audio.mcd.mcd``)."""
    from caver_cli.audio.mcd import MCD_CONST

    bank = np.ascontiguousarray(np.asarray(mcep, np.float32)[:, :, 0 if include_c0 else 1:])
    n, frames, dims = bank.shape
    out = np.empty(len(pairs))
    for start, diff in _pair_differences(bank.reshape(n, frames * dims), pairs):
        squared = (diff * diff).reshape(len(diff), frames, dims).sum(axis=2)
        out[start:start + len(diff)] = np.sqrt(squared).mean(axis=1, dtype=np.float64)
    return MCD_CONST * out


def _pair_differences(x: np.ndarray, pairs: Pairs):  # noqa: ANN202 - a generator of (start, (m, D) block)
    """``x[i] - x[j]`` for consecutive blocks of pairs, in two reused buffers of ``_PAIR_BLOCK`` rows: small
    enough to stay in cache, and no fresh allocation per block (gathering is memory-bound)."""
    rows = min(_PAIR_BLOCK, max(1, len(pairs)))
    a = np.empty((rows, x.shape[1]), x.dtype)
    b = np.empty_like(a)
    for start in range(0, len(pairs), rows):
        m = min(rows, len(pairs) - start)
        np.take(x, pairs.i[start:start + m], axis=0, out=a[:m])
        np.take(x, pairs.j[start:start + m], axis=0, out=b[:m])
        np.subtract(a[:m], b[:m], out=a[:m])
        yield start, a[:m]


# ---------------------------------------------------------------------- regression
def fit_nnls(distances: np.ndarray, mcd: np.ndarray) -> LinearFit:
    """min ||mcd - b - D w|| with w >= 0 and a free intercept b (NNLS on centred data is exact for it)."""
    from scipy.optimize import nnls

    mean_d, mean_y = distances.mean(axis=0), float(mcd.mean())
    weights, _ = nnls(distances - mean_d, mcd - mean_y)
    return LinearFit(weights=weights, intercept=mean_y - float(mean_d @ weights))


def fit_least_squares(distances: np.ndarray, mcd: np.ndarray) -> LinearFit:
    """Ordinary least squares with an intercept (minimum-norm solution when columns are dependent)."""
    design = np.concatenate([distances, np.ones((len(distances), 1))], axis=1)
    coef, *_ = np.linalg.lstsq(design, mcd, rcond=None)
    return LinearFit(weights=coef[:-1], intercept=float(coef[-1]))


def r2_score(predicted: np.ndarray, actual: np.ndarray) -> float:
    total = float(np.sum((actual - actual.mean()) ** 2))
    return 1.0 - float(np.sum((actual - predicted) ** 2)) / total if total > 0 else float("nan")


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman's rank correlation (NaN when either side is constant)."""
    from scipy.stats import spearmanr

    if np.ptp(a) == 0 or np.ptp(b) == 0:
        return float("nan")
    return float(spearmanr(a, b).statistic)


def fit_weights(memory: AudioVisualMemory, cfg: FitWeightsConfig, *, include_c0: bool,
                rng: np.random.Generator) -> WeightFit:
    """Cross-validate and fit the weights on the memory's samples (module docstring)."""
    check_config(cfg)
    if len(memory) < 2:
        raise FitError(f"{len(memory)} samples: nothing to pair", "Collect more samples")
    components, objects = memory.components, memory.objects
    scales, visual, mcep = memory.scales, memory.visual, memory.mcep

    def measured(pairs: Pairs) -> tuple[np.ndarray, np.ndarray]:
        return pair_distances(visual, scales, components, pairs), paired_mcd(mcep, pairs, include_c0=include_c0)

    everyone = np.arange(len(memory))
    fold = assign_folds(objects, cfg, rng)
    per_fold: list[dict[str, dict[str, float]]] = []
    for f in range(int(fold.max()) + 1):
        train = np.flatnonzero(fold != f)
        d_train, y_train = measured(sample_pairs(train, train, objects, cfg.pairs, cfg.within_object_fraction, rng))
        test_pairs = sample_pairs(np.flatnonzero(fold == f), everyone, objects, max(MIN_PAIRS, cfg.pairs // cfg.folds),
                                  cfg.within_object_fraction, rng)
        per_fold.append(_scores(_models(d_train, y_train), *measured(test_pairs)))
    all_pairs = sample_pairs(everyone, everyone, objects, cfg.pairs, cfg.within_object_fraction, rng)
    d_all, y_all = measured(all_pairs)
    models = _models(d_all, y_all)
    if not np.any(models["nnls"].weights > 0):
        raise FitError("no visual component's distance grows with the MCD: every non-negative weight is 0",
                       "Check the samples' features and audio, or draw more pairs")
    held_out = {m: {k: float(np.nanmean([s[m][k] for s in per_fold])) for k in ("r2", "spearman")}
                for m in per_fold[0]}
    for m in held_out:
        held_out[m]["spearman_folds"] = [s[m]["spearman"] for s in per_fold]
    counts = {"samples": len(memory), "objects": len(np.unique(objects)), "folds": len(per_fold),
              "pairs": len(all_pairs), "within_object_pairs": int(all_pairs.within.sum()),
              "distinct_pairs": len(np.unique(np.sort(np.stack([all_pairs.i, all_pairs.j], axis=1), axis=1), axis=0)),
              "held_out_pairs_per_fold": max(MIN_PAIRS, cfg.pairs // cfg.folds)}
    groups = _identical_columns(d_all)
    return WeightFit(components=tuple(components), scales=dict(scales), nnls=models["nnls"],
                     least_squares=models["least_squares"], shared=[[components[k] for k in g] for g in groups
                                                                     if len(g) > 1],
                     scores={"held_out": held_out, "train": _scores(models, d_all, y_all)}, counts=counts)


def _models(distances: np.ndarray, mcd: np.ndarray) -> dict[str, LinearFit]:
    """The uniform (affine-scaled), NNLS and least-squares models fitted on these pairs."""
    groups = _identical_columns(distances)
    unique = distances[:, [g[0] for g in groups]]
    k = distances.shape[1]
    scale = fit_least_squares(distances.sum(axis=1, keepdims=True), mcd)
    return {"uniform": LinearFit(weights=np.full(k, scale.weights[0]), intercept=scale.intercept),
            "nnls": _expand(fit_nnls(unique, mcd), groups, k),
            "least_squares": _expand(fit_least_squares(unique, mcd), groups, k)}


def _scores(models: dict[str, LinearFit], distances: np.ndarray, mcd: np.ndarray) -> dict[str, dict[str, float]]:
    """R^2 and Spearman of every model on these pairs (uniform ranks by the plain sum of distances)."""
    out = {}
    for name, model in models.items():
        ranking = distances.sum(axis=1) if name == "uniform" else distances @ model.weights
        out[name] = {"r2": r2_score(model.predict(distances), mcd), "spearman": spearman(ranking, mcd)}
    return out


def _identical_columns(distances: np.ndarray) -> list[list[int]]:
    """Column groups whose values are equal on every row (each group listed once, in column order)."""
    groups: list[list[int]] = []
    for k in range(distances.shape[1]):
        for g in groups:
            if np.array_equal(distances[:, g[0]], distances[:, k]):
                g.append(k)
                break
        else:
            groups.append([k])
    return groups


def _expand(fit: LinearFit, groups: list[list[int]], n: int) -> LinearFit:
    """A fit on one column per group, as weights of all ``n`` columns (a group shares its weight equally)."""
    weights = np.zeros(n)
    for w, g in zip(fit.weights, groups):
        weights[g] = w / len(g)
    return LinearFit(weights=weights, intercept=fit.intercept)


# ---------------------------------------------------------------------- runs
@dataclass(frozen=True)
class FitRun:
    """A fit and where its samples came from (``source``: dataset or store, objects, skipped objects)."""

    fit: WeightFit
    source: dict[str, Any]

    def weights(self) -> Weights:
        return self.fit.weights({"source": "fit-weights", **self.source})

    def report(self) -> dict[str, Any]:
        """The command's ``--json`` document (``out`` is added by the command)."""
        return {"weights": self.weights().values, "source": self.source, **self.fit.summary()}


def fit_dataset(config: CaverConfig, root: str | Path, *, fmt: str = "auto", objects: str | None = None,
                seed: int = 0, save_samples: str | Path | None = None,
                progress: Callable[[str], None] | None = None) -> FitRun:
    """Render and encode an ObjectFolder data set's objects (``caver_cli.datasets.samples``), then fit.

    ``save_samples`` writes the samples as a store, so ``fit_store`` can refit without rendering again.
    """
    from caver_cli.datasets.objectfolder import open_dataset
    from caver_cli.datasets.samples import collect_samples

    check_config(config.fit_weights)
    dataset = open_dataset(root, fmt, objects)
    rng = np.random.default_rng(seed)
    collection = collect_samples(dataset, config, rng=rng, progress=progress)
    if not collection.samples:
        reasons = "; ".join(f"{k}: {v}" for k, v in list(collection.skipped.items())[:3])
        raise FitError(f"no object of {dataset.root} gave a sample ({reasons})", "See fit_weights in the config")
    if save_samples is not None:
        _save(collection.samples, save_samples, config, seed, {"source": "fit-weights", "dataset": str(dataset.root),
                                                               "format": dataset.format})
    memory = _memory(config, collection.samples)
    source = {"dataset": str(dataset.root), "format": dataset.format, "objects": collection.objects,
              "skipped": collection.skipped, **_settings(config, seed)}
    return FitRun(fit=fit_weights(memory, config.fit_weights, include_c0=config.audio.mcd_include_c0, rng=rng),
                  source=source)


def fit_store(config: CaverConfig, path: str | Path, *, seed: int = 0) -> FitRun:
    """Fit on a store's successful samples (their stored visual components and MCEPs)."""
    from caver_cli.memory import AudioVisualMemory, uniform_weights
    from caver_cli.store import SampleStore

    check_config(config.fit_weights)
    with SampleStore.open(path) as store:
        store.require_exploration(FitError)
        memory = AudioVisualMemory.from_store(store, config.memory,
                                              weights=uniform_weights(store.visual_components or ()))
    if len(memory) < 2:
        raise FitError(f"{path} has {len(memory)} successful samples: nothing to pair", "Explore first")
    source = {"store": str(path), "objects": sorted(set(memory.objects.tolist())), **_settings(config, seed)}
    return FitRun(fit=fit_weights(memory, config.fit_weights, include_c0=config.audio.mcd_include_c0,
                                  rng=np.random.default_rng(seed)), source=source)


def _settings(config: CaverConfig, seed: int) -> dict[str, Any]:
    """What the weights' meaning depends on: the features, their normalisation, the MCD and the fit."""
    import datetime

    from caver_cli import __version__

    fit = config.fit_weights
    return {"backbone": config.vision.backbone, "normalisation": config.memory.normalisation,
            "mcd_include_c0": config.audio.mcd_include_c0, "split": fit.split, "folds": fit.folds,
            "pairs": fit.pairs, "within_object_fraction": fit.within_object_fraction, "seed": seed,
            "caver_version": __version__,
            "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")}


def _memory(config: CaverConfig, samples: Sequence[Any]) -> AudioVisualMemory:
    from caver_cli.memory import COMPONENTS, AudioVisualMemory, uniform_weights

    memory = AudioVisualMemory(config.memory, COMPONENTS, weights=uniform_weights(COMPONENTS))
    for sample in samples:
        memory.add(sample)
    return memory


def _save(samples: Sequence[Any], path: str | Path, config: CaverConfig, seed: int, run: dict[str, Any]) -> None:
    """Write the samples as a new store (one commit)."""
    from caver_cli.store import SampleStore

    with SampleStore.create(path, config=config.to_dict(), seed=seed, run=run,
                            capacity=max(config.store.initial_capacity, len(samples))) as store:
        for sample in samples:
            store.append(sample)
        store.commit()


def _plain(value: Any) -> Any:
    """A score as plain float (or list of floats) for YAML and JSON."""
    return [float(v) for v in value] if isinstance(value, (list, tuple)) else float(value)
