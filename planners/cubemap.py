"""Cube-map feedback for the alignment action (paper section 5.1, Figure 4 right).

A virtual camera at the end effector renders the cloth into all six faces of a cube map,
each pixel coloured by the geodesic distance to the target feature (:mod:`planners.geodesic`)
at the point the pixel sees. The pixel of smallest distance gives the direction of the
intermediate goal; rendering all six faces lets the goal lie sideways or behind.

Rendering is ray casting with Open3D's Embree-backed ``RaycastingScene`` (rebuilt each call,
since the cloth moves): it returns the hit triangle and its barycentric coordinates, so the
field is interpolated exactly, in float64, with no 8-bit quantisation, and a camera sitting
in the cloth causes no near-plane trouble (NOTES-pybullet-cloth.md: TinyRenderer has none of
these). Which layer a pixel sees follows the triangle's orientation: faces point out of the
garment, so a ray meeting a face from the front (direction . normal < 0) sees the outer
layer, otherwise the inner one.

API:
    cm = CubeMapFeedback(resolution=32)
    fb = cm.feedback(eye (3,), vertices (V, 3), faces (F, 3), inner (V,), outer (V,))
        -> Feedback(direction (3,) unit | None, distance, hit_point (3,) | None, hit_count)
    images = cm.render(eye, vertices, faces, inner, outer) -> CubeMapImages
        images.values / .depth / .layer: (6, R, R); .directions: (6, R, R, 3);
        images.feedback() -> Feedback;  FACE_NAMES gives the face order (+x, -x, ...).

Example:
    >>> import numpy as np
    >>> v = np.array([[1, -1, -1], [1, 1, -1], [1, 0, 1]], float)
    >>> f = np.array([[0, 2, 1]])
    >>> fb = CubeMapFeedback(8).feedback(np.zeros(3), v, f, np.ones(3), np.array([0.0, 1, 1]))
    >>> bool(fb.direction[0] > 0.5), fb.hit_count > 0
    (True, True)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FACE_NAMES = ("+x", "-x", "+y", "-y", "+z", "-z")
# Forward and up of each cube face; right = forward x up (a right-handed camera).
_FORWARD = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
_UP = np.array([[0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 1], [-1, 0, 0], [1, 0, 0]], float)
_RIGHT = np.cross(_FORWARD, _UP)
_UNREACHABLE = 1e30  # stands in for np.inf while interpolating


@dataclass(frozen=True)
class Feedback:
    """The intermediate goal seen from the eye.

    Attributes:
        direction: unit vector from the eye towards the pixel of smallest distance, or None
            when no pixel sees cloth with a finite distance.
        distance: that pixel's geodesic distance (m); np.inf when ``direction`` is None.
        hit_point: the cloth point that pixel sees (world), or None.
        hit_count: pixels that see cloth.
    """

    direction: np.ndarray | None
    distance: float
    hit_point: np.ndarray | None
    hit_count: int


@dataclass(frozen=True)
class CubeMapImages:
    """The six rendered faces, in ``FACE_NAMES`` order.

    Attributes:
        eye: camera position (3,).
        values: (6, R, R) geodesic distance per pixel; np.inf where nothing is hit (or the
            surface is unreachable).
        depth: (6, R, R) ray length to the hit (m); np.inf where nothing is hit.
        layer: (6, R, R) int8: 1 outer layer seen, 0 inner, -1 no hit.
        directions: (6, R, R, 3) unit ray direction of every pixel.
        tie_tol: distances within this of the minimum count as ties (m).
    """

    eye: np.ndarray
    values: np.ndarray
    depth: np.ndarray
    layer: np.ndarray
    directions: np.ndarray
    tie_tol: float = 1e-6

    def feedback(self) -> Feedback:
        """The pixel of smallest distance; ties go to the nearest hit, then the first pixel."""
        hits = np.isfinite(self.depth)
        n_hit = int(hits.sum())
        vals = self.values.reshape(-1)
        if n_hit == 0 or not np.isfinite(vals).any():
            return Feedback(None, float("inf"), None, n_hit)
        best = float(np.min(vals))
        tied = np.flatnonzero(vals <= best + self.tie_tol)
        pick = int(tied[np.argmin(self.depth.reshape(-1)[tied])])
        d = self.directions.reshape(-1, 3)[pick]
        t = float(self.depth.reshape(-1)[pick])
        return Feedback(d.copy(), float(vals[pick]), self.eye + t * d, n_hit)


def cube_directions(resolution: int) -> np.ndarray:
    """Unit ray directions through the pixel centres of the six faces, (6, R, R, 3)."""
    s = (np.arange(resolution) + 0.5) / resolution * 2.0 - 1.0
    # Row 0 is the top of the image (up = +1), column 0 the left (right = -1).
    up = -s[:, None, None]
    right = s[None, :, None]
    fwd, r, u = _FORWARD, _RIGHT, _UP
    d = fwd[:, None, None] + right[None] * r[:, None, None] + up[None] * u[:, None, None]
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


class CubeMapFeedback:
    """Renders geodesic fields into a cube map at the end effector (section 5.1).

    Args:
        resolution: pixels per face side (32 or 64 in practice).
    """

    def __init__(self, resolution: int = 32) -> None:
        if resolution < 1:
            raise ValueError(f"resolution must be positive, got {resolution}")
        import open3d  # lazy: heavy, and needs libusb at import time

        self._o3d = open3d
        self.resolution = resolution
        self.directions = cube_directions(resolution)
        self._dirs_flat = self.directions.reshape(-1, 3).astype(np.float32)

    def render(
        self,
        eye: np.ndarray,
        vertices: np.ndarray,
        faces: np.ndarray,
        inner: np.ndarray,
        outer: np.ndarray,
    ) -> CubeMapImages:
        """Ray-cast the cloth from ``eye`` and colour the pixels by the layer they see.

        Args:
            eye: camera position (3,), world.
            vertices: current cloth vertices (V, 3).
            faces: triangles (F, 3), normals pointing out of the garment.
            inner, outer: per-vertex field values (V,) of the two layers.
        """
        o3d = self._o3d
        eye = np.asarray(eye, dtype=float).reshape(3)
        X = np.ascontiguousarray(vertices, dtype=np.float32)
        Fi = np.ascontiguousarray(faces, dtype=np.uint32)
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(o3d.core.Tensor(X), o3d.core.Tensor(Fi))
        rays = np.empty((len(self._dirs_flat), 6), dtype=np.float32)
        rays[:, :3] = eye
        rays[:, 3:] = self._dirs_flat
        ans = scene.cast_rays(o3d.core.Tensor(rays))
        t_hit = ans["t_hit"].numpy().astype(float)
        prim = ans["primitive_ids"].numpy()
        uv = ans["primitive_uvs"].numpy().astype(float)

        hit = np.isfinite(t_hit) & (prim != o3d.t.geometry.RaycastingScene.INVALID_ID)
        n_rays = len(t_hit)
        values = np.full(n_rays, np.inf)
        layer = np.full(n_rays, -1, dtype=np.int8)
        if hit.any():
            F = np.asarray(faces, dtype=np.int64)[prim[hit].astype(np.int64)]
            V64 = np.asarray(vertices, dtype=float)
            normal = np.cross(V64[F[:, 1]] - V64[F[:, 0]], V64[F[:, 2]] - V64[F[:, 0]])
            sees_outer = np.einsum("ij,ij->i", self._dirs_flat[hit], normal) < 0.0
            fields = np.stack([_finite(inner), _finite(outer)])  # (2, V)
            lay = sees_outer.astype(np.int64)
            f_corner = fields[lay[:, None], F]  # (h, 3)
            u, v = uv[hit, 0], uv[hit, 1]
            val = (1.0 - u - v) * f_corner[:, 0] + u * f_corner[:, 1] + v * f_corner[:, 2]
            val[val >= 0.5 * _UNREACHABLE] = np.inf
            values[hit] = val
            layer[hit] = lay
        t_hit[~hit] = np.inf
        shape = self.directions.shape[:3]
        return CubeMapImages(
            eye, values.reshape(shape), t_hit.reshape(shape), layer.reshape(shape), self.directions
        )

    def feedback(
        self,
        eye: np.ndarray,
        vertices: np.ndarray,
        faces: np.ndarray,
        inner: np.ndarray,
        outer: np.ndarray,
    ) -> Feedback:
        """Direction to the visible cloth point of smallest geodesic distance (Eq. 2's d)."""
        return self.render(eye, vertices, faces, inner, outer).feedback()


def _finite(field: np.ndarray) -> np.ndarray:
    f = np.asarray(field, dtype=float)
    return np.where(np.isfinite(f), f, _UNREACHABLE)
