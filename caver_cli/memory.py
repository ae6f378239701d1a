"""AudioVisualMemory: the KNN audiovisual representation S = {(x, f(x), a(x))} (paper section 3.2-3.3).

Distance between visual features (paper eq. 2), with per-component normalisation:

    d_v(x, s) = sum_k  w_k * || f_k(x) - f_k(s) ||_2 / sigma_k

* ``w_k``: the distance weights, from (first that exists) the ``weights`` argument, the YAML file
  ``memory.weights`` (written by ``caver fit-weights``), the store's recorded ``/weights``, or 1 for
  every component.
* ``sigma_k`` (``memory.normalisation: median``): the median distance between two stored samples'
  component k (over all pairs of an evenly spaced subset of at most 512 samples, so it is exact up
  to that size and deterministic), so that every component contributes distances of the same
  typical size whatever the scale of its features: a uniform w means "each component counts
  equally". With fewer than two samples (no pairs yet) sigma_k is the median norm of the stored
  vectors. ``none`` sets sigma_k = 1 (the fitted weights then carry the scale). sigma is recomputed
  whenever the memory changes, so d_v is always a function of the current contents.

Uncertainty (eq. 3) is U(x) = min over stored s of d_v(x, s); an empty memory gives +inf.

Exact search (``memory.backend: numpy``): every component is stored centred and pre-multiplied by
w_k / sigma_k, so d_v is a plain sum of Euclidean distances. Squared distances come from one
float32 GEMM per component (||q||^2 + ||s||^2 - 2 q.s), chunked over queries to keep the
two temporaries at ~32 MB each; the few best stored samples per query are then re-scored with direct
differences, so the returned distances are exact (a stored point is at distance 0, not at the
~1e-3 that cancellation in the expansion leaves) and the order is exact except between samples
whose distances agree to float32 rounding. The optional FAISS backend (extra ``faiss``) searches
an index over the concatenated pre-scaled components (``memory.faiss_index``, an index_factory
string) for ``memory.faiss_rerank`` neighbours under that proxy metric and re-scores them exactly:
its U(x) is never below the exact one and equals it when the true nearest sample is among them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from caver_cli.config import MemoryConfig, read_yaml
from caver_cli.errors import AudioError, ConfigError, EmptyMemoryError
from caver_cli.store import Weights

if TYPE_CHECKING:
    from caver_cli.store import Sample, SampleStore

COMPONENTS = ("obj_mask", "part_mask", "obj_crop", "part_crop", "patch")
"""The visual components in paper order (the same names as ``caver_cli.vision.features``)."""

_SCALE_SAMPLES = 512  # samples whose pairwise distances define sigma_k
_CHUNK_ELEMENTS = 8_000_000  # query rows x stored samples per distance block (32 MB of float32)
_REFINE_EXTRA = 3  # approximate neighbours re-scored beyond k


@dataclass(frozen=True)
class Neighbours:
    """The k nearest stored samples of each query: memory indices and exact d_v, nearest first."""

    indices: np.ndarray
    distances: np.ndarray


@dataclass(frozen=True)
class AudioPrediction:
    """Vision -> audio: the neighbours, the predicted MCEP (n, T, D) and the nearest sample's clip."""

    indices: np.ndarray
    distances: np.ndarray
    mcep: np.ndarray
    clip: np.ndarray | None


@dataclass(frozen=True)
class AudioMatch:
    """Audio -> vision: stored samples ranked by MCD to the query (best first), with what they are."""

    indices: np.ndarray
    mcd: np.ndarray
    points: np.ndarray
    objects: np.ndarray
    parts: np.ndarray
    materials: np.ndarray


# ---------------------------------------------------------------------- weights
def uniform_weights(components: Sequence[str] = COMPONENTS) -> Weights:
    """w_k = 1 for every component: each counts equally after normalisation."""
    return Weights(values={c: 1.0 for c in components}, provenance={"source": "uniform"})


def read_weights(path: str | Path) -> Weights:
    """Read a weights file::

        weights: {obj_mask: 0.8, part_mask: 1.1, obj_crop: 0.3, part_crop: 0.5, patch: 1.4}
        provenance: {source: fit-weights, ...}     # optional, free-form
    """
    data = read_yaml(Path(path))
    if not isinstance(data, dict) or not isinstance(data.get("weights"), dict):
        raise ConfigError(f"{path}: a weights file must have a 'weights' mapping of component -> number",
                          "Write it with `caver fit-weights`")
    provenance = data.get("provenance") or {}
    if not isinstance(provenance, dict):
        raise ConfigError(f"{path}: 'provenance' must be a mapping")
    values = {}
    for name, value in data["weights"].items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path}: weight '{name}' must be a number, got {value!r}")
        values[str(name)] = float(value)
    return Weights(values=values, provenance={"file": str(path), **provenance})


def write_weights(path: str | Path, weights: Weights) -> None:
    """Write ``weights`` in the format :func:`read_weights` reads."""
    import yaml

    Path(path).write_text(yaml.safe_dump({"weights": dict(weights.values), "provenance": weights.provenance},
                                         sort_keys=False), encoding="utf-8")


def resolve_weights(cfg: MemoryConfig, components: Sequence[str], store: SampleStore | None = None,
                    explicit: Weights | Mapping[str, float] | None = None) -> Weights:
    """The weights in force: ``explicit``, else ``cfg.weights``, else the store's, else uniform."""
    if explicit is not None:
        weights = explicit if isinstance(explicit, Weights) else Weights(
            values={k: float(v) for k, v in explicit.items()}, provenance={"source": "argument"})
    elif cfg.weights is not None:
        weights = read_weights(cfg.weights)
    elif store is not None and store.weights() is not None:
        weights = store.weights()
    else:
        weights = uniform_weights(components)
    _check_weights(weights, components)
    return weights


def _check_weights(weights: Weights, components: Sequence[str]) -> None:
    source = weights.provenance.get("file") or weights.provenance.get("source", "weights")
    missing = [c for c in components if c not in weights.values]
    unknown = [c for c in weights.values if c not in components]
    if missing or unknown:
        raise ConfigError(f"{source}: weights must name exactly the components {', '.join(components)}"
                          + (f"; missing {', '.join(missing)}" if missing else "")
                          + (f"; unknown {', '.join(unknown)}" if unknown else ""), "Fix the weights file")
    bad = {k: v for k, v in weights.values.items() if not (np.isfinite(v) and v >= 0)}
    if bad:
        raise ConfigError(f"{source}: weights must be finite and >= 0 (d_v is a weighted sum of distances), "
                          f"got {bad}", "Fit them with non-negative least squares")


# ---------------------------------------------------------------------- the memory
class AudioVisualMemory:
    """Stored samples' visual components, MCEPs, clips, points and labels, with search both ways."""

    def __init__(self, cfg: MemoryConfig, components: Sequence[str] = COMPONENTS,
                 weights: Weights | Mapping[str, float] | None = None) -> None:
        self.cfg = cfg
        self.components = tuple(components)
        self.weights = resolve_weights(cfg, self.components, explicit=weights)
        self._n = 0
        self._visual: dict[str, np.ndarray] = {}
        self._mcep: np.ndarray | None = None
        self._clip: np.ndarray | None = None
        self._point: np.ndarray | None = None
        self._labels: dict[str, list[str]] = {"object": [], "part": [], "material": []}
        self._rows: list[int] = []
        self._prepared: _Prepared | None = None
        self._faiss: Any = None

    # ------------------------------------------------------------------ building
    @classmethod
    def from_store(cls, store: SampleStore, cfg: MemoryConfig, *, first: int | None = None,
                   weights: Weights | Mapping[str, float] | None = None) -> AudioVisualMemory:
        """The store's successful samples in collection order (only the first ``first`` of them)."""
        stored = store.visual_components
        components = [c for c in COMPONENTS if c in stored] + sorted(set(stored) - set(COMPONENTS))
        components = components or list(COMPONENTS)
        memory = cls(cfg, components, weights=resolve_weights(cfg, components, store, weights))
        if not len(store):
            return memory
        rows = np.flatnonzero(store.column("ok"))
        if first is not None:
            rows = rows[:max(0, first)]
        if not len(rows) or not stored:
            return memory
        memory._extend(
            visual={c: store.column(f"visual/{c}")[rows] for c in components},
            mcep=store.column("audio/mcep")[rows],
            clip=store.column("audio/clip")[rows] if store.has_column("audio/clip") else None,
            point=store.column("point")[rows],
            labels={k: store.column(k)[rows].tolist() for k in ("object", "part", "material")},
            rows=rows.tolist())
        return memory

    def add(self, sample: Sample, row: int = -1) -> int:
        """Add one successful sample (``row``: its store row, -1 if none); returns its memory index."""
        if not sample.ok or sample.visual is None or sample.mcep is None:
            raise ValueError("only successful samples with visual features and an MCEP join the memory")
        self._extend(visual={c: np.asarray(sample.visual[c], np.float32)[None] for c in self.components},
                     mcep=np.asarray(sample.mcep, np.float32)[None],
                     clip=None if sample.clip is None else np.asarray(sample.clip, np.float32)[None],
                     point=np.asarray(sample.point, np.float64).reshape(1, 3),
                     labels={"object": [sample.object], "part": [sample.part], "material": [sample.material]},
                     rows=[row])
        return self._n - 1

    def _extend(self, *, visual: dict[str, np.ndarray], mcep: np.ndarray, clip: np.ndarray | None,
                point: np.ndarray, labels: dict[str, list[str]], rows: list[int]) -> None:
        n = len(mcep)
        for c in self.components:
            if c not in visual:
                raise ValueError(f"sample lacks visual component '{c}'")
            if self._n and visual[c].shape[1:] != self._visual[c].shape[1:]:
                raise ConfigError(f"visual component '{c}' has {visual[c].shape[1]} dimensions, the memory "
                                  f"holds {self._visual[c].shape[1]}", "Use the backbone the memory was built with")
        if self._n and mcep.shape[1:] != self._mcep.shape[1:]:
            raise AudioError(f"MCEP of shape {mcep.shape[1:]} does not match the memory's {self._mcep.shape[1:]}",
                             "Use the audio settings the memory was built with")
        self._visual = {c: _grow(self._visual.get(c), self._n, np.asarray(visual[c], np.float32))
                        for c in self.components}
        self._mcep = _grow(self._mcep, self._n, np.asarray(mcep, np.float32))
        if clip is not None and (self._n == 0 or self._clip is not None):
            self._clip = _grow(self._clip, self._n, np.asarray(clip, np.float32))
        else:
            self._clip = None  # some samples came without a clip: clips are not available
        self._point = _grow(self._point, self._n, np.asarray(point, np.float64).reshape(-1, 3))
        for key in self._labels:
            self._labels[key] += list(labels[key])
        self._rows += list(rows)
        self._n += n
        self._prepared = None
        self._faiss = None

    # ------------------------------------------------------------------ contents
    def __len__(self) -> int:
        return self._n

    @property
    def visual(self) -> dict[str, np.ndarray]:
        """Stored components, name -> (N, D_k) float32."""
        return {c: self._visual[c][:self._n] for c in self.components} if self._n else {}

    @property
    def mcep(self) -> np.ndarray:
        return self._require()._mcep[:self._n]

    @property
    def clip(self) -> np.ndarray | None:
        return None if self._clip is None else self._clip[:self._n]

    @property
    def points(self) -> np.ndarray:
        return np.zeros((0, 3)) if self._point is None else self._point[:self._n]

    @property
    def objects(self) -> np.ndarray:
        return np.array(self._labels["object"], dtype=str)

    @property
    def parts(self) -> np.ndarray:
        return np.array(self._labels["part"], dtype=str)

    @property
    def materials(self) -> np.ndarray:
        return np.array(self._labels["material"], dtype=str)

    @property
    def rows(self) -> np.ndarray:
        """Store row of each stored sample (-1 for samples added without one)."""
        return np.array(self._rows, dtype=np.int64)

    @property
    def scales(self) -> dict[str, float]:
        """sigma_k of every component under the current contents."""
        return dict(self._state().scale)

    # ------------------------------------------------------------------ vision -> vision / audio
    def uncertainty(self, features: Mapping[str, np.ndarray]) -> np.ndarray:
        """U(x) = min_s d_v(x, s) for a batch of candidates (name -> (n, D_k)); +inf when empty."""
        n = _batch_size(features, self.components)
        if not self._n:
            return np.full(n, np.inf)
        return self.nearest(features, k=1).distances[:, 0]

    def nearest(self, features: Mapping[str, np.ndarray], k: int = 1) -> Neighbours:
        """The ``k`` stored samples nearest to each query under d_v (exact distances, nearest first)."""
        self._require()
        k = max(1, min(int(k), self._n))
        state = self._state()
        queries = state.prepare(features, self.components, self._visual)
        if self.cfg.backend == "faiss":
            pool = self._faiss_pool(state, queries, k)
        else:
            pool = _approximate_pool(state, queries, _batch_size(features, self.components),
                                     min(self._n, k + _REFINE_EXTRA))
        exact = state.exact(queries, pool)
        order = np.lexsort((pool, exact), axis=1)[:, :k]
        return Neighbours(indices=np.take_along_axis(pool, order, 1), distances=np.take_along_axis(exact, order, 1))

    def distance_matrix(self, features: Mapping[str, np.ndarray]) -> np.ndarray:
        """d_v from every query to every stored sample: float64 (n, N), by direct differences."""
        self._require()
        state = self._state()
        queries = state.prepare(features, self.components, self._visual)
        n = _batch_size(features, self.components)
        return state.exact(queries, np.broadcast_to(np.arange(self._n), (n, self._n)))

    def predict_audio(self, features: Mapping[str, np.ndarray], k: int | None = None,
                      weighting: Literal["uniform", "distance"] | None = None) -> AudioPrediction:
        """The sound of each query point: the MCEP of its nearest stored sample (``k`` = 1, the paper),
        or the average of its k nearest, uniform or inverse-distance weighted. ``clip`` is the
        nearest sample's recorded clip (waveforms are not averaged: their phases would cancel)."""
        k = self.cfg.k if k is None else k
        weighting = weighting or self.cfg.weighting
        found = self.nearest(features, k=k)
        bank = self.mcep
        if found.indices.shape[1] == 1:
            mcep = bank[found.indices[:, 0]]
        else:
            w = _neighbour_weights(found.distances, weighting)
            mcep = np.einsum("nk,nktd->ntd", w, bank[found.indices].astype(np.float64)).astype(np.float32)
        clip = None if self._clip is None else self.clip[found.indices[:, 0]]
        return AudioPrediction(indices=found.indices, distances=found.distances, mcep=mcep, clip=clip)

    # ------------------------------------------------------------------ audio -> vision
    def match_audio(self, mcep: np.ndarray, *, top: int | None = None, include_c0: bool = False) -> AudioMatch:
        """Stored samples ranked by MCD (dB) of their MCEP to the query (T, D) MCEP, best first."""
        from caver_cli.audio.mcd import mcd_to_many

        bank = self.mcep
        query = np.asarray(mcep, np.float32)
        if query.shape != bank.shape[1:]:
            raise AudioError(f"query MCEP has shape {query.shape}, the memory's clips have {bank.shape[1:]}",
                             "Extract it with the same audio settings (clip window, frame period, order)")
        mcd = mcd_to_many(query, bank, include_c0=include_c0)
        order = np.argsort(mcd, kind="stable")[: (self._n if top is None else max(1, top))]
        return AudioMatch(indices=order, mcd=mcd[order], points=self.points[order], objects=self.objects[order],
                          parts=self.parts[order], materials=self.materials[order])

    # ------------------------------------------------------------------ embeddings for classifiers
    def embedding(self, kind: Literal["visual", "audio", "audiovisual"] = "audiovisual",
                  visual: Mapping[str, np.ndarray] | None = None, mcep: np.ndarray | None = None) -> np.ndarray:
        """Feature vectors for classifiers: the stored samples' (no ``visual``/``mcep`` given) or the
        given ones'. The visual part concatenates every component centred and divided by sigma_k
        (unweighted: a classifier learns its own weights); the audio part is the flattened MCEP,
        centred and divided by its own median pairwise distance, so both parts have comparable spread.
        """
        state = self._state()
        blocks = []
        if kind in ("visual", "audiovisual"):
            feats = self.visual if visual is None else visual
            _batch_size(feats, self.components)
            blocks += [(np.asarray(feats[c], np.float32) - state.mean[c]) / state.scale[c] for c in self.components]
        if kind in ("audio", "audiovisual"):
            bank = self.mcep if mcep is None else np.asarray(mcep, np.float32)
            if bank.shape[1:] != self.mcep.shape[1:]:
                raise AudioError(f"MCEPs of shape {bank.shape[1:]} do not match the memory's {self.mcep.shape[1:]}")
            flat = bank.reshape(len(bank), -1)
            blocks.append((flat - state.audio_mean) / state.audio_scale)
        if not blocks:
            raise ValueError(f"kind must be visual, audio or audiovisual, not {kind!r}")
        return np.concatenate(blocks, axis=1).astype(np.float32)

    # ------------------------------------------------------------------ internals
    def _require(self) -> AudioVisualMemory:
        if not self._n:
            raise EmptyMemoryError("the audiovisual memory is empty: no successful samples",
                                   "Explore first (`caver explore`), or check the store's failures")
        return self

    def _state(self) -> _Prepared:
        self._require()
        if self._prepared is None:
            self._prepared = _Prepared.build(self)
        return self._prepared

    def _faiss_pool(self, state: _Prepared, queries: dict[str, np.ndarray], k: int) -> np.ndarray:
        try:
            import faiss
        except ImportError:
            raise ConfigError("memory.backend is 'faiss' but faiss is not installed",
                              "pip install 'caver[faiss]', or --set memory.backend=numpy") from None
        if self._faiss is None:
            data = state.concatenated(state.stored)
            try:
                index = faiss.index_factory(data.shape[1], self.cfg.faiss_index)
            except RuntimeError as exc:
                raise ConfigError(f"memory.faiss_index '{self.cfg.faiss_index}' is not a FAISS index_factory "
                                  f"string ({str(exc).splitlines()[0]})", "Try Flat or HNSW32") from exc
            if not index.is_trained:
                index.train(data)
            index.add(data)
            self._faiss = index
        want = min(self._n, max(k, self.cfg.faiss_rerank))
        _, labels = self._faiss.search(state.concatenated(queries), want)
        # an approximate index may return fewer than asked (label -1): repeat the best instead
        return np.where(labels < 0, labels[:, :1], labels).astype(np.int64)


@dataclass
class _Prepared:
    """Search-ready copies: each active component centred and multiplied by w_k / sigma_k."""

    size: int
    scale: dict[str, float]
    mean: dict[str, np.ndarray]
    coef: dict[str, np.float32]
    stored: dict[str, np.ndarray]
    norms: dict[str, np.ndarray]
    audio_mean: np.ndarray
    audio_scale: float

    @classmethod
    def build(cls, memory: AudioVisualMemory) -> _Prepared:
        n = memory._n
        subset = np.unique(np.linspace(0, n - 1, min(n, _SCALE_SAMPLES)).round().astype(np.int64))
        scale, mean, coef, stored, norms = {}, {}, {}, {}, {}
        for c in memory.components:
            x = memory._visual[c][:n]
            mean[c] = x[subset].mean(axis=0, dtype=np.float64).astype(np.float32)
            scale[c] = _scale(x[subset], memory.cfg.normalisation)
            w = memory.weights.values[c]
            if w == 0:
                continue
            coef[c] = np.float32(w / scale[c])
            stored[c] = np.ascontiguousarray((x - mean[c]) * coef[c])
            norms[c] = np.einsum("ij,ij->i", stored[c], stored[c])
        audio = memory._mcep[:n].reshape(n, -1)
        return cls(size=n, scale=scale, mean=mean, coef=coef, stored=stored, norms=norms,
                   audio_mean=audio[subset].mean(axis=0), audio_scale=_scale(audio[subset], memory.cfg.normalisation))

    def prepare(self, features: Mapping[str, np.ndarray], components: Sequence[str],
                stored: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Queries in the stored samples' prepared form (bit-identical for identical features)."""
        _batch_size(features, components)
        out = {}
        for c in components:
            q = np.asarray(features[c], np.float32)
            if q.shape[1] != stored[c].shape[1]:
                raise ConfigError(f"query component '{c}' has {q.shape[1]} dimensions, the memory holds "
                                  f"{stored[c].shape[1]}", "Use the backbone the memory was built with")
            if c in self.coef:
                out[c] = np.ascontiguousarray((q - self.mean[c]) * self.coef[c])
        return out

    def concatenated(self, parts: dict[str, np.ndarray]) -> np.ndarray:
        return np.ascontiguousarray(np.concatenate([parts[c] for c in self.stored], axis=1), dtype=np.float32)

    def exact(self, queries: dict[str, np.ndarray], pool: np.ndarray) -> np.ndarray:
        """d_v (float64) from each query to the stored samples ``pool`` (n, m), by direct differences."""
        out = np.zeros(pool.shape, np.float64)
        rows = max(1, _CHUNK_ELEMENTS // max(1, pool.shape[1] * max((s.shape[1] for s in self.stored.values()),
                                                                    default=1)))
        for start in range(0, len(pool), rows):
            idx = pool[start:start + rows]
            for c, s in self.stored.items():
                diff = s[idx] - queries[c][start:start + rows, None, :]
                out[start:start + rows] += np.sqrt(np.einsum("ijk,ijk->ij", diff, diff, dtype=np.float64))
        return out


def _approximate_pool(state: _Prepared, queries: dict[str, np.ndarray], n: int, m: int) -> np.ndarray:
    """The ``m`` stored samples with the smallest GEMM-expanded d_v for each of ``n`` queries (unordered)."""
    n_stored = state.size
    if not state.stored or m >= n_stored:  # nothing to rank by (all weights 0) or every sample kept
        return np.broadcast_to(np.arange(n_stored), (n, n_stored)).copy()
    rows = max(1, min(n, _CHUNK_ELEMENTS // n_stored))
    buf = np.empty((rows, n_stored), np.float32)
    acc = np.empty((rows, n_stored), np.float32)
    out = np.empty((n, m), np.int64)
    minus_two = {c: -2.0 * q for c, q in queries.items()}
    q_norms = {c: np.einsum("ij,ij->i", q, q) for c, q in queries.items()}
    for start in range(0, n, rows):
        stop = min(n, start + rows)
        g, total = buf[:stop - start], acc[:stop - start]
        for j, (c, s) in enumerate(state.stored.items()):
            np.matmul(minus_two[c][start:stop], s.T, out=g)
            g += q_norms[c][start:stop, None]
            g += state.norms[c][None, :]
            np.maximum(g, 0.0, out=g)
            if j == 0:
                np.sqrt(g, out=total)
            else:
                np.sqrt(g, out=g)
                total += g
        out[start:stop] = np.argpartition(total, m - 1, axis=1)[:, :m]
    return out


def _scale(x: np.ndarray, normalisation: str) -> float:
    """sigma of one component (see the module docstring); never 0."""
    if normalisation == "none":
        return 1.0
    x = np.asarray(x, np.float64)
    if len(x) >= 2:
        sq = np.einsum("ij,ij->i", x, x)
        d2 = sq[:, None] + sq[None, :] - 2.0 * (x @ x.T)
        value = float(np.median(np.sqrt(np.maximum(d2[np.triu_indices(len(x), 1)], 0.0))))
    else:
        value = float(np.median(np.linalg.norm(x, axis=1)))
    return value if value > 0 and np.isfinite(value) else 1.0


def _neighbour_weights(distances: np.ndarray, weighting: str) -> np.ndarray:
    """Averaging weights (n, k) for k neighbours: uniform, or proportional to 1/d (exact hits win)."""
    if weighting == "uniform":
        return np.full(distances.shape, 1.0 / distances.shape[1])
    zero = distances <= 0
    with np.errstate(divide="ignore"):
        w = np.where(zero.any(axis=1, keepdims=True), zero.astype(np.float64), 1.0 / distances)
    return w / w.sum(axis=1, keepdims=True)


def _batch_size(features: Mapping[str, np.ndarray], components: Sequence[str]) -> int:
    missing = [c for c in components if c not in features]
    if missing:
        raise ValueError(f"features lack components {missing}")
    sizes = {np.shape(features[c])[0] for c in components}
    if len(sizes) != 1 or any(np.ndim(features[c]) != 2 for c in components):
        raise ValueError("every component must be an (n, D_k) array with the same n")
    return sizes.pop()


def _grow(buffer: np.ndarray | None, used: int, rows: np.ndarray) -> np.ndarray:
    """Append ``rows`` after the first ``used`` rows of ``buffer``, doubling its capacity when full."""
    need = used + len(rows)
    if buffer is None or need > len(buffer):
        bigger = np.empty((max(need, 2 * (0 if buffer is None else len(buffer)), 16), *rows.shape[1:]), rows.dtype)
        if buffer is not None:
            bigger[:used] = buffer[:used]
        buffer = bigger
    buffer[used:need] = rows
    return buffer
