"""``caver classify``: material classification from vision, audio and both (paper sections 3.5(ii), 4.2, Fig. 5).

Labelled strikes come from a store (its ``material`` column: the simulator's oracle, or a human
annotator through ``--labels FILE.csv``) and are tested on a held-out test set (``caver testset``).
The three classifiers (``classify_models``) see:

* vision: the five visual components, each centred and divided by the RMS norm of its centred rows in
  the training samples (so every component weighs the same, whatever its width), concatenated and
  written in the orthonormal basis of the training samples' span (all directions kept: an exact
  rotation of the training data, which turns a 6400-wide first layer into one as wide as the number
  of samples; what lies outside that span no gradient step on these samples could use);
* audio: MFCC + chroma + log-mel of the clip at the level it was recorded
  (``audio.features.classification_features`` of the peak-aligned clip times its recorded peak), each
  of the 96 channels standardised with the training samples' mean and standard deviation. The clip is
  peak-normalised for MCD, which compares timbre; how loud a strike of the same tool is tells
  materials apart too (a rubber thud is some 20 dB below a metal ring), and the log-mel bands (dB re
  full scale) and MFCC c0 of the clip at its level carry it. Measured on validation test sets
  (docs/classify.md): audio-only accuracy rises in all three environments;
* audiovisual: both (the network starts from the two unimodal ones, see ``classify_models``); a look
  unlike every training look (``VisionInput.typicality``) has its vision counted less.

Every statistic is computed from the training samples of the run alone, never from the test set.
The learning curve (Figure 5) trains every model on the first k samples of ``runs`` random orders of
a store's labelled strikes and reports the class-balanced accuracy (mean recall over the classes the
test set holds, sklearn's ``balanced_accuracy_score``) beside the chance of a uniform random guess
among the classes of the training samples. The figures are drawn by ``classify_plots``; a classifier
saved to disk and used on new strikes is ``classify_saved``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from caver_cli.errors import ClassifierError, DatasetError
from caver_cli.scenes import MATERIAL_CLASSES
from caver_cli.store import SampleStore, TestSetTable

if TYPE_CHECKING:
    from caver_cli.tasks.classify_models import MaterialNet, NetSettings

CLASSES = MATERIAL_CLASSES
"""The paper's six material classes: the classifiers' outputs, in this order."""

SEED_STREAM = 4242  # the curve's random orders and initialisations: a stream of their own
_RANK_TOLERANCE = 1e-12  # Gram eigenvalues below this fraction of the largest are numerical zeros


# ---------------------------------------------------------------------- labelled strikes
@dataclass(frozen=True)
class Strikes:
    """Labelled strikes: visual components, audio features and material class indices (row-aligned)."""

    visual: dict[str, np.ndarray]  # component -> (N, D_k) float32
    audio: np.ndarray  # (N, 96, frames) float32 classification features
    labels: np.ndarray  # (N,) int64 index into CLASSES
    rows: np.ndarray  # (N,) the store rows (or test-set rows) they come from
    points: np.ndarray  # (N, 3) world-frame strike points
    environment: str
    source: str
    sample_rate: int  # of the clips the audio features come from
    unlabelled: int = 0  # successful samples left out for want of a label

    def __len__(self) -> int:
        return len(self.labels)

    def take(self, index: np.ndarray) -> Strikes:
        """The strikes at ``index`` (in that order)."""
        return Strikes(visual={c: v[index] for c, v in self.visual.items()}, audio=self.audio[index],
                       labels=self.labels[index], rows=self.rows[index], points=self.points[index],
                       environment=self.environment, source=self.source, sample_rate=self.sample_rate)

    def class_counts(self) -> dict[str, int]:
        counts = np.bincount(self.labels, minlength=len(CLASSES))
        return {c: int(n) for c, n in zip(CLASSES, counts) if n}


def audio_features(clips: np.ndarray, peaks: np.ndarray, sr: int) -> np.ndarray:
    """``classification_features`` of every peak-normalised clip brought back to its recorded ``peaks``
    (see the module doc): (N, 96, frames) float32."""
    from caver_cli.audio.features import classification_features, classification_shape
    from caver_cli.tasks.classify_models import AudioEncoder

    shape = classification_shape(clips.shape[1])
    if shape[1] < AudioEncoder.min_frames():
        raise ClassifierError(f"clips of {clips.shape[1]} samples give {shape[1]} feature frames, the audio "
                              f"classifier needs {AudioEncoder.min_frames()}",
                              "Record strikes with a longer clip: explore with a larger audio.pre_peak_s + "
                              "audio.post_peak_s (the paper's is 0.11 s)")
    peaks = np.asarray(peaks, np.float32)
    missing = ~(np.isfinite(peaks) & (peaks > 0))
    if missing.any():
        raise ClassifierError(f"{int(missing.sum())} strikes have no recorded peak level",
                              "Record them with this caver (explore / testset make store each strike's peak)")
    out = np.empty((len(clips), *shape), np.float32)
    for i, (clip, peak) in enumerate(zip(clips, peaks)):
        out[i] = classification_features(clip * peak, sr)
    return out


def read_labels(path: Path, ok: np.ndarray) -> dict[int, str]:
    """A labels CSV (header ``row,material``): store row -> material class, every value checked against
    the store's rows (``ok``: which are successful strikes); a blank material adds no label (a sheet from
    ``caver classify label-sheet``, half filled in)."""
    n_rows = len(ok)
    from caver_cli.datasets.csv_table import read_csv_rows

    labels: dict[int, str] = {}
    for n, line in read_csv_rows(path, "labels file", columns=("row", "material"),
                                 missing_hint="Pass a CSV with columns row,material", example="row,material"):
        raw_row, material = (line.get("row") or "").strip(), (line.get("material") or "").strip().lower()
        try:
            row = int(raw_row)
        except ValueError:
            raise DatasetError(f"{path}:{n}: row '{raw_row}' is not an integer",
                               "Rows are the store's sample rows (`caver classify label-sheet` lists them)") from None
        if not 0 <= row < n_rows:
            raise DatasetError(f"{path}:{n}: row {row} is not in the store (it has rows 0..{n_rows - 1})",
                               "Fix the row")
        if not material:
            continue
        if material not in CLASSES:
            raise DatasetError(f"{path}:{n}: unknown material '{material}'", f"Use one of: {', '.join(CLASSES)}")
        if not ok[row]:
            raise DatasetError(f"{path}:{n}: row {row} is a failed attempt, with no strike to learn from",
                               "Label the successful strikes (`caver classify label-sheet` lists them)")
        labels[row] = material
    return labels


def _sample_rate(recorded: dict[str, Any], default: int) -> int:
    """The clip rate a store was made with (its recorded config), else ``default``."""
    return int(recorded.get("audio", {}).get("sample_rate", default))


def load_store(path: Path, *, default_sr: int, labels: Path | None = None) -> Strikes:
    """The successful, labelled strikes of an exploration store, in collection order."""
    with SampleStore.open(path) as store:
        store.require_exploration(ClassifierError)
        n_rows = len(store)
        ok = np.flatnonzero(store.column("ok")) if n_rows else np.zeros(0, np.int64)
        if not len(ok) or not store.has_column("audio/clip") or not store.visual_components:
            raise ClassifierError(f"{path} has no successful strikes to learn from", "Run `caver explore` first")
        material = store.column("material").astype(object)  # labels may be longer than the stored ones
        if labels is not None:
            for row, value in read_labels(labels, store.column("ok")).items():
                material[row] = value
        known = np.isin(material[ok], CLASSES)
        rows = ok[known]
        if not len(rows):
            raise ClassifierError(f"{path} has no material labels on its successful strikes",
                                  "Pass --labels FILE.csv (columns row,material; `caver classify label-sheet` "
                                  "makes one to fill in), or explore with exploration.annotate=oracle")
        sr = _sample_rate(store.config, default_sr)
        return Strikes(visual={c: store.column(f"visual/{c}")[rows] for c in store.visual_components},
                       audio=audio_features(store.column("audio/clip")[rows], store.column("peak")[rows], sr),
                       labels=np.array([CLASSES.index(m) for m in material[rows]], np.int64),
                       rows=rows, points=store.column("point")[rows],
                       environment=str(store.run.get("environment", path.stem)), source=str(path),
                       sample_rate=sr, unlabelled=int(len(ok) - len(rows)))


def load_test(test: TestSetTable, *, sr: int) -> Strikes:
    """A test set's strikes (every one must carry a known material)."""
    material = test.columns["material"].astype(str)
    unknown = sorted(set(material) - set(CLASSES))
    if unknown:
        raise ClassifierError(f"test set '{test.name}' has strikes with unknown materials {unknown}",
                              f"Every test strike needs one of: {', '.join(CLASSES)}")
    return Strikes(visual=test.visual(), audio=audio_features(test.columns["audio/clip"], test.columns["peak"], sr),
                   labels=np.array([CLASSES.index(m) for m in material], np.int64),
                   rows=np.arange(len(test)), points=test.columns["point"],
                   environment=str(test.meta.get("environment", test.name)), source=test.name, sample_rate=sr)


def check_compatible(train: Strikes, test: Strikes) -> None:
    """Same visual components and widths, same audio feature shape (same backbone and clip settings)."""
    if set(train.visual) != set(test.visual):
        raise ClassifierError(f"test set '{test.source}' has visual components {sorted(test.visual)}, "
                              f"{train.source} has {sorted(train.visual)}",
                              "Make the test set with the exploration's vision settings")
    for c in train.visual:
        if train.visual[c].shape[1] != test.visual[c].shape[1]:
            raise ClassifierError(f"test set '{test.source}' and {train.source} have different '{c}' widths "
                                  "(another backbone)", "Make the test set with the exploration's backbone")
    if train.audio.shape[1:] != test.audio.shape[1:] or train.sample_rate != test.sample_rate:
        raise ClassifierError(f"test set '{test.source}' clips give features {test.audio.shape[1:]}, "
                              f"{train.source} {train.audio.shape[1:]}", "Use the same audio clip settings")


# ---------------------------------------------------------------------- inputs, fitted on training samples
@dataclass(frozen=True)
class VisionInput:
    """The vision model's input, fitted on training samples (see the module docstring)."""

    components: tuple[str, ...]
    mean: dict[str, np.ndarray]
    scale: dict[str, float]
    basis: np.ndarray  # (sum D_k, r) orthonormal columns spanning the training samples
    coordinate_scale: float  # RMS of the training coordinates in that basis
    reference_distances: np.ndarray  # (N,) each training look's distance from the affine hull of the others

    @classmethod
    def fit(cls, visual: dict[str, np.ndarray]) -> VisionInput:
        components = tuple(sorted(visual))
        mean = {c: visual[c].mean(axis=0, dtype=np.float64) for c in components}
        scale = {}
        for c in components:
            rms = float(np.sqrt(np.mean(np.sum((visual[c] - mean[c]) ** 2, axis=1))))
            scale[c] = rms if rms > 0 and math.isfinite(rms) else 1.0
        x = _standardise(visual, components, mean, scale)
        # the span's basis from the eigenvectors of the small Gram matrix (N x N, not D x D)
        eigenvalues, vectors = np.linalg.eigh(x @ x.T)
        keep = eigenvalues > max(float(eigenvalues.max(initial=0.0)), 1e-300) * _RANK_TOLERANCE
        basis = (x.T @ vectors[:, keep]) / np.sqrt(eigenvalues[keep])
        if not basis.shape[1]:  # all training samples identical: one constant input
            basis = np.zeros((x.shape[1], 1))
        coords = x @ basis
        rms = float(np.sqrt(np.mean(coords**2)))
        return cls(components, mean, scale, basis, rms if rms > 0 else 1.0,
                   _leave_one_out_distances(eigenvalues, vectors, keep))

    @property
    def width(self) -> int:
        return int(self.basis.shape[1])

    def transform(self, visual: dict[str, np.ndarray]) -> np.ndarray:
        """(N, width) float32 inputs of the vision MLP."""
        x = _standardise(visual, self.components, self.mean, self.scale)
        return ((x @ self.basis) / self.coordinate_scale).astype(np.float32)

    def typicality(self, visual: dict[str, np.ndarray]) -> np.ndarray:
        """(N,) how familiar each look is to the training strikes, as a conformal p-value in (0, 1].

        A look's distance from the affine hull of the training looks is the part of it the vision
        MLP never saw (``transform`` drops it), and the p-value is the share of training looks (with
        one added for the new look, the conformal convention) that lie at least as far from the
        others' hull, each left out in turn. A part the exploration never struck whose look copies a
        struck one of another material (a rubber foot under a ceramic body) scores below every
        training look, while strikes on struck parts score like them (docs/classify.md).
        """
        x = _standardise(visual, self.components, self.mean, self.scale)
        distance = np.linalg.norm(x - (x @ self.basis) @ self.basis.T, axis=1)
        slack = 1e-6 * self.coordinate_scale * math.sqrt(self.width)  # rounding, where the hull fills the space
        reference = self.reference_distances
        return (1 + (reference[None, :] >= distance[:, None] - slack).sum(axis=1)) / (1 + len(reference))

    def to_state(self) -> dict[str, Any]:
        import torch

        return {"components": list(self.components),
                "mean": {c: torch.from_numpy(self.mean[c]) for c in self.components},
                "scale": {c: float(self.scale[c]) for c in self.components}, "basis": torch.from_numpy(self.basis),
                "coordinate_scale": self.coordinate_scale,
                "reference_distances": torch.from_numpy(self.reference_distances)}

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> VisionInput:
        components = tuple(state["components"])
        return cls(components, {c: state["mean"][c].numpy() for c in components},
                   {c: float(state["scale"][c]) for c in components}, state["basis"].numpy(),
                   float(state["coordinate_scale"]), state["reference_distances"].numpy())


def _leave_one_out_distances(eigenvalues: np.ndarray, vectors: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Each centred row's distance from the affine hull of the other rows, from the eigendecomposition
    of their Gram matrix G (``keep``: the non-zero eigenvalues), with no refit per row left out.

    The squared distance is the least c^T G c over coefficients with c_i = 1 summing to zero, which
    is 1 / (G^+)_ii while the all-ones vector is G's only null direction; a row with a share of any
    other null direction (a duplicate, or more rows than dimensions) lies in the others' hull: 0. One
    row alone has no others: infinitely far, so every new look is as typical as it.
    """
    n = len(eigenvalues)
    inverse_diagonal = (vectors[:, keep] ** 2 / eigenvalues[keep]).sum(axis=1)
    other_null_share = (vectors[:, ~keep] ** 2).sum(axis=1) - 1.0 / n
    with np.errstate(divide="ignore"):
        distance = 1.0 / np.sqrt(inverse_diagonal)
    return np.where(other_null_share > 1e-9, 0.0, distance)


def _standardise(visual: dict[str, np.ndarray], components: tuple[str, ...], mean: dict[str, np.ndarray],
                 scale: dict[str, float]) -> np.ndarray:
    return np.concatenate([(np.asarray(visual[c], np.float64) - mean[c]) / scale[c] for c in components], axis=1)


@dataclass(frozen=True)
class AudioInput:
    """Per-channel standardisation of the audio features, fitted on training samples."""

    mean: np.ndarray  # (channels,)
    std: np.ndarray  # (channels,)

    @classmethod
    def fit(cls, audio: np.ndarray) -> AudioInput:
        mean = audio.mean(axis=(0, 2), dtype=np.float64)
        std = audio.std(axis=(0, 2), dtype=np.float64)
        return cls(mean, np.where(std > 1e-6, std, 1.0))

    def transform(self, audio: np.ndarray) -> np.ndarray:
        return ((audio - self.mean[:, None]) / self.std[:, None]).astype(np.float32)

    def to_state(self) -> dict[str, Any]:
        import torch

        return {"mean": torch.from_numpy(self.mean), "std": torch.from_numpy(self.std)}

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> AudioInput:
        return cls(state["mean"].numpy(), state["std"].numpy())


# ---------------------------------------------------------------------- training many runs at once
@dataclass
class Trained:
    """Classifiers trained for several runs at once, with each run's fitted inputs."""

    nets: dict[str, MaterialNet]
    vision_inputs: list[VisionInput]
    audio_inputs: list[AudioInput]
    width: int  # the vision input width all runs are padded to
    novelty_alpha: float  # audiovisual: typicality below which a look's vision counts less (NetSettings)

    def vision_batch(self, strikes: list[Strikes]) -> np.ndarray:
        """(R, N, width) vision inputs of each run's own strikes (zero-padded to the common width)."""
        return _pad([vi.transform(s.visual) for vi, s in zip(self.vision_inputs, strikes)], self.width)

    def audio_batch(self, strikes: list[Strikes]) -> np.ndarray:
        return np.stack([ai.transform(s.audio) for ai, s in zip(self.audio_inputs, strikes)])

    def vision_weight(self, visuals: list[dict[str, np.ndarray]]) -> np.ndarray:
        """(R, N) how much run r's audiovisual model counts each look of ``visuals[r]``: 1 for a look as
        typical as the training strikes', falling in proportion to its typicality below ``novelty_alpha``."""
        if self.novelty_alpha <= 0:
            return np.ones((len(visuals), len(next(iter(visuals[0].values())))), np.float32)
        return np.stack([self.weight_of(vi.typicality(visual)) for vi, visual in zip(self.vision_inputs, visuals)])

    def weight_of(self, typicality: np.ndarray) -> np.ndarray:
        """The vision weight of looks of this typicality: ``min(1, typicality / novelty_alpha)``."""
        if self.novelty_alpha <= 0:
            return np.ones_like(typicality, np.float32)
        return np.minimum(1.0, typicality / self.novelty_alpha).astype(np.float32)

    def probabilities(self, kind: str, strikes: list[Strikes], vision_weight: np.ndarray | None = None) -> np.ndarray:
        """(R, N, K) class probabilities of run r's ``kind`` classifier on ``strikes[r]``; the audiovisual
        one with ``vision_weight`` (R, N) if given, else :meth:`vision_weight` of the strikes' looks."""
        import torch

        from caver_cli.tasks.classify_models import probabilities

        vision = torch.from_numpy(self.vision_batch(strikes)) if kind != "audio" else None
        audio = torch.from_numpy(self.audio_batch(strikes)) if kind != "vision" else None
        weight = None
        if kind == "audiovisual":
            weight = torch.from_numpy(self.vision_weight([s.visual for s in strikes]) if vision_weight is None
                                      else vision_weight)
        return probabilities(self.nets[kind], vision, audio, vision_weight=weight).numpy()


def _pad(blocks: list[np.ndarray], width: int) -> np.ndarray:
    out = np.zeros((len(blocks), blocks[0].shape[0], width), np.float32)
    for r, block in enumerate(blocks):
        out[r, :, :block.shape[1]] = block
    return out


def train_runs(sets: list[Strikes], seeds: list[int], settings: NetSettings | None = None) -> Trained:
    """The three classifiers for each training set (all sets the same size), run ``r`` seeded by ``seeds[r]``."""
    import torch

    from caver_cli.tasks.classify_models import SETTINGS, fit

    settings = settings or SETTINGS
    vision_inputs = [VisionInput.fit(s.visual) for s in sets]
    audio_inputs = [AudioInput.fit(s.audio) for s in sets]
    width = max(vi.width for vi in vision_inputs)
    trained = Trained({}, vision_inputs, audio_inputs, width, settings.novelty_alpha)
    trained.nets = fit(torch.from_numpy(trained.vision_batch(sets)), torch.from_numpy(trained.audio_batch(sets)),
                       torch.from_numpy(np.stack([s.labels for s in sets])), n_classes=len(CLASSES), seeds=seeds,
                       s=settings)
    return trained


# ---------------------------------------------------------------------- scores
def balanced_accuracy(truth: np.ndarray, predicted: np.ndarray) -> float:
    """Mean recall over the classes present in ``truth`` (sklearn's balanced_accuracy_score)."""
    import warnings

    from sklearn.metrics import balanced_accuracy_score

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "y_pred contains classes not in y_true": expected
        return float(balanced_accuracy_score(truth, predicted))


def random_baseline(train_labels: np.ndarray, test_labels: np.ndarray) -> float:
    """Expected class-balanced accuracy of a uniform guess among the training samples' classes: a test
    class the training set holds is recalled with probability 1/m, any other never."""
    seen, tested = set(train_labels.tolist()), set(test_labels.tolist())
    return len(seen & tested) / (len(seen) * len(tested))


def confusion(truth: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    """(K, K) counts: row = true class, column = predicted class."""
    out = np.zeros((len(CLASSES), len(CLASSES)), np.int64)
    np.add.at(out, (truth, predicted), 1)
    return out


# ---------------------------------------------------------------------- the learning curve
@dataclass
class StoreCurve:
    """One store's learning curve against one test set."""

    store: str
    environment: str
    testset: str
    steps: list[int]
    runs: int
    seed: int
    accuracy: dict[str, np.ndarray]  # kind -> (len(steps), runs) class-balanced accuracy
    random: np.ndarray  # (len(steps), runs)
    confusion: np.ndarray  # (K, K) audiovisual, final k, summed over runs
    samples: int
    train_classes: dict[str, int]
    test_classes: dict[str, int]
    vision_discounted: np.ndarray  # (len(steps),) share of test looks whose vision counted less than fully
    unlabelled: int = 0
    skipped_steps: list[int] = field(default_factory=list)


def default_steps(n: int, every: int = 10) -> list[int]:
    """10, 20, ... up to n, and n itself."""
    return sorted({*range(every, n + 1, every), n})


def run_orders(n: int, runs: int, seed: int) -> list[np.ndarray]:
    """The runs' random orders of n samples (run r's order depends only on seed and r)."""
    return [np.random.default_rng([seed, SEED_STREAM, r]).permutation(n) for r in range(runs)]


def learning_curve(train: Strikes, test: Strikes, *, runs: int, steps: list[int] | None, seed: int,
                   progress: Any = None, settings: NetSettings | None = None) -> StoreCurve:
    """Class-balanced test accuracy of every model trained on the first k samples of ``runs`` random orders."""
    from caver_cli.tasks.classify_models import KINDS, SETTINGS, deterministic

    settings = settings or SETTINGS
    check_compatible(train, test)
    n = len(train)
    wanted = default_steps(n) if steps is None else sorted(set(steps))
    used = steps_for(n, steps)
    if not used:
        raise ClassifierError(f"{train.source} has {n} labelled strikes, fewer than every step {wanted}",
                              f"Use --steps up to {n}")
    orders = run_orders(n, runs, seed)
    accuracy = {kind: np.zeros((len(used), runs)) for kind in KINDS}
    chance = np.zeros((len(used), runs))
    discounted = np.zeros(len(used))
    matrix = np.zeros((len(CLASSES), len(CLASSES)), np.int64)
    for i, k in enumerate(used):
        sets = [train.take(order[:k]) for order in orders]
        seeds = [int(np.random.SeedSequence([seed, SEED_STREAM, r, k]).generate_state(1)[0]) for r in range(runs)]
        with deterministic(settings.threads):
            trained = train_runs(sets, seeds, settings=settings)
            weight = trained.vision_weight([test.visual] * runs)
            predictions = {kind: trained.probabilities(kind, [test] * runs, weight).argmax(axis=2) for kind in KINDS}
        discounted[i] = float((weight < 1).mean())
        for kind, predicted in predictions.items():
            accuracy[kind][i] = [balanced_accuracy(test.labels, p) for p in predicted]
        if k == used[-1]:
            matrix = sum(confusion(test.labels, p) for p in predictions["audiovisual"])
        chance[i] = [random_baseline(s.labels, test.labels) for s in sets]
        if progress:
            progress()
    return StoreCurve(store=train.source, environment=train.environment, testset=test.source, steps=used,
                      runs=runs, seed=seed, accuracy=accuracy, random=chance, confusion=matrix,
                      vision_discounted=discounted, samples=n,
                      train_classes=train.class_counts(), test_classes=test.class_counts(),
                      unlabelled=train.unlabelled, skipped_steps=[k for k in wanted if k > n])


def store_environment(path: Path) -> str:
    """The environment a store explored (its run record), else its file name."""
    with SampleStore.open(path) as store:
        return str(store.run.get("environment", path.stem))


def match_testsets(stores: list[Path], specs: list[str]) -> dict[Path, TestSetTable]:
    """Each store's test set: the only one given, else the one of its environment among those given,
    else ``runs/<environment>-testset.h5``. A spec is a file or a test-set name inside the stores."""
    from caver_cli.tasks.testset import default_testset_path, load_testset

    environments = {store: store_environment(store) for store in stores}
    if specs:
        tables = [load_testset(spec, stores)[1] for spec in specs]
        if len(tables) == 1:
            return {store: tables[0] for store in stores}
        by_env = {str(t.meta.get("environment", t.name)): t for t in tables}
        if len(by_env) < len(tables):
            raise ClassifierError("two of the test sets given are of one environment",
                                  "Pass one test set per environment")
        unused = sorted(set(by_env) - set(environments.values()))
        if unused:
            raise ClassifierError(f"no store given explored environment {', '.join(map(repr, unused))} of the "
                                  "test sets given", "Pass one test set per store's environment")
        missing = [f"'{env}' ({store})" for store, env in environments.items() if env not in by_env]
        if missing:
            raise ClassifierError(f"no test set given for environment {', '.join(missing)}",
                                  f"The test sets given are of {', '.join(sorted(by_env))}; pass one per environment")
        return {store: by_env[env] for store, env in environments.items()}
    out = {}
    for store, env in environments.items():
        path = default_testset_path(env)
        if not path.exists():
            raise ClassifierError(f"no test set for environment '{env}' ({store}): {path} does not exist",
                                  f"Make one with `caver testset make --scene {env}`, or pass --testset FILE")
        out[store] = load_testset(str(path), [])[1]
    return out


def load_pairs(stores: list[Path], tests: dict[Path, TestSetTable], labels: dict[Path, Path], *,
               default_sr: int) -> list[tuple[Strikes, Strikes]]:
    """(training strikes, test strikes) of every store; a test set shared by stores is featurised once."""
    from caver_cli.tasks.testset import check_testset_matches

    featurised: dict[int, Strikes] = {}
    pairs = []
    for path in stores:
        table = tests[path]
        with SampleStore.open(path) as store:
            check_testset_matches(store, table)
        train = load_store(path, default_sr=default_sr, labels=labels.get(path))
        if id(table) not in featurised:
            featurised[id(table)] = load_test(table, sr=train.sample_rate)
        check_compatible(train, featurised[id(table)])
        pairs.append((train, featurised[id(table)]))
    return pairs


def steps_for(n: int, steps: list[int] | None) -> list[int]:
    """The sample counts a curve over ``n`` strikes evaluates (``steps`` beyond n are left out)."""
    return [k for k in (default_steps(n) if steps is None else sorted(set(steps))) if k <= n]


def curve_to_dict(c: StoreCurve) -> dict[str, Any]:
    """A curve as plain data: every run's accuracy (steps x runs), and mean and std per step."""
    per_kind = {**c.accuracy, "random": c.random}
    return {"store": c.store, "environment": c.environment, "testset": c.testset, "runs": c.runs, "seed": c.seed,
            "samples": c.samples, "unlabelled": c.unlabelled, "steps": c.steps, "skipped_steps": c.skipped_steps,
            "train_classes": c.train_classes, "test_classes": c.test_classes,
            "mean": {kind: v.mean(axis=1).tolist() for kind, v in per_kind.items()},
            "std": {kind: v.std(axis=1).tolist() for kind, v in per_kind.items()},
            "accuracy": {kind: v.tolist() for kind, v in per_kind.items()},
            "vision_discounted": c.vision_discounted.tolist(),
            "confusion_final": {"classes": list(CLASSES), "counts": c.confusion.tolist(), "model": "audiovisual",
                                "k": c.steps[-1]}}


def summarise(curves: list[StoreCurve]) -> list[dict[str, Any]]:
    """Per environment and k: mean and spread (std, min, max over all runs of its stores) per model."""
    from caver_cli.tasks.classify_models import KINDS

    rows = []
    for env in sorted({c.environment for c in curves}):
        mine = [c for c in curves if c.environment == env]
        for k in sorted(set.intersection(*(set(c.steps) for c in mine))):
            row: dict[str, Any] = {"environment": env, "k": k, "runs": sum(c.runs for c in mine)}
            for kind in (*KINDS, "random"):
                values = np.concatenate([(c.random if kind == "random" else c.accuracy[kind])[c.steps.index(k)]
                                         for c in mine])
                row[kind] = {"mean": float(values.mean()), "std": float(values.std()), "min": float(values.min()),
                             "max": float(values.max())}
            rows.append(row)
    return rows
