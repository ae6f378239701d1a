"""Procedural surface textures, generated at run time (nothing is shipped).

Each kind imitates how a material class tends to look to a camera: wood grain, brushed metal,
glazed ceramic with highlights, pale translucent-looking glass, matte rubber, glossy plastic, paint,
and fabric weave. Look-alike objects of different materials (a white plastic and a white ceramic
mug) can share a kind and colour, which is exactly the ambiguity the paper reports.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

SIZE = 128


def _noise(rng: np.random.Generator, size: int, scale: int) -> np.ndarray:
    """Smooth value noise in [0, 1]: coarse random grid upsampled bilinearly."""
    coarse = rng.random((size // scale + 2, size // scale + 2))
    y = np.linspace(0, coarse.shape[0] - 2, size)
    x = np.linspace(0, coarse.shape[1] - 2, size)
    y0, x0 = np.floor(y).astype(int), np.floor(x).astype(int)
    fy, fx = (y - y0)[:, None], (x - x0)[None, :]
    a = coarse[y0][:, x0]
    b = coarse[y0][:, x0 + 1]
    c = coarse[y0 + 1][:, x0]
    d = coarse[y0 + 1][:, x0 + 1]
    return a * (1 - fy) * (1 - fx) + b * (1 - fy) * fx + c * fy * (1 - fx) + d * fy * fx


def texture_image(kind: str, color: tuple[float, float, float], seed: int) -> np.ndarray:
    """An RGB uint8 (SIZE, SIZE, 3) texture of ``kind`` around base ``color`` (0..1 RGB)."""
    rng = np.random.default_rng(seed)
    base = np.asarray(color, float)[None, None, :]
    yy, xx = np.mgrid[0:SIZE, 0:SIZE] / SIZE
    if kind == "wood":
        warp = _noise(rng, SIZE, 16) * 3.0
        rings = 0.5 + 0.5 * np.sin(2 * np.pi * (xx * 9.0 + warp))
        shade = 0.72 + 0.28 * rings[..., None] + 0.06 * (_noise(rng, SIZE, 4)[..., None] - 0.5)
    elif kind == "brushed-metal":
        streaks = rng.normal(0, 1, (SIZE, 1)).repeat(SIZE, axis=1)
        streaks = np.cumsum(streaks, axis=0) * 0.01
        shade = 0.85 + 0.1 * np.sin(2 * np.pi * yy * 40 + streaks)[..., None] + 0.1 * (xx[..., None] - 0.5)
    elif kind == "glazed":
        spots = (_noise(rng, SIZE, 8) > 0.82).astype(float)
        shade = 0.92 + 0.04 * _noise(rng, SIZE, 32)[..., None] + 0.25 * spots[..., None]
    elif kind == "glass":
        shade = 0.9 + 0.12 * (np.sin(2 * np.pi * (xx + 0.3 * yy) * 2.0)[..., None]) ** 8
        base = 0.55 * base + 0.45  # pale: the table shows "through" the glass
    elif kind == "matte":
        shade = 0.93 + 0.07 * (rng.random((SIZE, SIZE)) - 0.5)[..., None]
    elif kind == "glossy":
        highlight = np.exp(-(((xx - 0.3) ** 2 + (yy - 0.3) ** 2) / 0.02))
        shade = 0.95 + 0.35 * highlight[..., None]
    elif kind == "painted":
        shade = 0.9 + 0.1 * _noise(rng, SIZE, 32)[..., None]
    elif kind == "fabric":
        weave = (np.sin(2 * np.pi * xx * 32) * np.sin(2 * np.pi * yy * 32))[..., None]
        shade = 0.85 + 0.12 * weave + 0.05 * (rng.random((SIZE, SIZE))[..., None] - 0.5)
    else:
        raise ValueError(f"unknown texture kind {kind!r}")
    return (np.clip(base * shade, 0, 1) * 255).astype(np.uint8)


class TextureCache:
    """Writes each (kind, colour, seed) texture once as a PNG and loads it into a pybullet client."""

    def __init__(self, client, folder: Path) -> None:
        self._client = client
        self._folder = folder
        self._ids: dict[tuple, int] = {}

    def get(self, kind: str, color: tuple[float, float, float], seed: int) -> int:
        key = (kind, tuple(round(c, 4) for c in color), seed)
        if key not in self._ids:
            from PIL import Image

            path = self._folder / f"tex-{len(self._ids):04d}.png"
            Image.fromarray(texture_image(kind, color, seed)).save(path)
            self._ids[key] = self._client.loadTexture(str(path))
        return self._ids[key]
