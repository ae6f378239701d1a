"""Point clouds from RGB-D observations."""

from __future__ import annotations

import numpy as np


def backproject(depth: np.ndarray, intrinsics: np.ndarray, extrinsics: np.ndarray,
                mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World points of every valid depth pixel (optionally only under ``mask``).

    ``intrinsics`` is the 3x3 pinhole matrix and ``extrinsics`` camera-to-world (OpenCV axes: x right,
    y down, z forward). Returns (points (N,3) in the world frame, pixels (N,2) as (u, v)).
    """
    h, w = depth.shape
    valid = np.isfinite(depth) & (depth > 0)
    if mask is not None:
        valid &= mask
    v, u = np.nonzero(valid)
    z = depth[v, u].astype(np.float64)
    fx, fy, cx, cy = intrinsics[0, 0], intrinsics[1, 1], intrinsics[0, 2], intrinsics[1, 2]
    cam = np.stack([(u - cx) * z / fx, (v - cy) * z / fy, z], axis=1)
    world = cam @ extrinsics[:3, :3].T + extrinsics[:3, 3]
    return world, np.stack([u, v], axis=1)
