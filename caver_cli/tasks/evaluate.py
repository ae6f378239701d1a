"""``caver evaluate-mcd``: how fast exploration learns to predict sounds (paper section 4.1, Figure 4).

For k = 1..N successful samples in collection order, every active test point's sound is predicted by
vision -> audio retrieval from the first k samples (the nearest stored sample under d_v, exactly as
:class:`~caver_cli.memory.AudioVisualMemory` retrieves it: the run's weights, sigma_k recomputed from
the first k samples), and the curve is the mean MCD from the predicted to the true test MCEP. Test
points of a scene are active from the first sample of that scene on.

The curves of all k come from one pass: per-component distance matrices (test x stored and stored x
stored) are computed once, and each k only re-weights and takes an argmin over its first k columns.
``curve_by_memory`` rebuilds the memory for every k instead: the reference the fast path is tested
against, and the benchmark's baseline.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from caver_cli.errors import StoreError
from caver_cli.store import SampleStore, TestSetTable

if TYPE_CHECKING:
    from caver_cli.config import CaverConfig, MemoryConfig

_SCALE_SAMPLES = 512  # the memory's sigma subset size (caver_cli/memory.py)
BOOTSTRAP = 10_000


@dataclass
class RunCurve:
    """One run's MCD curve against a test set."""

    store: str
    environment: str
    strategy: str
    seed: int
    mcd: np.ndarray  # (N,): mean MCD over active test points with the first k = 1..N samples
    scene_of_sample: np.ndarray  # (N,) scene index of the k-th successful sample
    per_object_final: dict[str, float] = field(default_factory=dict)
    per_object_mean: dict[str, float] = field(default_factory=dict)
    random_clip_mcd: float = float("nan")  # ceiling: a random stored clip (final memory)
    best_possible_mcd: float = float("nan")  # floor: the stored clip nearest in MCD (perfect retrieval)

    @property
    def auc(self) -> float:
        """Mean of the curve over k (dB): the area under it divided by its length."""
        return float(self.mcd.mean())

    def boundaries(self) -> list[int]:
        """Sample counts k at which a new scene begins (the paper's dashed lines)."""
        change = np.flatnonzero(np.diff(self.scene_of_sample)) + 1
        return [int(c) for c in change]


def _pairwise(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Euclidean distances between rows (float64)."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    sq = np.einsum("ij,ij->i", a, a)[:, None] + np.einsum("ij,ij->i", b, b)[None, :] - 2.0 * a @ b.T
    return np.sqrt(np.maximum(sq, 0.0))


def _sigma(stored_pairwise: np.ndarray, stored: np.ndarray, k: int, normalisation: str) -> float:
    """sigma_k of one component for a memory of the first k samples (the memory's rule)."""
    if normalisation == "none":
        return 1.0
    subset = np.unique(np.linspace(0, k - 1, min(k, _SCALE_SAMPLES)).round().astype(np.int64))
    if len(subset) >= 2:
        block = stored_pairwise[np.ix_(subset, subset)]
        value = float(np.median(block[np.triu_indices(len(subset), 1)]))
    else:
        value = float(np.median(np.linalg.norm(np.asarray(stored[subset], np.float64), axis=1)))
    return value if value > 0 and np.isfinite(value) else 1.0


def _store_arrays(store: SampleStore) -> dict[str, Any]:
    store.require_exploration()
    ok = np.flatnonzero(store.column("ok"))
    if not len(ok):
        raise StoreError(f"{store.path} has no successful samples to evaluate", "Run `caver explore` first")
    return {"visual": {c: store.column(f"visual/{c}")[ok] for c in store.visual_components},
            "mcep": store.column("audio/mcep")[ok], "scene_index": store.column("scene_index")[ok]}


def _check_compatible(store: SampleStore, test: TestSetTable) -> None:
    from caver_cli.tasks.testset import check_testset_matches

    check_testset_matches(store, test)
    missing = set(store.visual_components) - set(test.visual())
    if missing:
        raise StoreError(f"test set '{test.name}' lacks the store's visual components {sorted(missing)}",
                         "Make the test set with the same vision settings as the exploration")
    for c in store.visual_components:
        if test.visual()[c].shape[1] != store.column(f"visual/{c}").shape[1]:
            raise StoreError(f"test set '{test.name}' and {store.path} have different '{c}' widths "
                             "(another backbone)", "Make the test set with the exploration's backbone")


def curve(store_path: Path, test: TestSetTable, memory_cfg: MemoryConfig, *, include_c0: bool) -> RunCurve:
    """The MCD curve of one run (vectorised over k)."""
    from caver_cli.audio.mcd import mcd_matrix

    with SampleStore.open(store_path) as store:
        _check_compatible(store, test)
        arrays = _store_arrays(store)
        weights = store.weights()
        run = store.run
        seed = store.seed
    components = [c for c in arrays["visual"] if (weights is None or weights.values.get(c, 1.0) > 0)]
    w = {c: 1.0 if weights is None else float(weights.values.get(c, 1.0)) for c in components}
    test_visual = test.visual()
    n_test, n = len(test), len(arrays["mcep"])
    to_test = {c: _pairwise(test_visual[c], arrays["visual"][c]) for c in components}
    among = {c: _pairwise(arrays["visual"][c], arrays["visual"][c]) for c in components}
    audio = mcd_matrix(test.columns["audio/mcep"], arrays["mcep"], include_c0=include_c0)
    test_scene = test.columns["scene_index"]
    objects = test.columns["object"]
    out = np.empty(n)
    per_object: dict[str, list[float]] = defaultdict(list)
    rows = np.arange(n_test)
    for k in range(1, n + 1):
        dist = np.zeros((n_test, k))
        for c in components:
            dist += (w[c] / _sigma(among[c], arrays["visual"][c], k, memory_cfg.normalisation)) * to_test[c][:, :k]
        nearest = np.argmin(dist, axis=1)
        errors = audio[rows, nearest]
        active = test_scene <= arrays["scene_index"][k - 1]
        out[k - 1] = errors[active].mean() if active.any() else np.nan
        for obj in np.unique(objects[active]):
            per_object[str(obj)].append(float(errors[active & (objects == obj)].mean()))
    # after the loop, errors and active are those of the whole run (k = N)
    final = {str(o): float(errors[active & (objects == o)].mean()) for o in np.unique(objects[active])}
    return RunCurve(store=str(store_path), environment=run.get("environment", "?"), strategy=run.get("strategy", "?"),
                    seed=seed, mcd=out, scene_of_sample=arrays["scene_index"], per_object_final=final,
                    per_object_mean={o: float(np.mean(v)) for o, v in per_object.items()},
                    random_clip_mcd=float(audio[active].mean()),
                    best_possible_mcd=float(audio[active].min(axis=1).mean()))


def curve_by_memory(store_path: Path, test: TestSetTable, memory_cfg: MemoryConfig, *, include_c0: bool) -> np.ndarray:
    """The same curve by rebuilding an AudioVisualMemory of the first k samples for every k (slow)."""
    from caver_cli.audio.mcd import mcd
    from caver_cli.memory import AudioVisualMemory

    with SampleStore.open(store_path) as store:
        n = int(store.column("ok").sum())
        scene = store.column("scene_index")[store.column("ok")]
        out = np.empty(n)
        for k in range(1, n + 1):
            memory = AudioVisualMemory.from_store(store, memory_cfg, first=k)
            active = np.flatnonzero(test.columns["scene_index"] <= scene[k - 1])
            errors = []
            for i in active:
                predicted = memory.predict_audio({c: v[i:i + 1] for c, v in test.visual().items()}, k=1)
                errors.append(mcd(predicted.mcep[0], test.columns["audio/mcep"][i], include_c0=include_c0))
            out[k - 1] = np.mean(errors)
    return out


def retrieval_floor(test: TestSetTable, *, include_c0: bool) -> dict[str, float]:
    """The error of perfect vision: each test strike predicted by another test strike on the same part
    (its nearest in MCD): the strike-to-strike variation no retrieval from vision can remove. Each
    run's own floor (the stored clip nearest in MCD) is ``RunCurve.best_possible_mcd``."""
    from caver_cli.audio.mcd import mcd_matrix

    m = mcd_matrix(test.columns["audio/mcep"], test.columns["audio/mcep"], include_c0=include_c0)
    np.fill_diagonal(m, np.inf)
    key = np.char.add(np.char.add(test.columns["object"].astype(str), "/"), test.columns["part"].astype(str))
    same_part = np.where(key[:, None] == key[None, :], m, np.inf).min(axis=1)
    return {"same_part": float(same_part[np.isfinite(same_part)].mean())}


def paired_comparison(curves: list[RunCurve], *, reference: str = "curious", seed: int = 0) -> list[dict[str, Any]]:
    """Per environment and baseline: AUC(reference) - AUC(baseline) paired by seed, with a bootstrap
    95 % interval over seeds (negative = the reference learns faster)."""
    rng = np.random.default_rng(seed)
    by = {(c.environment, c.strategy, c.seed): c for c in curves}
    rows = []
    for env in sorted({c.environment for c in curves}):
        for other in sorted({c.strategy for c in curves if c.environment == env} - {reference}):
            seeds = sorted(s for (e, st, s) in by if e == env and st == reference and (e, other, s) in by)
            if not seeds:
                continue
            n = min(min(len(by[(env, reference, s)].mcd), len(by[(env, other, s)].mcd)) for s in seeds)
            diff = np.array([by[(env, reference, s)].mcd[:n].mean() - by[(env, other, s)].mcd[:n].mean()
                             for s in seeds])
            boot = diff[rng.integers(0, len(diff), (BOOTSTRAP, len(diff)))].mean(axis=1)
            rows.append({"environment": env, "reference": reference, "baseline": other, "runs": len(seeds),
                         "mean_auc_difference_db": float(diff.mean()),
                         "ci95_db": [float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))],
                         "reference_better_in": int((diff < 0).sum())})
    return rows


def summarise(curves: list[RunCurve], at: tuple[int, ...] = (1, 10, 25, 50, 100)) -> list[dict[str, Any]]:
    """Per environment and strategy: mean (and std over runs) MCD at a few k, and the AUC."""
    groups: dict[tuple[str, str], list[RunCurve]] = defaultdict(list)
    for c in curves:
        groups[(c.environment, c.strategy)].append(c)
    rows = []
    for (env, strategy), runs in sorted(groups.items()):
        n = min(len(r.mcd) for r in runs)
        stack = np.stack([r.mcd[:n] for r in runs])
        objects = sorted({o for r in runs for o in r.per_object_final})
        rows.append({
            "environment": env, "strategy": strategy, "runs": len(runs), "samples": n,
            "mcd_at": {str(k): float(stack[:, k - 1].mean()) for k in (*at, n) if k <= n},
            "auc_db": float(stack.mean(axis=1).mean()), "auc_std_db": float(stack.mean(axis=1).std()),
            "per_object_final_db": {o: float(np.nanmean([r.per_object_final.get(o, np.nan) for r in runs]))
                                    for o in objects},
            "random_clip_db": float(np.mean([r.random_clip_mcd for r in runs])),
            "best_possible_db": float(np.mean([r.best_possible_mcd for r in runs])),
        })
    return rows


def plot_curves(curves: list[RunCurve], out: Path, floors: dict[str, dict[str, float]] | None = None) -> Path:
    """Figure 4 of the paper: one panel per environment, one line (mean, +-1 std band) per strategy,
    dashed lines at scene boundaries."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    envs = sorted({c.environment for c in curves})
    fig, axes = plt.subplots(1, len(envs), figsize=(4.6 * len(envs), 3.4), squeeze=False)
    colours = {"curious": "tab:red", "random": "tab:blue", "cycling": "tab:green"}
    for ax, env in zip(axes[0], envs):
        mine = [c for c in curves if c.environment == env]
        for strategy in sorted({c.strategy for c in mine}, key=lambda s: (s != "curious", s)):
            runs = [c for c in mine if c.strategy == strategy]
            n = min(len(r.mcd) for r in runs)
            stack = np.stack([r.mcd[:n] for r in runs])
            k = np.arange(1, n + 1)
            mean, std = stack.mean(axis=0), stack.std(axis=0)
            label = f"{'CAVER (curious)' if strategy == 'curious' else strategy} (n={len(runs)})"
            ax.plot(k, mean, color=colours.get(strategy), label=label, linewidth=1.6)
            ax.fill_between(k, mean - std, mean + std, color=colours.get(strategy), alpha=0.18, linewidth=0)
        for b in mine[0].boundaries():
            ax.axvline(b + 0.5, color="0.4", linestyle="--", linewidth=0.8)
        if floors and env in floors:
            ax.axhline(floors[env]["same_part"], color="0.2", linestyle=":", linewidth=1,
                       label="floor: same-part strike")
        ax.set_title(env)
        ax.set_xlabel("interaction points sampled")
        ax.set_ylabel("audio prediction error, MCD (dB)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=150)
    plt.close(fig)
    return out


def evaluate(stores: list[Path], test_for: dict[str, TestSetTable], config: CaverConfig) -> dict[str, Any]:
    """Curves of every store against its environment's test set, summaries, comparisons, floors."""
    curves = []
    for path in stores:
        with SampleStore.open(path) as store:
            env = store.run.get("environment", "?")
        test = test_for.get(env) or test_for.get("*")
        if test is None:
            raise StoreError(f"no test set for environment '{env}' ({path})", "Pass --testset FILE")
        curves.append(curve(path, test, config.memory, include_c0=config.audio.mcd_include_c0))
    floors = {}
    for env in {c.environment for c in curves}:
        test = test_for.get(env) or test_for["*"]
        floors[env] = retrieval_floor(test, include_c0=config.audio.mcd_include_c0)
    return {"curves": curves, "summary": summarise(curves), "comparison": paired_comparison(curves),
            "floors": floors}
