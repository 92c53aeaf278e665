"""Pure geometry for the alignment success test (paper section 5.1, last paragraph).

"We first find a plane that best fits the cloth feature. We then project the feature
vertices onto this plane. If the line segment linking the parent joint of the end effector
to its center intersects the plane within the polygon formed by the projected feature, the
alignment has succeeded."

API (arrays in, arrays or bools out):
    fit_plane(points) -> (centroid (3,), unit normal (3,))           # SVD best fit
    plane_basis(normal) -> (u (3,), v (3,))                           # orthonormal in-plane axes
    project_to_plane(points, origin, normal) -> (k, 2)                # 2D coordinates
    point_in_polygon(point (2,), polygon (k, 2)) -> bool              # even-odd, concave ok
    segment_plane_intersection(a, b, origin, normal) -> (3,) | None
    segment_crosses_loop(a, b, loop_points) -> bool                   # the success test

Example:
    >>> import numpy as np
    >>> t = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    >>> loop = np.stack([0.1 * np.cos(t), 0.1 * np.sin(t), np.zeros_like(t)], axis=1)
    >>> segment_crosses_loop([0, 0, -0.1], [0, 0, 0.1], loop)
    True
"""

from __future__ import annotations

import numpy as np


def fit_plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares plane through ``points`` (k, 3), k >= 3: (centroid, unit normal).

    The normal is the singular vector of the centred points with the smallest singular
    value; its sign is arbitrary.
    """
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(P) < 3:
        raise ValueError(f"a plane needs at least 3 points, got {len(P)}")
    centroid = P.mean(axis=0)
    _, _, vt = np.linalg.svd(P - centroid, full_matrices=False)
    return centroid, vt[2] / np.linalg.norm(vt[2])


def plane_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning the plane with ``normal`` (u x v = normal)."""
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(n, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def project_to_plane(points: np.ndarray, origin: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """2D coordinates (k, 2) of ``points`` projected onto the plane (origin, normal)."""
    u, v = plane_basis(normal)
    d = np.asarray(points, dtype=float).reshape(-1, 3) - np.asarray(origin, dtype=float)
    return np.stack([d @ u, d @ v], axis=1)


def point_in_polygon(point: np.ndarray, polygon: np.ndarray) -> bool:
    """Whether 2D ``point`` lies inside the closed ``polygon`` (k, 2) (even-odd rule).

    Works for concave and self-touching loops; points exactly on an edge may go either way.
    """
    x, y = float(point[0]), float(point[1])
    P = np.asarray(polygon, dtype=float).reshape(-1, 2)
    xi, yi = P[:, 0], P[:, 1]
    xj, yj = np.roll(xi, 1), np.roll(yi, 1)
    straddles = (yi > y) != (yj > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = xi + (y - yi) * (xj - xi) / (yj - yi)
    return bool(np.count_nonzero(straddles & (x < x_cross)) % 2 == 1)


def segment_plane_intersection(
    a: np.ndarray, b: np.ndarray, origin: np.ndarray, normal: np.ndarray, eps: float = 1e-12
) -> np.ndarray | None:
    """Where segment a-b meets the plane, or None (no crossing, or parallel to it)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    n = np.asarray(normal, dtype=float)
    da = float((a - origin) @ n)
    db = float((b - origin) @ n)
    if abs(da - db) < eps or da * db > 0.0:
        return None
    s = da / (da - db)
    return a + s * (b - a)


def outward_normal(loop_points: np.ndarray, region_points: np.ndarray) -> np.ndarray:
    """The unit normal of a loop's best-fit plane that points away from the centroid of
    ``region_points`` (the garment region on one side of the opening): the way out."""
    loop = np.asarray(loop_points, dtype=float)
    _, normal = fit_plane(loop)
    if (loop.mean(axis=0) - np.asarray(region_points, dtype=float).mean(axis=0)) @ normal < 0:
        normal = -normal
    return normal


def segment_crosses_loop(a: np.ndarray, b: np.ndarray, loop_points: np.ndarray) -> bool:
    """The alignment success test: segment a-b (parent joint -> end-effector centre)
    crosses the best-fit plane of ``loop_points`` (k, 3, in loop order) inside the polygon
    of the projected loop.
    """
    origin, normal = fit_plane(loop_points)
    hit = segment_plane_intersection(a, b, origin, normal)
    if hit is None:
        return False
    polygon = project_to_plane(loop_points, origin, normal)
    return point_in_polygon(project_to_plane(hit, origin, normal)[0], polygon)


def fan_crossings(a: np.ndarray, b: np.ndarray, loop: np.ndarray) -> np.ndarray:
    """Where segment a-b crosses the triangle fan that spans a closed loop from its
    centroid: the crossings' parameters along a-b (0 at a, 1 at b), sorted.

    The fan follows the loop in 3D, so it spans a folded or crumpled opening as well as a
    flat one (:func:`segment_crosses_loop`'s best-fit plane does not: measured on a vest
    run, an arm through its crumpled armhole, 12 cm from the shoulder, read 0% for 3 s
    that way where the fan reads 97%)."""
    c = loop.mean(axis=0)
    p0, p1 = loop, np.roll(loop, -1, axis=0)
    d = b - a
    e1, e2 = p0 - c, p1 - c
    h = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, h)
    ok = np.abs(det) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = a - c
    u = inv * (h @ s)
    qv = np.cross(s, e1)
    v = inv * (qv @ d)
    t = inv * np.einsum("ij,ij->i", e2, qv)
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t <= 1)
    return np.sort(t[hit])


def surrounded(
    points: np.ndarray,
    axes: np.ndarray,
    vertices: np.ndarray,
    faces: np.ndarray,
    rays: int = 8,
    max_radius: float = 0.25,
    min_hits: int = 5,
) -> np.ndarray:
    """Which ``points`` the cloth surface surrounds, across each point's ``axes``.

    From each point, ``rays`` rays fan out evenly in the plane across its axis; the point
    is inside when at least ``min_hits`` of them hit a triangle within ``max_radius``.
    From outside a (convex) tube the tube covers less than half the circle, so at most 4
    of 8 evenly spaced rays can hit it: 5 of 8 tells inside from beside it, and still
    counts a point near a tube's obliquely cut end (a cuff or an armhole seam), where a
    few rays leave through the opening. Testing triangles rather than vertices keeps the
    answer right for a coarse mesh and for a wide sleeve whose wall the limb touches.
    """
    import open3d as o3d  # lazy: heavy, and needs libusb at import time

    points = np.atleast_2d(np.asarray(points, dtype=float))
    axes = np.atleast_2d(np.asarray(axes, dtype=float))
    if len(faces) == 0 or len(points) == 0:
        return np.zeros(len(points), dtype=bool)
    axes = axes / np.maximum(np.linalg.norm(axes, axis=1, keepdims=True), 1e-12)
    helper = np.where(np.abs(axes[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    e1 = np.cross(axes, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(axes, e1)
    ang = 2 * np.pi * np.arange(rays) / rays
    dirs = np.cos(ang)[None, :, None] * e1[:, None] + np.sin(ang)[None, :, None] * e2[:, None]
    origins = np.repeat(points[:, None], rays, axis=1)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.ascontiguousarray(vertices, dtype=np.float32)),
        o3d.core.Tensor(np.ascontiguousarray(faces, dtype=np.uint32)),
    )
    query = np.concatenate([origins, dirs], axis=2).reshape(-1, 6).astype(np.float32)
    t_hit = scene.cast_rays(o3d.core.Tensor(query))["t_hit"].numpy().reshape(len(points), rays)
    return (t_hit <= max_radius).sum(axis=1) >= min_hits


def tube_faces(faces: np.ndarray, region: np.ndarray) -> np.ndarray:
    """The triangles of a tube region (a boolean vertex mask): every face touching it,
    so that the strip stitched to the opening's loop belongs to the tube."""
    return faces[region[faces].any(axis=1)]
