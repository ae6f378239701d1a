"""A data set's objects as CAVER samples: what the robot would have seen and heard striking them.

Every sample is built on exploration's code path. The visual side: the object rendered on the table
by the robot's camera (:mod:`caver_cli.datasets.views`), segmented by ``SimSegmenter``, a candidate
at a visible vertex, encoded by ``VisualEncoder`` into the five components. The audio side: the
peak-aligned, peak-normalised clip (``audio.pre_peak_s`` / ``audio.post_peak_s``) and its MCEP
(``caver_cli.audio.features.mcep``). ObjectFolder 2.0 sounds are AudioNet renders at the vertex with
the force along the inward normal (the tool strikes along the surface normal), synthesised at
``audio.sample_rate``; ObjectFolder Real sounds are the recordings, through ``process_recording``
(strike detection, the failed-impact filter, resampling) exactly as a robot's recording is.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from caver_cli.datasets.mesh import Mesh, read_obj
from caver_cli.datasets.objectfolder import ObjectEntry, ObjectFolder2, ObjectFolderReal
from caver_cli.datasets.views import TableRenderer, View
from caver_cli.errors import AudioError, DatasetError, NoImpactError
from caver_cli.store import Sample
from caver_cli.vision.segment import WHOLE_PART

if TYPE_CHECKING:
    from caver_cli.config import CaverConfig
    from caver_cli.vision.features import VisualEncoder

_NAME_BYTES = 64  # the store's object column width


@dataclass
class Collection:
    """The samples of a data set, the objects that gave them and why the others gave none."""

    samples: list[Sample] = field(default_factory=list)
    objects: list[str] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)


def collect_samples(dataset: ObjectFolder2 | ObjectFolderReal, config: CaverConfig, *, rng: np.random.Generator,
                    encoder: VisualEncoder | None = None,
                    progress: Callable[[str], None] | None = None) -> Collection:
    """Samples of every selected object (see the module docstring); ``progress(object)`` after each.

    An object that gives no sample (too large, nothing visible, a broken mesh or checkpoint) is listed
    in ``skipped`` with the reason, and the others go on.
    """
    from caver_cli.vision.features import VisualEncoder

    encoder = encoder or VisualEncoder(config.vision)
    fit = config.fit_weights
    yaws = [360.0 * k / fit.views for k in range(fit.views)]
    out = Collection()
    with TableRenderer(config) as renderer:
        for entry in dataset.objects:
            label = object_label(entry)
            try:
                if isinstance(dataset, ObjectFolder2):
                    made = _objectfolder2_object(dataset, entry, label, renderer, yaws, encoder, config, rng)
                else:
                    made = _real_object(dataset, entry, label, renderer, yaws, encoder, config)
            except DatasetError as exc:  # a broken object of a large download: report it, keep going
                made = exc.one_line()
            if isinstance(made, str):
                out.skipped[label] = made
            else:
                for sample in made:
                    sample.step = len(out.samples)
                    out.samples.append(sample)
                out.objects.append(label)
            if progress:
                progress(label)
    return out


def object_label(entry: ObjectEntry) -> str:
    """The sample's object name: ``<index>-<name>`` (ObjectFolder names repeat across versions), at most
    64 bytes (the store's column)."""
    text = entry.index if entry.name in ("", entry.index) else f"{entry.index}-{entry.name}"
    return text.encode("utf-8")[:_NAME_BYTES].decode("utf-8", errors="ignore")


def _objectfolder2_object(dataset: ObjectFolder2, entry: ObjectEntry, label: str, renderer: TableRenderer,
                          yaws: list[float], encoder: VisualEncoder, config: CaverConfig,
                          rng: np.random.Generator) -> list[Sample] | str:
    from caver_cli.datasets.audionet import load_audionet

    fit = config.fit_weights
    mesh_file = dataset.mesh_file(entry)
    mesh = read_obj(mesh_file)
    scale = _scale(mesh, entry)
    if float(mesh.extent.max()) * scale > fit.max_object_size_m:
        return f"{float(mesh.extent.max()) * scale:.2f} m long: larger than fit_weights.max_object_size_m"
    network = load_audionet(dataset.checkpoint(entry))
    samples = []
    for k, view in enumerate(renderer.views(mesh_file, mesh, name=label, scale=scale, yaws=yaws,
                                            up_axis=fit.mesh_up_axis)):
        if not len(view.vertex):
            continue
        chosen = np.sort(rng.choice(len(view.vertex), size=min(fit.points_per_view, len(view.vertex)),
                                    replace=False))
        vertices = view.vertex[chosen]
        sounds = network.render(mesh.vertices[vertices], -mesh.normals[vertices], duration_s=fit.render_s,
                                sample_rate=config.audio.sample_rate)
        audio = [_clip_of_render(y, config) for y in sounds]
        samples += _samples(view, k, chosen, audio, entry, label, encoder, config)
    return samples or "no vertex is visible from any view"


def _real_object(dataset: ObjectFolderReal, entry: ObjectEntry, label: str, renderer: TableRenderer,
                 yaws: list[float], encoder: VisualEncoder, config: CaverConfig) -> list[Sample] | str:
    from scipy.spatial import cKDTree

    from caver_cli.audio.impact import process_recording
    from caver_cli.audio.io import load_audio

    fit = config.fit_weights
    contacts = dataset.contacts(entry)
    if not contacts:
        return "no contact has both a wav file and a contact point"
    mesh_file = dataset.mesh_file(entry)
    mesh = read_obj(mesh_file)
    scale = dataset.scale(entry)
    if float(mesh.extent.max()) * scale > fit.max_object_size_m:
        return f"{float(mesh.extent.max()) * scale:.2f} m long: larger than fit_weights.max_object_size_m"
    views = renderer.views(mesh_file, mesh, name=label, scale=scale, yaws=yaws, up_axis=fit.mesh_up_axis)
    points = np.array([c.point for c in contacts])
    best = np.full((len(views), len(contacts)), np.inf)
    nearest = np.zeros((len(views), len(contacts)), np.int64)
    for k, view in enumerate(views):
        if len(view.vertex):
            best[k], nearest[k] = cKDTree(mesh.vertices[view.vertex]).query(points)
    best *= scale
    per_view: dict[int, list[tuple[int, tuple]]] = {}
    failed, unreadable = 0, []
    for c, contact in enumerate(contacts):
        k = int(np.argmin(best[:, c]))
        if best[k, c] > fit.contact_tolerance_m:
            continue  # not seen from any viewpoint
        try:
            impact = process_recording(*load_audio(contact.audio), config.audio)
        except NoImpactError:
            failed += 1
            continue
        except AudioError as exc:  # an unreadable recording: the object's other contacts still count
            unreadable.append(exc.one_line())
            continue
        per_view.setdefault(k, []).append((int(nearest[k, c]), (impact.clip, impact.mcep, impact.peak,
                                                                impact.snr_db, impact.padded)))
    samples = []
    for k, hits in sorted(per_view.items()):
        samples += _samples(views[k], k, np.array([h[0] for h in hits]), [h[1] for h in hits], entry, label,
                            encoder, config)
    if not samples:
        unseen = len(contacts) - failed - len(unreadable)
        return (f"no usable contact among {len(contacts)}: {unseen} not seen within fit_weights.contact_tolerance_m"
                f" of a visible vertex, {failed} without a strike, {len(unreadable)} unreadable"
                + (f" ({unreadable[0]})" if unreadable else ""))
    return samples


def _samples(view: View, k: int, chosen: np.ndarray, audio: list[tuple], entry: ObjectEntry, label: str,
             encoder: VisualEncoder, config: CaverConfig) -> list[Sample]:
    """Encode the chosen visible vertices of a view and pair them with their audio."""
    from caver_cli.vision.candidates import Candidate
    from caver_cli.vision.features import COMPONENTS
    from caver_cli.vision.segment import SimSegmenter

    candidates = [Candidate(pixel=(int(view.pixel[i, 0]), int(view.pixel[i, 1])), point=view.point[i],
                            normal=view.normal[i], object=label, part=WHOLE_PART) for i in chosen]
    segmentation = SimSegmenter().segment(view.observation)
    features = encoder.encode(view.observation, segmentation, candidates)
    out = []
    for n, (candidate, (clip, mcep, peak, snr, padded)) in enumerate(zip(candidates, audio)):
        out.append(Sample(ok=True, scene=f"{entry.index}@{view.yaw_deg:g}", scene_index=k, step=0,
                          strategy="dataset", t_start=0.0, t_end=0.0, object=label, part=WHOLE_PART,
                          material=entry.category, label=entry.material[:32],
                          pixel=np.array(candidate.pixel, np.int32), point=candidate.point, normal=candidate.normal,
                          peak=float(peak), snr_db=float(snr), padded=bool(padded),
                          visual={c: features[c][n] for c in COMPONENTS}, clip=clip, mcep=mcep))
    return out


def _clip_of_render(y: np.ndarray, config: CaverConfig) -> tuple:
    """(clip, mcep, peak, snr, padded) of a clean render: the clip around its largest magnitude."""
    from caver_cli.audio.features import mcep
    from caver_cli.audio.impact import extract_clip

    sr = config.audio.sample_rate
    clip = extract_clip(y, sr, int(np.argmax(np.abs(y))), pre_s=config.audio.pre_peak_s,
                        post_s=config.audio.post_peak_s)
    return clip.samples, mcep(clip.samples, sr, config.audio), 1.0, float("inf"), clip.padded


def _scale(mesh: Mesh, entry: ObjectEntry) -> float:
    """Metres per mesh unit: objects.csv's size over the mesh's longest side (1 without a size)."""
    longest = float(mesh.extent.max())
    if longest <= 0:
        raise DatasetError(f"object {entry.index} ({entry.name}): the mesh is flat or a single point")
    return entry.size_m / longest if entry.size_m else 1.0
