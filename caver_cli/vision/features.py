"""The five-component visual feature f(x) of a candidate point (paper eq. 1).

    f(x) = [ obj_mask, part_mask, obj_crop, part_crop, patch ]

* ``obj_mask`` / ``part_mask``: mask embeddings. The paper takes them from GroundedSAM; no SAM
  weights exist here, so, as SAM's own embeddings do, they pool the image encoder's dense feature map
  under the mask: the whole capture goes through the backbone once (long side ``vision.dense_size``
  pixels) and the mask's embedding is the mean over its pixels of the bilinearly upsampled feature
  map. Computed as (A_v^T M A_u) . F with the interpolation matrices A, so the upsampled map never
  exists and a mask smaller than a feature cell still weighs the cells around it correctly.
* ``obj_crop`` / ``part_crop``: the object's / part's bounding square (plus ``vision.crop_margin``
  of context per side) resampled to ``vision.input_size`` and globally average-pooled.
* ``patch``: a square of side ``vision.patch_size_m`` metres centred on the candidate pixel (its
  pixel size follows from the depth: f * side / z), resampled to ``vision.patch_input_size``.

All crops and patches are cut from the normalised image in one ``roi_align`` call each (bilinear,
area-adaptive sampling, so large boxes are anti-aliased). Object and part features are computed
once per capture and shared by its candidates; patches are batched; both are cached per capture
(keyed by a digest of the images, cameras and masks) so repeated calls cost nothing.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from caver_cli.config import VisionConfig
from caver_cli.errors import PerceptionError
from caver_cli.robots.base import Observation
from caver_cli.vision.candidates import Candidate
from caver_cli.vision.encoder import Backbone, load_backbone
from caver_cli.vision.segment import Segmentation

if TYPE_CHECKING:
    import torch

COMPONENTS = ("obj_mask", "part_mask", "obj_crop", "part_crop", "patch")
"""Component names, in the order of paper eq. 1 (also the store's ``visual/<name>`` columns)."""

_PATCH_BATCH = 128  # patches per backbone call
_CACHED_CAPTURES = 4


@dataclass
class _CaptureFeatures:
    """Everything computed for one capture: the image tensor, region and patch features."""

    image: torch.Tensor
    objects: dict[str, tuple[np.ndarray, np.ndarray]]  # object -> (mask embedding, crop feature)
    parts: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]]
    patches: dict[tuple[int, int], np.ndarray] = field(default_factory=dict)


class VisualEncoder:
    """Computes f(x) for candidates of a capture with the configured backbone."""

    def __init__(self, cfg: VisionConfig, backbone: Backbone | None = None) -> None:
        self.cfg = cfg
        self.backbone = backbone if backbone is not None else load_backbone(cfg)
        self._cache: OrderedDict[str, _CaptureFeatures] = OrderedDict()

    def component_dims(self) -> dict[str, int]:
        """Width of each component (the store's ``visual/<name>`` column widths)."""
        return {name: self.backbone.dim for name in COMPONENTS}

    def encode(self, observation: Observation, segmentation: Segmentation,
               candidates: Sequence[Candidate]) -> dict[str, np.ndarray]:
        """The five components for every candidate: name -> float32 (len(candidates), D)."""
        capture = self._capture(observation, segmentation)
        missing = [c for c in candidates if c.pixel not in capture.patches]
        if missing:
            new = self._patches(capture.image, observation, missing)
            capture.patches.update(zip((c.pixel for c in missing), new))
        out = {name: np.empty((len(candidates), self.backbone.dim), np.float32) for name in COMPONENTS}
        for i, c in enumerate(candidates):
            if c.object not in capture.objects or (c.object, c.part) not in capture.parts:
                raise PerceptionError(f"candidate on '{c.object}/{c.part}' but the segmentation has no such "
                                      "part", "Encode candidates made from this capture's segmentation")
            out["obj_mask"][i], out["obj_crop"][i] = capture.objects[c.object]
            out["part_mask"][i], out["part_crop"][i] = capture.parts[(c.object, c.part)]
            out["patch"][i] = capture.patches[c.pixel]
        return out

    # ------------------------------------------------------------------ per capture
    def _capture(self, observation: Observation, segmentation: Segmentation) -> _CaptureFeatures:
        key = _fingerprint(observation, segmentation)
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
            return hit
        if segmentation.shape != observation.depth.shape:
            raise PerceptionError(f"segmentation is {segmentation.shape}, the capture {observation.depth.shape}")
        image = self.backbone.prepare(observation.rgb)
        regions = [("object", o, segmentation.object_mask(o)) for o in segmentation.objects]
        regions += [("part", name, mask) for name, mask in segmentation.part_masks.items()]
        masks = np.stack([m for _, _, m in regions]) if regions else np.zeros((0, *segmentation.shape), bool)
        mask_emb = self._mask_embeddings(image, masks)
        crop_emb = self._crops(image, masks)
        capture = _CaptureFeatures(image=image, objects={}, parts={})
        for (kind, name, _), m, c in zip(regions, mask_emb, crop_emb):
            (capture.objects if kind == "object" else capture.parts)[name] = (m, c)
        self._cache[key] = capture
        while len(self._cache) > _CACHED_CAPTURES:
            self._cache.popitem(last=False)
        return capture

    def _mask_embeddings(self, image: torch.Tensor, masks: np.ndarray) -> np.ndarray:
        """(K, H, W) masks -> (K, D): mean of the upsampled dense feature map under each mask."""
        import torch.nn.functional as F

        if not len(masks):
            return np.zeros((0, self.backbone.dim), np.float32)
        h, w = masks.shape[1:]
        scale = self.cfg.dense_size / max(h, w)
        resized = F.interpolate(image, size=(max(32, round(h * scale)), max(32, round(w * scale))),
                                mode="bilinear", align_corners=False)
        fmap = self.backbone.dense(resized)[0].cpu().numpy()  # (D, h', w')
        dim, fh, fw = fmap.shape
        a_v, a_u = _interpolation(h, fh), _interpolation(w, fw)
        weights = a_v.T @ masks.astype(np.float32) @ a_u  # (K, h', w')
        counts = masks.reshape(len(masks), -1).sum(axis=1, dtype=np.float64)
        emb = weights.reshape(len(masks), -1) @ fmap.reshape(dim, -1).T
        return (emb / counts[:, None]).astype(np.float32)

    def _crops(self, image: torch.Tensor, masks: np.ndarray) -> np.ndarray:
        """(K, H, W) masks -> (K, D): pooled features of each mask's bounding square with context."""
        boxes = np.zeros((len(masks), 4))
        for i, mask in enumerate(masks):
            rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
            x0, x1, y0, y1 = cols[0], cols[-1] + 1, rows[0], rows[-1] + 1
            half = max(x1 - x0, y1 - y0) * (0.5 + self.cfg.crop_margin)
            cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
            boxes[i] = (cx - half, cy - half, cx + half, cy + half)
        return self._pool_boxes(image, boxes, self.cfg.input_size, batch=len(boxes) or 1)

    def _patches(self, image: torch.Tensor, observation: Observation,
                 candidates: Sequence[Candidate]) -> np.ndarray:
        """Pooled features of the metric patch around each candidate's pixel."""
        side = patch_side_px(np.array([c.point for c in candidates], np.float64), observation,
                             self.cfg.patch_size_m)
        centre = np.array([c.pixel for c in candidates], np.float64) + 0.5
        boxes = np.concatenate([centre - side[:, None] / 2, centre + side[:, None] / 2], axis=1)
        return self._pool_boxes(image, boxes, self.cfg.patch_input_size, batch=_PATCH_BATCH)

    def _pool_boxes(self, image: torch.Tensor, boxes: np.ndarray, size: int, batch: int) -> np.ndarray:
        """Resample (x0, y0, x1, y1) pixel boxes of ``image`` to size x size and pool their features."""
        import torch
        from torchvision.ops import roi_align

        out = np.empty((len(boxes), self.backbone.dim), np.float32)
        for start in range(0, len(boxes), batch):
            chunk = torch.from_numpy(boxes[start:start + batch]).float()
            rois = torch.cat([torch.zeros(len(chunk), 1), chunk], dim=1)
            crops = roi_align(image, rois, output_size=(size, size), spatial_scale=1.0, sampling_ratio=-1,
                              aligned=True)
            out[start:start + len(chunk)] = self.backbone.pooled(crops)
        return out


def patch_side_px(points: np.ndarray, observation: Observation, side_m: float) -> np.ndarray:
    """Pixel side of a ``side_m``-metre square facing the camera at each of (N, 3) world points:
    f * side / z, at least 2 pixels, rounded to 1/8 pixel. The rounding makes every box corner and
    ``roi_align`` sample position exactly representable, so identical image content gives
    bit-identical patches wherever it lies in the image."""
    k, pose = observation.intrinsics, observation.extrinsics
    z = (np.asarray(points, np.float64) - pose[:3, 3]) @ pose[:3, 2]  # camera-frame depth
    if not np.all(z > 0):
        raise PerceptionError("a candidate point lies behind the camera", "Make candidates from this capture")
    return np.round(np.maximum(2.0, side_m * 0.5 * (k[0, 0] + k[1, 1]) / z) * 8.0) / 8.0


def _interpolation(n_pixels: int, n_cells: int) -> np.ndarray:
    """(n_pixels, n_cells) bilinear weights of feature cells at each pixel (align_corners=False)."""
    coord = np.clip((np.arange(n_pixels) + 0.5) * n_cells / n_pixels - 0.5, 0, n_cells - 1)
    low = np.floor(coord).astype(np.int64)
    high = np.minimum(low + 1, n_cells - 1)
    frac = coord - low
    a = np.zeros((n_pixels, n_cells), np.float32)
    np.add.at(a, (np.arange(n_pixels), low), 1 - frac)
    np.add.at(a, (np.arange(n_pixels), high), frac)
    return a


def _fingerprint(observation: Observation, segmentation: Segmentation) -> str:
    digest = hashlib.blake2b(digest_size=16)
    for array in (observation.rgb, observation.depth, observation.intrinsics, observation.extrinsics):
        digest.update(np.ascontiguousarray(array).tobytes())
    digest.update(segmentation.fingerprint.encode())
    return digest.hexdigest()
