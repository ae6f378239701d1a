"""Segmenters: object and part masks for a capture, prompted with the scene's object list.

The paper prompts GroundedSAM with the ground-truth object names. Here a :class:`Segmenter` is
anything with ``segment(observation) -> Segmentation``; two ship:

* :class:`SimSegmenter` (``vision.segmenter: sim``) reads the segmentation image a simulator
  attaches to its observations (``Observation.segmentation`` + ``segment_labels``).
* :class:`MaskFileSegmenter` (``vision.segmenter: masks``) reads PNG masks made offline (by
  GroundedSAM or by hand) for real captures. Layout of ``vision.mask_dir``::

      mask_dir/
        <frame>/                 one folder per segmented frame, any name
          rgb.png                the colour image the masks were made from
          <object>.png           the object's mask (non-zero grey level = object; alpha is ignored)
          <object>/<part>.png    optional part masks of that object

  A capture uses the frame whose ``rgb.png`` is nearest to its image (mean absolute difference
  over pixels and channels, 0..255), which must be at most ``vision.mask_max_rgb_difference``: a
  fixed camera re-capturing the same arrangement matches its frame despite sensor noise, and a
  changed scene is an error rather than silently wrong masks. Without ``<object>.png`` the object
  is the union of its parts. Object pixels that no part mask covers belong to the part
  ``whole`` (all of the object when it has no part masks).

Both keep only the prompted objects (``Observation.objects``; every labelled object when that
list is empty). A pixel belongs to at most one (object, part): where masks overlap, the object
listed first and then the part name sorted first wins.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Protocol

import numpy as np

from caver_cli.config import VisionConfig
from caver_cli.errors import ConfigError, PerceptionError
from caver_cli.robots.base import Observation

WHOLE_PART = "whole"


@dataclass(frozen=True)
class Segmentation:
    """Object and part masks of one capture as a label image.

    ``labels`` (H, W) int32 holds an index into ``names`` (``(object, part)``) or -1. Objects keep
    the prompt order; masks by name are :meth:`object_mask` / :meth:`part_mask`, or all at once
    :attr:`object_masks` / :attr:`part_masks`.
    """

    labels: np.ndarray
    names: tuple[tuple[str, str], ...]

    def __post_init__(self) -> None:
        if self.labels.ndim != 2 or self.labels.dtype != np.int32:
            raise ValueError(f"labels must be an (H, W) int32 image, got {self.labels.dtype} {self.labels.shape}")

    @property
    def shape(self) -> tuple[int, int]:
        return self.labels.shape[0], self.labels.shape[1]

    @cached_property
    def objects(self) -> tuple[str, ...]:
        """Objects with at least one pixel, in prompt order."""
        present = set(np.unique(self.labels[self.labels >= 0]).tolist())
        return tuple(dict.fromkeys(o for i, (o, _) in enumerate(self.names) if i in present))

    def parts(self, obj: str) -> tuple[str, ...]:
        """Visible parts of ``obj``."""
        return tuple(p for o, p in self.part_masks if o == obj)

    def object_mask(self, obj: str) -> np.ndarray:
        try:
            return self.object_masks[obj]
        except KeyError:
            raise PerceptionError(f"object '{obj}' is not in this segmentation",
                                  f"Visible objects: {', '.join(self.objects) or 'none'}") from None

    def part_mask(self, obj: str, part: str) -> np.ndarray:
        try:
            return self.part_masks[(obj, part)]
        except KeyError:
            raise PerceptionError(f"part '{obj}/{part}' is not in this segmentation",
                                  f"Parts of '{obj}': {', '.join(self.parts(obj)) or 'none'}") from None

    @cached_property
    def part_masks(self) -> dict[tuple[str, str], np.ndarray]:
        """(object, part) -> (H, W) bool, only parts with pixels."""
        out = {}
        for i, name in enumerate(self.names):
            mask = self.labels == i
            if mask.any():
                out[name] = mask
        return out

    @cached_property
    def object_masks(self) -> dict[str, np.ndarray]:
        """object -> (H, W) bool (the union of its parts), only visible objects."""
        out: dict[str, np.ndarray] = {}
        for (obj, _), mask in self.part_masks.items():
            out[obj] = out[obj] | mask if obj in out else mask.copy()
        return out

    def label_at(self, u: int, v: int) -> tuple[str, str] | None:
        """(object, part) under pixel (u, v), or None."""
        index = int(self.labels[v, u])
        return None if index < 0 else self.names[index]

    @cached_property
    def fingerprint(self) -> str:
        """A digest of the masks and names (a feature cache key)."""
        digest = hashlib.blake2b(self.labels.tobytes(), digest_size=16)
        digest.update(repr((self.labels.shape, self.names)).encode())
        return digest.hexdigest()


class Segmenter(Protocol):
    """Object and part masks for a capture; the prompt is ``observation.objects``."""

    def segment(self, observation: Observation) -> Segmentation: ...


class SimSegmenter:
    """The simulator's segmentation image, restricted to the prompted objects."""

    def segment(self, observation: Observation) -> Segmentation:
        if observation.segmentation is None:
            raise PerceptionError("this capture has no segmentation image (vision.segmenter is 'sim')",
                                  "Use a simulated robot, or --set vision.segmenter=masks with mask files")
        seg = np.asarray(observation.segmentation)
        if seg.shape != observation.depth.shape:
            raise PerceptionError(f"segmentation image is {seg.shape}, depth is {observation.depth.shape}")
        labels = observation.segment_labels
        prompt = observation.objects or tuple(dict.fromkeys(o for o, _ in labels.values()))
        rank = {o: i for i, o in enumerate(prompt)}
        ids = sorted((i for i, (o, _) in labels.items() if o in rank),
                     key=lambda i: (rank[labels[i][0]], labels[i][1], i))
        names = tuple(dict.fromkeys(labels[i] for i in ids))
        index_of = {name: k for k, name in enumerate(names)}
        lut_keys = np.array(ids, dtype=np.int64)
        lut_vals = np.array([index_of[labels[i]] for i in ids], dtype=np.int32)
        out = np.full(seg.shape, -1, np.int32)
        if len(ids):
            order = np.argsort(lut_keys)
            lut_keys, lut_vals = lut_keys[order], lut_vals[order]
            pos = np.clip(np.searchsorted(lut_keys, seg), 0, len(lut_keys) - 1)
            hit = lut_keys[pos] == seg
            out[hit] = lut_vals[pos[hit]]
        return Segmentation(labels=out, names=names)


class MaskFileSegmenter:
    """PNG masks on disk (layout in the module docstring), matched to captures by their image."""

    def __init__(self, mask_dir: str | Path, max_rgb_difference: float) -> None:
        self.mask_dir = Path(mask_dir)
        if not self.mask_dir.is_dir():
            raise ConfigError(f"mask folder not found: {self.mask_dir}",
                              "Set vision.mask_dir to a folder of <frame>/rgb.png + <object>.png masks")
        self.max_rgb_difference = float(max_rgb_difference)
        self._frames = sorted(p for p in self.mask_dir.iterdir() if p.is_dir())
        if not self._frames:
            raise ConfigError(f"mask folder {self.mask_dir} has no frame folders",
                              "Put each frame's rgb.png and <object>.png masks in a subfolder")
        self._rgb: dict[Path, np.ndarray] = {}

    def segment(self, observation: Observation) -> Segmentation:
        frame = self._match(observation.rgb)
        shape = observation.depth.shape
        objects = sorted({p.stem for p in frame.glob("*.png") if p.name != "rgb.png"}
                         | {p.name for p in frame.iterdir() if p.is_dir()})
        prompt = observation.objects or tuple(objects)
        names: list[tuple[str, str]] = []
        labels = np.full(shape, -1, np.int32)
        for obj in prompt:
            if obj not in objects:
                continue  # prompted but not found: not visible in this frame
            parts = {p.stem: _read_mask(p, shape) for p in sorted((frame / obj).glob("*.png"))}
            whole_file = frame / f"{obj}.png"
            whole = _read_mask(whole_file, shape) if whole_file.is_file() else np.any(
                list(parts.values()), axis=0)
            free = whole & (labels < 0)
            for part, mask in parts.items():
                mask = mask & free
                if mask.any():
                    labels[mask] = len(names)
                    names.append((obj, part))
                    free &= ~mask
            if free.any():
                labels[free] = len(names)
                names.append((obj, WHOLE_PART))
        return Segmentation(labels=labels, names=tuple(names))

    def _match(self, rgb: np.ndarray) -> Path:
        """The frame whose rgb.png is nearest to ``rgb`` (within the configured difference)."""
        rgb = np.asarray(rgb, np.int16)
        scores = []
        for frame in self._frames:
            ref = self._rgb.get(frame)
            if ref is None:
                ref = self._rgb[frame] = _read_rgb(frame / "rgb.png")
            scores.append(float(np.abs(ref - rgb).mean()) if ref.shape == rgb.shape else np.inf)
        best = int(np.argmin(scores))
        if scores[best] > self.max_rgb_difference:
            closest = (f"the closest is {self._frames[best].name} (difference {scores[best]:.1f})"
                       if np.isfinite(scores[best]) else f"none has the capture's size {rgb.shape[1]}x{rgb.shape[0]}")
            raise PerceptionError(f"no mask frame in {self.mask_dir} matches this capture: {closest}",
                                  "Segment this capture and add its folder, or raise "
                                  "vision.mask_max_rgb_difference")
        return self._frames[best]


def make_segmenter(cfg: VisionConfig) -> Segmenter:
    """The segmenter ``vision.segmenter`` names."""
    if cfg.segmenter == "sim":
        return SimSegmenter()
    if cfg.mask_dir is None:
        raise ConfigError("vision.segmenter is 'masks' but vision.mask_dir is not set",
                          "Set --set vision.mask_dir=FOLDER")
    return MaskFileSegmenter(cfg.mask_dir, cfg.mask_max_rgb_difference)


def _read_png(path: Path, mode: str) -> np.ndarray:
    """A PNG converted to PIL ``mode`` ("RGB" or "L"; alpha is dropped)."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as image:
            return np.asarray(image.convert(mode))
    except FileNotFoundError:
        raise PerceptionError(f"mask file not found: {path}", "Check the mask folder layout") from None
    except (UnidentifiedImageError, OSError) as exc:
        raise PerceptionError(f"{path} is not a readable PNG image ({exc})", "Re-export it as PNG") from exc


def _read_rgb(path: Path) -> np.ndarray:
    return np.asarray(_read_png(path, "RGB"), np.int16)


def _read_mask(path: Path, shape: tuple[int, int]) -> np.ndarray:
    mask = _read_png(path, "L") != 0
    if mask.shape != shape:
        raise PerceptionError(f"mask {path} is {mask.shape[1]}x{mask.shape[0]}, the capture is "
                              f"{shape[1]}x{shape[0]}", "Masks must have the capture's size")
    return mask
