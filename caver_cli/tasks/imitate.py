"""Audio-only imitation (paper sections 3.5(iii), 4.3, 4.4): the memory inverted, audio -> vision.

**A song** (``SongImitator``). The recording is split into strikes (the audio pipeline's onset detector,
with the noise floor estimated from the recording itself: a demonstration is heard through another
microphone than the robot's calibrated one), and every strike is cut and described exactly like the
robot's own samples (peak-aligned clip, MCEP). Candidate points are sampled on the instrument in a
capture the exploration stored, through the exploration's own code path (point cloud, candidates,
five-component visual features), and the memory predicts the sound of each (vision -> audio: the
nearest stored sample under d_v). For every heard strike the candidate whose predicted sound has the
lowest MCD to it is the answer; the key or drum is the label of that candidate's part (from the scene
file). Candidates lie on labelled parts only (keys, drum heads): a frame or a shell plays no note. Many
candidates share one predicted sound (the same nearest sample); among equal MCDs the candidate nearest
to that sample in d_v, the most confident prediction, wins.

**A placement** (``PlacementImitator``). The sound of putting an unknown object down on a known surface
is compared with synthesised placements: for every movable object, the predicted sound of a candidate
point on it and that of a candidate point on the surface are superimposed, cut and described like any
strike, and the object whose best synthesis has the lowest MCD to the demonstration is the answer. The
predicted sounds are the stored samples' peak-aligned clips. How loud each body rings in a placement is
not known from tool strikes (it depends on the contact between the two bodies), so they are superimposed
at each of ``SEARCH_LEVELS_DB`` and the best is kept (``levels="search"``, the default); for comparison,
``recorded`` (each clip times its sample's recorded peak) and ``equal`` (both at unit peak).

The placement's MCD is *liftered*: coefficients below ``PLACEMENT_LIFTER`` (c0, c1, c2) are left out.
The robot's memory holds strikes of its steel tool; a placement is one body struck by the other, a softer
and longer contact whose force spectrum falls off at a lower frequency. That excitation spectrum is
smooth, so it changes the low-quefrency end of the cepstrum (level, tilt, broad curvature), while the
bodies' resonances, which tell the objects apart, lie at higher quefrencies: the classical source-filter
separation by liftering. Measured (benchmarks/bench_imitate.py, docs/imitate.md): liftering raises
placement accuracy well above the plain MCD of the paper (``lifter=1``: c0 only left out, as everywhere
else), which stays available.

Scoring (``score``): detected strikes are paired with the truth by time (nearest, within
``MATCH_TOLERANCE_S``); a truth strike without a detected partner counts as wrong, and detections
without a truth partner are reported as extra. Chance is one over the number of possible answers.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from caver_cli.errors import ConfigError, NoImpactError, SceneError, StoreError

if TYPE_CHECKING:
    from caver_cli.config import AudioConfig, CaverConfig
    from caver_cli.memory import AudioVisualMemory
    from caver_cli.store import SampleStore
    from caver_cli.tasks.songs import Instrument, Song

MATCH_TOLERANCE_S = 0.05
"""A detected strike and a truth strike pair up when their times differ by at most this."""
LEVEL_MODES = ("search", "recorded", "equal")
SEARCH_LEVELS_DB = (-12.0, -6.0, 0.0, 6.0, 12.0)
"""``search``: levels of the picked object's predicted sound relative to the surface's, each tried."""
PLACEMENT_LIFTER = 3
"""The placement MCD counts cepstral coefficients from this one on (see the module doc)."""
_STREAM_CANDIDATES = 9101


@dataclass(frozen=True)
class HeardStrike:
    """One strike of a demonstration: where its peak lies, how strong it is, its clip and MCEP."""

    time_s: float
    peak: float
    snr_db: float
    clip: np.ndarray
    mcep: np.ndarray


@dataclass(frozen=True)
class PredictedField:
    """Candidate points of a capture with the sound the memory predicts for each (row-aligned arrays).

    ``memory_index`` is the stored sample whose sound is predicted (its MCEP ``mcep``, its clip ``clip``)
    and ``visual_distance`` its d_v to the candidate.
    """

    capture: int
    points: np.ndarray
    normals: np.ndarray
    pixels: np.ndarray
    objects: np.ndarray
    parts: np.ndarray
    labels: np.ndarray
    memory_index: np.ndarray
    visual_distance: np.ndarray
    mcep: np.ndarray
    clip: np.ndarray | None

    def __len__(self) -> int:
        return len(self.points)


@dataclass
class SongResult:
    """What ``SongImitator.imitate`` inferred: one row per heard strike; the score and the performance
    are filled in by the caller when asked for."""

    wav: str
    store: str
    instrument: str
    sample_rate: int
    mixed_down: bool
    strikes: list[dict[str, Any]]
    candidates: int
    labels: list[str]
    chance: float
    score: dict[str, Any] | None = None
    performance: dict[str, Any] | None = None


@dataclass
class PlacementResult:
    """What ``PlacementImitator.imitate`` inferred: the objects ranked by the MCD of their best synthesis."""

    wav: str
    store: str
    on: str
    predicted: str
    ranking: list[dict[str, Any]]
    chance: float
    mixed_down: bool
    strike_time_s: float
    levels: str
    lifter: int
    truth: str | None = None
    correct: bool | None = None


# ---------------------------------------------------------------------- hearing
def hear(y: np.ndarray, sr: int, cfg: AudioConfig, *, source: str) -> list[HeardStrike]:
    """Every strike of a recording as the robot describes its own: peak-aligned clip and MCEP.

    The noise floor is estimated from the recording (``noise_floor_dbfs=None``): a demonstration is not
    heard through the microphone ``caver calibrate`` measured. Raises ``NoImpactError`` when no strike
    clears ``cfg.threshold_db``.
    """
    from caver_cli.audio.features import mcep
    from caver_cli.audio.impact import detect_strikes, extract_clip
    from caver_cli.audio.io import resample, validate_signal

    validate_signal(np.asarray(y), sr, source=source)
    x = resample(y, sr, cfg.sample_rate).astype(np.float64)
    x -= x.mean()
    strikes = detect_strikes(x, cfg.sample_rate, noise_floor_dbfs=None, threshold_db=cfg.threshold_db,
                             min_separation_s=cfg.min_strike_separation_s)
    if not strikes:
        raise NoImpactError(f"{source}: no strike rises {cfg.threshold_db:g} dB above the recording's background",
                            "Pass a recording of strikes (with some quiet before the first), or lower "
                            "audio.threshold_db")
    out = []
    for strike in strikes:
        clip = extract_clip(x, cfg.sample_rate, strike.index, pre_s=cfg.pre_peak_s, post_s=cfg.post_peak_s)
        out.append(HeardStrike(time_s=strike.time_s, peak=strike.peak, snr_db=strike.snr_db, clip=clip.samples,
                               mcep=mcep(clip.samples, cfg.sample_rate, cfg)))
    return out


# ---------------------------------------------------------------------- vision -> audio over a capture
def scene_capture(store: SampleStore, scene: str) -> Any:
    """The first capture the store holds of ``scene`` (with its segmentation)."""
    for index in range(store.n_captures):
        capture = store.capture(index)
        if capture.scene == scene and capture.segmentation is not None:
            return capture
    scenes = sorted({str(s) for s in store.column("scene")}) if len(store) else []
    raise StoreError(f"{store.path} holds no capture of the scene '{scene}'",
                     f"Explore that scene first (the store has: {', '.join(scenes) or 'nothing'})")


def predict_field(store: SampleStore, memory: AudioVisualMemory, config: CaverConfig, scene: str,
                  parts: dict[tuple[str, str], str] | None, objects: set[str] | None, *, per_object: int,
                  seed: int) -> PredictedField:
    """Candidates on ``objects`` (or on the labelled ``parts``) of the store's capture of ``scene``, with the
    sound the memory predicts for each. ``parts`` maps (object, part) to its label (absent: part name)."""
    from dataclasses import replace

    from caver_cli.vision.candidates import make_candidates
    from caver_cli.vision.captured import perceived
    from caver_cli.vision.features import VisualEncoder
    from caver_cli.vision.pointcloud import scene_cloud

    capture = scene_capture(store, scene)
    observation, segmentation = perceived(capture)
    vision = replace(config.vision, candidates_per_object=per_object)
    rng = np.random.default_rng([seed, _STREAM_CANDIDATES, capture.index])
    cloud = scene_cloud(observation, vision, rng)
    candidates = make_candidates(observation, segmentation, vision, rng, cloud)
    keep = [c for c in candidates if (parts is None or (c.object, c.part) in parts)
            and (objects is None or c.object in objects)]
    if not keep:
        wanted = sorted({f"{o}/{p}" for o, p in parts}) if parts else sorted(objects or [])
        raise SceneError(f"no candidate points on {', '.join(wanted)} in capture {capture.index} of {store.path}",
                         "Check that the scene's objects are visible in the exploration's capture")
    features = VisualEncoder(vision).encode(observation, segmentation, keep)
    prediction = memory.predict_audio(features)
    labels = [(parts or {}).get((c.object, c.part), c.part) for c in keep]
    return PredictedField(
        capture=capture.index, points=np.array([c.point for c in keep]), normals=np.array([c.normal for c in keep]),
        pixels=np.array([c.pixel for c in keep]), objects=np.array([c.object for c in keep]),
        parts=np.array([c.part for c in keep]), labels=np.array(labels), memory_index=prediction.indices[:, 0],
        visual_distance=prediction.distances[:, 0], mcep=prediction.mcep, clip=prediction.clip)


def best_match(field: PredictedField, mcep: np.ndarray, *, include_c0: bool) -> tuple[int, np.ndarray]:
    """The candidate whose predicted sound is nearest (MCD) to ``mcep``, ties to the smallest d_v; and
    every candidate's MCD."""
    from caver_cli.audio.mcd import mcd_to_many

    mcd = mcd_to_many(mcep, field.mcep, include_c0=include_c0)
    return int(np.lexsort((field.visual_distance, mcd))[0]), mcd


# ---------------------------------------------------------------------- music
class SongImitator:
    """The music task over one store and instrument: candidates and their predicted sounds are made once,
    then any number of songs are matched against them (``imitate``)."""

    def __init__(self, config: CaverConfig, store_path: Path, instrument: Instrument, *, per_object: int,
                 seed: int) -> None:
        from caver_cli.config import with_recorded_perception
        from caver_cli.memory import AudioVisualMemory
        from caver_cli.store import SampleStore

        self.instrument = instrument
        self.store_path = Path(store_path)
        self.per_object, self.seed = per_object, seed
        with SampleStore.open(store_path) as store:
            self.config = with_recorded_perception(config, store.config, source=str(store.path))
            self.memory = AudioVisualMemory.from_store(store, config.memory)
            self.rows = self.memory.rows
            normals = store.column("normal")[self.rows] if len(self.rows) else np.zeros((0, 3))
        self.sample_normals = dict(zip(self.rows.tolist(), normals))
        """Store row -> the stored sample's surface normal (where ``--play`` strikes it again)."""

    @cached_property
    def field(self) -> PredictedField:
        """The instrument's candidate points and their predicted sounds (made on first use: a recording
        without strikes fails before any of this work)."""
        from caver_cli.store import SampleStore

        with SampleStore.open(self.store_path) as store:
            return predict_field(store, self.memory, self.config, self.instrument.scene, self.instrument.parts,
                                 None, per_object=self.per_object, seed=self.seed)

    def imitate(self, wav: Path) -> tuple[SongResult, list[HeardStrike]]:
        """Which key or drum made every strike of the song in ``wav`` (see the module doc)."""
        from caver_cli.audio.io import read_audio

        audio = read_audio(wav)
        heard = hear(audio.y, audio.sr, self.config.audio, source=str(wav))
        field = self.field
        strikes = []
        for strike in heard:
            best, mcd = best_match(field, strike.mcep, include_c0=self.config.audio.mcd_include_c0)
            strikes.append({"time_s": round(strike.time_s, 4), "label": str(field.labels[best]),
                            "object": str(field.objects[best]), "part": str(field.parts[best]),
                            "point": [round(float(v), 4) for v in field.points[best]], "mcd_db": float(mcd[best]),
                            "snr_db": round(strike.snr_db, 1), "candidate": best,
                            "store_row": int(self.rows[field.memory_index[best]]),
                            "sample_point": [round(float(v), 4) for v in self.memory.points[field.memory_index[best]]]})
        labels = list(self.instrument.labels)
        result = SongResult(wav=str(wav), store=str(self.store_path), instrument=self.instrument.name,
                            sample_rate=audio.sr, mixed_down=audio.mixed_down, strikes=strikes,
                            candidates=len(field), labels=labels, chance=1.0 / len(labels))
        return result, heard


def score(times_s: list[float], labels: list[str], truth: Song, n_choices: int) -> dict[str, Any]:
    """Accuracy of predicted strikes against the truth (see the module doc), with chance beside it."""
    pairs = pair_by_time(np.asarray(times_s, float), np.asarray(truth.times_s, float))
    correct = sum(labels[d] == truth.labels[t] for t, d in pairs.items())
    confusion = Counter(f"{truth.labels[t]} -> {labels[d]}" for t, d in pairs.items() if labels[d] != truth.labels[t])
    n = len(truth)
    return {"truth_strikes": n, "detected": len(times_s), "paired": len(pairs), "correct": int(correct),
            "accuracy": correct / n if n else 0.0, "missed": n - len(pairs), "extra": len(times_s) - len(pairs),
            "chance": 1.0 / n_choices, "confusions": dict(confusion.most_common())}


def pair_by_time(detected: np.ndarray, truth: np.ndarray, tolerance_s: float = MATCH_TOLERANCE_S) -> dict[int, int]:
    """truth index -> detected index: closest pairs first, each used once, within ``tolerance_s``."""
    if not len(detected) or not len(truth):
        return {}
    gap = np.abs(truth[:, None] - detected[None, :])
    pairs: dict[int, int] = {}
    used: set[int] = set()
    for flat in np.argsort(gap, axis=None, kind="stable"):
        t, d = divmod(int(flat), len(detected))
        if gap[t, d] > tolerance_s:
            break
        if t not in pairs and d not in used:
            pairs[t] = d
            used.add(d)
    return pairs


# ---------------------------------------------------------------------- pick and place
def check_placement_options(levels: str, lifter: int, order: int) -> None:
    """A level mode this task knows and a lifter within MCEPs of ``order`` (checked before any exploration,
    with the config's order, and again with the store's)."""
    if levels not in LEVEL_MODES:
        raise ConfigError(f"unknown level mode '{levels}'", f"Use one of: {', '.join(LEVEL_MODES)}")
    if not 0 <= lifter <= order:
        raise ConfigError(f"lifter {lifter} is outside the MCEP's coefficients c0..c{order}",
                          f"Use 0 (every coefficient) to {order}; 1 is the paper's MCD, {PLACEMENT_LIFTER} the default")


class PlacementImitator:
    """The pick-and-place task over one store and surface: candidates on the movable objects and the
    surface and their predicted clips are made once; ``imitate`` then ranks the objects for a recording."""

    def __init__(self, config: CaverConfig, store_path: Path, env: Any, on: str, *, per_object: int,
                 seed: int, levels: str = "search", lifter: int = PLACEMENT_LIFTER) -> None:
        from caver_cli.config import with_recorded_perception
        from caver_cli.memory import AudioVisualMemory
        from caver_cli.store import SampleStore

        self.on = on
        self.levels = levels
        self.lifter = lifter
        self.store_path = Path(store_path)
        self.scene, self.movable = placement_candidates(env, on)
        self.per_object, self.seed = per_object, seed
        with SampleStore.open(store_path) as store:
            self.config = with_recorded_perception(config, store.config, source=str(store.path))
            # the store's MCEPs, which the heard strikes must match
            check_placement_options(levels, lifter, self.config.audio.mcep_order)
            self.memory = AudioVisualMemory.from_store(store, config.memory)
            if self.memory.clip is None:
                raise StoreError(f"{store_path} keeps no audio clips", "Placement synthesis needs the stored clips")
            self.peaks = store.column("peak")[self.memory.rows]
        self._syntheses: dict[str, tuple[np.ndarray, list[tuple[int, int, float]]]] = {}

    @cached_property
    def field(self) -> PredictedField:
        """Candidates on the movable objects and the surface, with their predicted sounds (made on first use)."""
        from caver_cli.store import SampleStore

        with SampleStore.open(self.store_path) as store:
            return predict_field(store, self.memory, self.config, self.scene, None, {*self.movable, self.on},
                                 per_object=self.per_object, seed=self.seed)

    @cached_property
    def surface(self) -> np.ndarray:
        """Stored samples predicted for the surface's candidates."""
        samples = np.unique(self.field.memory_index[self.field.objects == self.on])
        if not len(samples):
            raise SceneError(f"no candidate point on the surface '{self.on}'",
                             "Check that it is visible in the exploration's capture")
        return samples

    def syntheses(self, obj: str) -> tuple[np.ndarray, list[tuple[int, int, float]]]:
        """Liftered MCEPs (S, T, D - lifter) of every synthesised placement of ``obj`` on the surface, and
        their (object sample, surface sample, level) recipes (computed once per object)."""
        from caver_cli.audio.features import mcep
        from caver_cli.audio.impact import extract_clip

        if obj not in self._syntheses:
            cfg, clips = self.config.audio, self.memory.clip
            mixes, combos = [], []
            for i in np.unique(self.field.memory_index[self.field.objects == obj]):
                for j in self.surface:
                    for level in self._levels_db(i, j):
                        mix = clips[j].astype(np.float64) + 10.0 ** (level / 20.0) * clips[i]
                        clip = extract_clip(mix, cfg.sample_rate, int(np.argmax(np.abs(mix))), pre_s=cfg.pre_peak_s,
                                            post_s=cfg.post_peak_s)
                        mixes.append(mcep(clip.samples, cfg.sample_rate, cfg)[:, self.lifter:])
                        combos.append((int(i), int(j), level))
            self._syntheses[obj] = (np.stack(mixes) if mixes else np.zeros((0, 0, 0), np.float32), combos)
        return self._syntheses[obj]

    def _levels_db(self, obj_sample: int, surface_sample: int) -> tuple[float, ...]:
        """Levels (dB) of the object's clip relative to the surface's to superimpose them at."""
        if self.levels == "equal":
            return (0.0,)
        if self.levels == "search":
            return SEARCH_LEVELS_DB
        ratio = max(float(self.peaks[obj_sample]), 1e-12) / max(float(self.peaks[surface_sample]), 1e-12)
        return (round(20.0 * np.log10(ratio), 3),)

    def imitate(self, wav: Path) -> PlacementResult:
        """Which movable object was put down on the surface in ``wav`` (see the module doc)."""
        from caver_cli.audio.io import read_audio
        from caver_cli.audio.mcd import mcd_to_many

        audio = read_audio(wav)
        heard = max(hear(audio.y, audio.sr, self.config.audio, source=str(wav)), key=lambda s: s.peak)
        ranking = []
        for obj in self.movable:
            bank, combos = self.syntheses(obj)
            if not combos:
                continue
            mcd = mcd_to_many(heard.mcep[:, self.lifter:], bank, include_c0=True)  # liftered: all kept count
            best = int(np.argmin(mcd))
            i, j, level = combos[best]
            ranking.append({"object": obj, "mcd_db": float(mcd[best]), "object_row": int(self.memory.rows[i]),
                            "surface_row": int(self.memory.rows[j]), "level_db": level, "syntheses": len(combos)})
        if not ranking:
            raise SceneError(f"no candidate point on any movable object ({', '.join(self.movable)})",
                             "Check that they are visible in the exploration's capture")
        ranking.sort(key=lambda r: r["mcd_db"])
        return PlacementResult(wav=str(wav), store=str(self.store_path), on=self.on, predicted=ranking[0]["object"],
                               ranking=ranking, chance=1.0 / len(self.movable), mixed_down=audio.mixed_down,
                               strike_time_s=round(heard.time_s, 4), levels=self.levels, lifter=self.lifter)


def placement_candidates(env: Any, on: str) -> tuple[str, list[str]]:
    """The scene holding the surface ``on`` and the movable objects standing in it (the possible answers)."""
    if on not in env.objects:
        raise SceneError(f"no object '{on}' in {env.name}", f"Objects: {', '.join(sorted(env.objects))}")
    for spec in env.scenes:
        placed = [p.object for p in spec.objects]
        if on in placed:
            movable = [o for o in placed if env.objects[o].movable and o != on]
            if movable:
                return spec.name, movable
    raise SceneError(f"no scene of {env.name} has '{on}' and a movable object to put on it",
                     "Mark pickable objects 'movable: true' in the scene file")
