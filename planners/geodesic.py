"""Geodesic distance to a cloth feature on the garment's two-layer mesh (paper section 5.1).

The garment is read as two layers: every vertex i has an *inner* copy (facing the body)
and an *outer* copy (the side the face normals point to). The copies are one node at
boundary vertices (cuffs, hems, openings: vertices on edges with a single face), so the
only way from one side of the cloth to the other is around an edge of the cloth.

Distances propagate from the feature vertices on the intended layer. ``allowed_first_step``
(a boolean vertex mask, e.g. the torso side of an armhole) restricts the first step out of
the feature to one side of it: the paper's "adding only the vertices on that side of the
sleeve feature to the initial queue", which cuts the intended layer at the feature, so the
vertices inside the sleeve get large distances and the shortest path to the armhole never
runs through the cuff.

Method: Dijkstra over the mesh edges plus "flip" edges, which join the opposite vertices of
two adjacent triangles with their distance in the unfolded pair (added only where that
straight line crosses the shared edge). This cuts the error of edge-only Dijkstra (15-17 %)
to about 3 % (NOTES-pybullet-cloth.md, measured against exact geodesics) at a few ms for
5k vertices; the heat method is more accurate (1.5 %) but needs a 30-900 ms factorisation
and cannot express the one-sided first step. Compute once on the rest mesh: a 5 % stretch
changes geodesics by about 2.5 %.

API:
    mesh = TwoLayerMesh(vertices (V, 3), faces (F, 3))
    field = mesh.field(feature, layer="inner", allowed_first_step=None) -> GeodesicField
    field.inner, field.outer                    # (V,) distances (m); np.inf: unreachable
    GeodesicField.from_mesh(vertices, faces, feature, layer=..., allowed_first_step=...)
    loop_side(faces, loop, seed) -> (V,) bool   # one side of a vertex loop, for the mask
    boundary_vertices(faces, n_vertices) -> (V,) bool

Example:
    >>> import numpy as np
    >>> v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    >>> f = np.array([[0, 1, 2], [1, 3, 2]])
    >>> field = GeodesicField.from_mesh(v, f, [0])
    >>> round(float(field.inner[3]), 3)
    1.414
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

LAYERS = ("inner", "outer")


def _edge_faces(faces: np.ndarray, n_vertices: int):
    """Undirected edges (E, 2), and per edge its faces' opposite vertices (E, 2; -1: none)
    and face count."""
    F = np.asarray(faces, dtype=np.int64)
    a = F.reshape(-1)
    b = F[:, [1, 2, 0]].reshape(-1)
    opp = F[:, [2, 0, 1]].reshape(-1)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = lo * n_vertices + hi
    order = np.argsort(key, kind="stable")
    key_s = key[order]
    uniq, start, count = np.unique(key_s, return_index=True, return_counts=True)
    edges = np.stack([uniq // n_vertices, uniq % n_vertices], axis=1)
    opposite = np.full((len(uniq), 2), -1, dtype=np.int64)
    opposite[:, 0] = opp[order[start]]
    two = count >= 2
    opposite[two, 1] = opp[order[start[two] + 1]]
    return edges, opposite, count


def boundary_vertices(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """Vertices on edges that belong to a single face, as a (V,) bool mask."""
    edges, _, count = _edge_faces(faces, n_vertices)
    mask = np.zeros(n_vertices, dtype=bool)
    mask[edges[count == 1].reshape(-1)] = True
    return mask


def loop_side(faces: np.ndarray, loop: Sequence[int], seed: int, n_vertices: int | None = None):
    """The vertices connected to ``seed`` without passing through ``loop``, (V,) bool.

    Use it to build ``allowed_first_step``: e.g. the torso side of an armhole loop, with
    ``seed`` any vertex of the torso.
    """
    F = np.asarray(faces, dtype=np.int64)
    V = int(F.max()) + 1 if n_vertices is None else n_vertices
    edges, _, _ = _edge_faces(F, V)
    cut = np.zeros(V, dtype=bool)
    cut[np.asarray(loop, dtype=int)] = True
    if cut[seed]:
        raise ValueError(f"seed vertex {seed} lies on the loop")
    keep = ~(cut[edges[:, 0]] | cut[edges[:, 1]])
    e = edges[keep]
    g = csr_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(V, V))
    _, labels = connected_components(g, directed=False)
    return (labels == labels[seed]) & ~cut


@dataclass(frozen=True)
class GeodesicField:
    """Per-vertex geodesic distance (m) to a feature, on each layer of the garment.

    Attributes:
        inner: (V,) distance of each vertex's inner (body-facing) copy.
        outer: (V,) distance of each vertex's outer copy (the normal side).
        feature: the feature vertex ids.
        layer: the layer the feature was taken on.
    """

    inner: np.ndarray
    outer: np.ndarray
    feature: np.ndarray
    layer: str

    @classmethod
    def from_mesh(
        cls,
        vertices: np.ndarray,
        faces: np.ndarray,
        feature: Sequence[int],
        layer: str = "inner",
        allowed_first_step: np.ndarray | None = None,
    ) -> GeodesicField:
        """Build the two-layer graph and compute the field in one go."""
        return TwoLayerMesh(vertices, faces).field(feature, layer, allowed_first_step)


class TwoLayerMesh:
    """The two-layer graph of a garment's rest mesh; build once, query many features.

    Args:
        vertices: rest positions (V, 3).
        faces: triangles (F, 3), oriented with normals pointing out of the garment.
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        X = np.asarray(vertices, dtype=float)
        F = np.asarray(faces, dtype=np.int64)
        if X.ndim != 2 or X.shape[1] != 3:
            raise ValueError(f"vertices must have shape (V, 3), got {X.shape}")
        if F.ndim != 2 or F.shape[1] != 3 or (F.size and (F.min() < 0 or F.max() >= len(X))):
            raise ValueError("faces must have shape (F, 3) with indices into vertices")
        V = len(X)
        self.n_vertices = V
        edges, opposite, count = _edge_faces(F, V)
        self.boundary = np.zeros(V, dtype=bool)
        self.boundary[edges[count == 1].reshape(-1)] = True

        w = np.linalg.norm(X[edges[:, 0]] - X[edges[:, 1]], axis=1)
        # Flip edges across every manifold interior edge (a, b) with opposite c, d.
        inner_e = np.flatnonzero(count == 2)
        a, b = edges[inner_e, 0], edges[inner_e, 1]
        c, d = opposite[inner_e, 0], opposite[inner_e, 1]
        flip_w, ok = _unfolded_distance(X[a], X[b], X[c], X[d])
        ok &= c != d
        u = np.concatenate([edges[:, 0], c[ok]])
        v = np.concatenate([edges[:, 1], d[ok]])
        wt = np.maximum(np.concatenate([w, flip_w[ok]]), 1e-12)
        crossed = np.concatenate(
            [np.full((len(edges), 2), -1, dtype=np.int64), np.stack([a[ok], b[ok]], axis=1)]
        )
        # Node ids: inner copy i -> i, outer copy -> V + i, one node at boundary vertices.
        self.outer_node = np.where(self.boundary, np.arange(V), V + np.arange(V))
        # Directed edges of both layers, built once; queries only switch edges off.
        rim = self.boundary[u] & self.boundary[v]  # on both layers: keep one copy
        parts = []
        for lay, keep in ((0, np.ones(len(u), bool)), (1, ~rim)):
            for fu, fv in ((u, v), (v, u)):
                nu = fu if lay == 0 else self.outer_node[fu]
                nv = fv if lay == 0 else self.outer_node[fv]
                parts.append(
                    (
                        nu[keep],
                        nv[keep],
                        wt[keep],
                        fu[keep],
                        fv[keep],
                        np.full(keep.sum(), lay),
                        rim[keep],
                        crossed[keep, 0],
                        crossed[keep, 1],
                    )
                )
        cols = [np.concatenate(x) for x in zip(*parts, strict=True)]
        src, dst, wd = cols[0], cols[1], cols[2]
        n_nodes = 2 * V
        key = src * n_nodes + dst
        order = np.lexsort((wd, key))  # CSR order; duplicates keep their smallest weight
        key_s = key[order]
        first = np.ones(len(key_s), dtype=bool)
        first[1:] = key_s[1:] != key_s[:-1]
        sel = order[first]
        (
            self._src,
            self._dst,
            self._w,
            self._fu,
            self._fv,
            self._layer,
            self._rim,
            self._ca,
            self._cb,
        ) = (x[sel] for x in cols)
        self._indptr = np.searchsorted(self._src, np.arange(n_nodes + 1)).astype(np.int32)
        self._indices = self._dst.astype(np.int32)

    def node(self, vertex: np.ndarray, layer: str) -> np.ndarray:
        """Graph node ids of ``vertex`` on ``layer``."""
        return np.asarray(vertex) if layer == "inner" else self.outer_node[vertex]

    def field(
        self,
        feature: Sequence[int],
        layer: str = "inner",
        allowed_first_step: np.ndarray | None = None,
    ) -> GeodesicField:
        """Distances from ``feature`` (vertex ids) on ``layer`` to every vertex copy.

        Args:
            feature: the feature's vertex ids (a loop or a patch).
            layer: ``"inner"`` or ``"outer"``: the layer the distances start on.
            allowed_first_step: (V,) bool; when given, the first step out of the feature
                (on ``layer``) may only go to vertices where it is True, and no path on
                ``layer`` crosses the feature between the two sides. Steps from the feature
                onto the other layer (at boundary vertices) are never a first step.

        Returns:
            The :class:`GeodesicField`.
        """
        if layer not in LAYERS:
            raise ValueError(f"layer must be one of {LAYERS}, got {layer!r}")
        V = self.n_vertices
        feature = np.unique(np.asarray(feature, dtype=np.int64))
        if feature.size == 0 or feature.min() < 0 or feature.max() >= V:
            raise ValueError(f"feature must be a non-empty list of vertex ids in 0..{V - 1}")
        is_feat = np.zeros(V, dtype=bool)
        is_feat[feature] = True
        lay = LAYERS.index(layer)
        on_layer = (self._layer == lay) | self._rim

        # First steps: out of a feature node only along the intended layer (into the mask).
        sources = self.node(feature, layer)
        is_source = np.zeros(2 * V, dtype=bool)
        is_source[sources] = True
        first = is_source[self._src] & ~is_source[self._dst]
        allowed = on_layer
        off = np.zeros(len(self._src), dtype=bool)
        if allowed_first_step is not None:
            mask = np.asarray(allowed_first_step, dtype=bool)
            if mask.shape != (V,):
                raise ValueError(f"allowed_first_step must have shape ({V},), got {mask.shape}")
            allowed = allowed & mask[self._fv]
            # Cut the intended layer at the feature: no flip edge across a feature edge
            # may join the two sides.
            ca, cb = self._ca, self._cb
            across = (ca >= 0) & is_feat[np.maximum(ca, 0)] & is_feat[np.maximum(cb, 0)]
            off |= on_layer & across & (mask[self._fu] != mask[self._fv])
        off |= first & ~allowed
        data = np.where(off, np.inf, self._w)
        g = csr_matrix((data, self._indices, self._indptr), shape=(2 * V, 2 * V))
        dist = dijkstra(g, directed=True, indices=sources, min_only=True)
        return GeodesicField(dist[:V].copy(), dist[self.outer_node].copy(), feature, layer)


def _unfolded_distance(A, B, C, D) -> tuple[np.ndarray, np.ndarray]:
    """Distance C-D with triangles ABC and ABD unfolded into one plane, and whether the
    straight line crosses the segment AB (only then is it a path on the surface)."""
    ab = B - A
    L = np.linalg.norm(ab, axis=1)
    e = ab / np.maximum(L, 1e-12)[:, None]

    def planar(P):
        ap = P - A
        x = np.einsum("ij,ij->i", ap, e)
        y = np.linalg.norm(ap - x[:, None] * e, axis=1)
        return x, y

    xc, yc = planar(C)
    xd, yd = planar(D)
    dist = np.hypot(xc - xd, yc + yd)
    denom = yc + yd
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = xc + (xd - xc) * yc / denom
    ok = (denom > 1e-12) & (x_cross > 0.0) & (x_cross < L)
    return dist, ok
