"""Point-capsule geometry for measuring cloth penetration into bodies (pure numpy)."""

from __future__ import annotations

import numpy as np


def point_segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from each point (N, 3) to each segment a-b (K, 3): shape (N, K)."""
    ab = b - a
    denom = np.maximum(np.einsum("kj,kj->k", ab, ab), 1e-18)
    ap = points[:, None, :] - a[None, :, :]
    t = np.clip(np.einsum("nkj,kj->nk", ap, ab) / denom, 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - closest, axis=2)


def capsule_penetration(
    points: np.ndarray, a: np.ndarray, b: np.ndarray, radius: np.ndarray, chunk: int = 4096
) -> np.ndarray:
    """Depth of each point inside the union of capsules (m; 0 when outside all of them)."""
    out = np.zeros(len(points))
    for s in range(0, len(points), chunk):
        d = point_segment_distance(points[s : s + chunk], a, b)
        out[s : s + chunk] = np.maximum(0.0, (radius[None, :] - d).max(axis=1))
    return out
