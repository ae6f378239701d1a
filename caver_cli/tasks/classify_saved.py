"""A material classifier saved to disk and used on new strikes: ``caver classify train`` and ``predict``.

The file is a torch file of plain tensors, numbers and strings (it loads with ``weights_only=True``, so
an untrusted file cannot run code): the three networks, the inputs fitted on the training strikes and
what they were trained on (classes, settings, audio shape and rate, visual widths).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from caver_cli.errors import ClassifierError
from caver_cli.store import SampleStore, is_store_file
from caver_cli.tasks.classify import CLASSES, SEED_STREAM, AudioInput, Strikes, Trained, VisionInput, train_runs

if TYPE_CHECKING:
    from caver_cli.config import CaverConfig
    from caver_cli.tasks.classify_models import NetSettings
    from caver_cli.vision.captured import PointInCapture

MODEL_FORMAT = "caver-material-classifier"
MODEL_VERSION = 4
"""4: the audio encoder pools over each third of the clip (its latent layer takes three times as many inputs);
3: the training looks' leave-one-out distances kept, so that a novel look counts less; 2: audio
features of the clip at its recorded level; 1: of the peak-normalised clip."""


@dataclass
class Classifier:
    """The three classifiers trained on every labelled strike of a store, ready to predict new strikes."""

    trained: Trained
    meta: dict[str, Any]

    @property
    def visual_dims(self) -> dict[str, int]:
        return {c: int(d) for c, d in self.meta["visual_dims"].items()}

    def predict(self, audio: np.ndarray, visual: dict[str, np.ndarray] | None = None) -> tuple[str, np.ndarray]:
        """Model used and class probabilities (N, K) for audio features (N, 96, frames) and, if given,
        the visual components (N, D_k) of the same strikes (then the audiovisual model answers)."""
        kind = "audio" if visual is None else "audiovisual"
        n = len(audio)
        strikes = Strikes(visual=visual or {c: np.zeros((n, d), np.float32) for c, d in self.visual_dims.items()},
                          audio=audio, labels=np.zeros(n, np.int64), rows=np.arange(n), points=np.zeros((n, 3)),
                          environment="", source="query", sample_rate=int(self.meta["sample_rate"]))
        return kind, self.trained.probabilities(kind, [strikes])[0]

    def look(self, visual: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """(N,) typicality of each look among the training strikes' and the weight the audiovisual
        model gives its vision (``Trained.vision_weight``)."""
        typicality = self.trained.vision_inputs[0].typicality(visual)
        return typicality, self.trained.weight_of(typicality)


def train_classifier(train: Strikes, *, seed: int, settings: NetSettings | None = None) -> Classifier:
    """Every model on every labelled strike of ``train`` (one run)."""
    from caver_cli.tasks.classify_models import SETTINGS, deterministic

    settings = settings or SETTINGS
    with deterministic(settings.threads):
        trained = train_runs([train], [int(np.random.SeedSequence([seed, SEED_STREAM]).generate_state(1)[0])],
                             settings=settings)
    meta = {"classes": list(CLASSES), "settings": settings.to_dict(), "seed": seed, "store": train.source,
            "environment": train.environment, "class_counts": train.class_counts(), "samples": len(train),
            "audio_shape": list(train.audio.shape[1:]), "sample_rate": train.sample_rate,
            "visual_dims": {c: int(v.shape[1]) for c, v in train.visual.items()}}
    return Classifier(trained, meta)


def save_classifier(model: Classifier, path: Path) -> Path:
    """A torch file of plain tensors, numbers, strings, lists and dicts (loads with weights_only=True)."""
    import torch

    from caver_cli import __version__

    t = model.trained
    payload = {"format": MODEL_FORMAT, "version": MODEL_VERSION, "caver_version": __version__, **model.meta,
               "vision_input": t.vision_inputs[0].to_state(), "audio_input": t.audio_inputs[0].to_state(),
               "width": t.width, "models": {kind: net.state_dict() for kind, net in t.nets.items()}}
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(payload, path)
    return path


def load_classifier(path: Path) -> Classifier:
    """A classifier saved by :func:`save_classifier`; anything else is refused with one line."""
    if not path.is_file():
        raise ClassifierError(f"no model file at {path}", "Train one: caver classify train STORE -o model.pt")

    import torch

    from caver_cli.tasks.classify_models import MaterialNet, NetSettings

    if is_store_file(path):
        raise ClassifierError(f"{path} is a CAVER store, not a classifier",
                              f"Train one from it: caver classify train {path} -o model.pt")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch's readers fail on foreign bytes in many ways (IndexError on a wav)
        reason = (str(exc) or type(exc).__name__).splitlines()[0].split(". ")[0][:80]
        raise ClassifierError(f"{path} is not a readable torch file ({reason})",
                              "Pass a model.pt written by `caver classify train`") from exc
    if not isinstance(payload, dict) or payload.get("format") != MODEL_FORMAT:
        raise ClassifierError(f"{path} is not a CAVER material classifier",
                              "Pass a model.pt written by `caver classify train`")
    if int(payload["version"]) != MODEL_VERSION:
        newer = int(payload["version"]) > MODEL_VERSION
        raise ClassifierError(f"{path} has classifier format version {payload['version']}, this caver reads "
                              f"{MODEL_VERSION}", "Upgrade caver" if newer else
                              "Retrain it: caver classify train STORE -o model.pt (what it stores changed)")
    settings = NetSettings(**payload["settings"])
    seeds = [0]  # initial values are replaced by the saved weights
    nets = {}
    for kind, state in payload["models"].items():
        net = MaterialNet(kind, vision_dim=int(payload["width"]), audio_channels=int(payload["audio_shape"][0]),
                          n_classes=len(payload["classes"]), s=settings, seeds=seeds)
        net.load_state_dict(state)
        net.eval()
        nets[kind] = net
    trained = Trained(nets, [VisionInput.from_state(payload["vision_input"])],
                      [AudioInput.from_state(payload["audio_input"])], int(payload["width"]), settings.novelty_alpha)
    keys = ("classes", "settings", "seed", "store", "environment", "class_counts", "samples", "audio_shape",
            "sample_rate", "visual_dims", "caver_version")
    return Classifier(trained, {k: payload[k] for k in keys})


def look_at(config: CaverConfig, store_path: Path, point: np.ndarray,
            scene: str | None = None) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The visual components of the look at ``point`` (world frame) in a capture of the store that sees
    it (see ``choose_sighting``; only ``scene``'s captures when given), computed as the exploration
    computed its strikes' looks (its vision settings, its segmentation), and where it was found
    (capture, scene, pixel, object, part, gap to the seen surface)."""
    from caver_cli.config import with_recorded_perception
    from caver_cli.vision.candidates import Candidate
    from caver_cli.vision.captured import locate, perceived
    from caver_cli.vision.features import VisualEncoder

    point = np.asarray(point, np.float64)
    if point.shape != (3,) or not np.isfinite(point).all():
        raise ClassifierError(f"--point {' '.join(map(str, point.ravel()))} is not three finite numbers",
                              "Give the struck point in the store's world frame, in metres: --point 0.42 -0.19 0.726")
    with SampleStore.open(store_path) as store:
        scenes = store.capture_scenes()
        if scene is not None and scene not in scenes:
            raise ClassifierError(f"{store_path} holds no capture of the scene '{scene}'",
                                  f"Give one of its scenes: {', '.join(sorted(set(scenes)))}" if scenes else
                                  "Pass the store of a `caver explore` run, which keeps what its camera saw")
        indices = [i for i in range(len(scenes) - 1, -1, -1) if scene is None or scenes[i] == scene]
        sightings, segmented = [], 0
        for index in indices:  # one capture in memory at a time
            capture = store.capture(index)
            segmented += capture.segmentation is not None
            at = locate(capture, point)
            if at is not None:
                sightings.append((index, capture.scene, at))
        if not segmented:
            raise ClassifierError(f"{store_path} holds no segmented capture to see the point in",
                                  "Pass the store of a `caver explore` run, which keeps what its camera saw")
        index, at = choose_sighting(sightings, point, store_path, searched=len(indices), scene=scene)
        capture = store.capture(index)
        vision = with_recorded_perception(config, store.config, source=str(store_path)).vision
    observation, segmentation = perceived(capture)
    candidate = Candidate(pixel=at.pixel, point=point, normal=np.array([0.0, 0.0, 1.0]), object=at.object,
                          part=at.part)
    visual = VisualEncoder(vision).encode(observation, segmentation, [candidate])
    where = {"capture": capture.index, "scene": capture.scene, "pixel": list(at.pixel), "object": at.object,
             "part": at.part, "surface_gap_m": at.surface_gap_m}
    return visual, where


def choose_sighting(sightings: list[tuple[int, str, PointInCapture]], point: np.ndarray, store_path: Path, *,
                    searched: int, scene: str | None) -> tuple[int, PointInCapture]:
    """The capture to take a point's look from, among those that see it (``(index, scene, where)``, newest
    first): the newest. The scenes of one environment share the camera and the world frame, so one point
    can lie on one object in one scene and on another in the next: then which was struck is ambiguous,
    and is refused rather than guessed."""
    if not sightings:
        where = f"{searched} capture{'s' if searched != 1 else ''}" + (f" of scene '{scene}'" if scene else "")
        raise ClassifierError(f"the point ({', '.join(f'{c:g}' for c in point)}) lies on no segmented surface in "
                              f"the {where} of {store_path}",
                              "Give --point in the store's world frame, in metres, on an object the camera saw")
    per_scene: dict[str, PointInCapture] = {}
    for _, name, at in sightings:
        per_scene.setdefault(name, at)  # its newest capture
    if len({(at.object, at.part) for at in per_scene.values()}) > 1:
        seen = ", ".join(f"{at.object}/{at.part} in {name}" for name, at in per_scene.items())
        raise ClassifierError(f"the point lies on {seen}: which one was struck is not known",
                              f"Say which scene it was struck in: --scene {' | '.join(per_scene)}")
    index, _, at = sightings[0]
    return index, at


def check_model_inputs(model: Classifier, audio: np.ndarray, visual: dict[str, np.ndarray] | None, *,
                       sample_rate: int, source: str) -> None:
    """The new strike's features have the shapes the classifier was trained on."""
    if sample_rate != int(model.meta["sample_rate"]) or list(audio.shape[1:]) != list(model.meta["audio_shape"]):
        raise ClassifierError(f"{source} gives audio features {tuple(audio.shape[1:])} at {sample_rate} Hz; the model "
                              f"was trained on {tuple(model.meta['audio_shape'])} at {model.meta['sample_rate']} Hz",
                              "Use the audio settings (sample rate, clip window) the model was trained with")
    if visual is not None:
        dims = {c: int(v.shape[1]) for c, v in visual.items()}
        if dims != model.visual_dims:
            raise ClassifierError(f"the store's visual components {dims} do not match the model's "
                                  f"{model.visual_dims}", "Use a store made with the model's backbone")
