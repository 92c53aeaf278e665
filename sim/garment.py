"""Garments as data: a welded triangle mesh, named features, regions and a material.

A garment is validated before it ever reaches PyBullet, whose deformable world loops
forever on an unwelded or disconnected mesh. Garments save to OBJ plus a JSON sidecar
(``name.obj`` + ``name.features.json``) so that a user can bring a mesh of their own.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

FEATURE_KINDS = ("loop", "patch")


class MeshError(ValueError):
    """A garment mesh that the cloth engine cannot take, with the reason."""


class FeatureError(ValueError):
    """A feature sidecar that does not fit its mesh."""


@dataclass(frozen=True)
class Feature:
    """A set of garment vertices with a role.

    Attributes:
        name: e.g. ``left_armhole``, ``collar``, ``grip_left``.
        kind: ``"loop"`` (an opening, vertices in order around it) or ``"patch"`` (a grip).
        vertices: vertex ids.
        closed: for a loop, whether it closes on itself (an armhole) or is an open
            polyline (the collar of an open-front robe).
    """

    name: str
    kind: str
    vertices: np.ndarray
    closed: bool = True

    def __post_init__(self) -> None:
        if self.kind not in FEATURE_KINDS:
            raise FeatureError(f"feature {self.name!r}: kind must be one of {FEATURE_KINDS}")
        if len(self.vertices) == 0:
            raise FeatureError(f"feature {self.name!r} has no vertices")


@dataclass(frozen=True)
class Garment:
    """A garment mesh with features.

    Attributes:
        name: garment name (``robe``).
        vertices: (V, 3) rest positions (m), in the garment's own frame.
        faces: (F, 3) vertex ids, consistently oriented, normals pointing out of the garment.
        features: named features.
        regions: named vertex masks (``torso``, ``left_sleeve``) used to restrict geodesic
            propagation to one side of a feature.
        material: material name (see :mod:`sim.materials`).
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    features: dict[str, Feature] = field(default_factory=dict)
    regions: dict[str, np.ndarray] = field(default_factory=dict)
    material: str = "cotton"

    @property
    def n_triangles(self) -> int:
        return len(self.faces)

    def feature(self, name: str) -> Feature:
        try:
            return self.features[name]
        except KeyError:
            raise KeyError(
                f"garment {self.name!r} has no feature {name!r}; "
                f"expected one of: {', '.join(sorted(self.features))}"
            ) from None

    def region(self, name: str) -> np.ndarray:
        try:
            return self.regions[name]
        except KeyError:
            raise KeyError(
                f"garment {self.name!r} has no region {name!r}; "
                f"expected one of: {', '.join(sorted(self.regions))}"
            ) from None

    def area(self) -> float:
        a, b, c = (self.vertices[self.faces[:, k]] for k in range(3))
        return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())

    def edges(self) -> np.ndarray:
        """Unique undirected edges (E, 2)."""
        return unique_edges(self.faces)

    def transformed(self, rotation: np.ndarray, translation) -> Garment:
        """A copy placed by ``rotation`` (3x3) and ``translation`` (3,)."""
        v = self.vertices @ np.asarray(rotation).T + np.asarray(translation)
        return Garment(self.name, v, self.faces, self.features, self.regions, self.material)


def unique_edges(faces: np.ndarray) -> np.ndarray:
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def boundary_edges(faces: np.ndarray) -> np.ndarray:
    """Edges used by exactly one triangle."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    uniq, counts = np.unique(e, axis=0, return_counts=True)
    return uniq[counts == 1]


def validate_mesh(
    vertices: np.ndarray, faces: np.ndarray, source: str = "mesh", weld_tol: float = 1e-7
) -> None:
    """Reject meshes that the cloth engine cannot take.

    Checks: finite coordinates; face ids in range; no degenerate triangles (repeated ids or
    zero area); welded (no two vertices closer than ``weld_tol``, every vertex used);
    edge-connected (one piece through shared edges); manifold edges (at most two
    triangles per edge); consistent orientation (each interior edge traversed once in each
    direction).

    Raises:
        MeshError: naming ``source`` and the first problem found.
    """
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 3:
        raise MeshError(f"{source}: vertices must be an (N>=3, 3) array, got shape {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise MeshError(f"{source}: faces must be an (F>=1, 3) array of triangles, got {f.shape}")
    if not np.issubdtype(f.dtype, np.integer):
        raise MeshError(f"{source}: face indices must be integers")
    if not np.all(np.isfinite(v)):
        bad = int(np.argwhere(~np.isfinite(v))[0, 0])
        raise MeshError(f"{source}: vertex {bad} has a non-finite coordinate")
    if f.min() < 0 or f.max() >= len(v):
        raise MeshError(f"{source}: face indices must lie in 0..{len(v) - 1}")
    repeated = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 0] == f[:, 2])
    if repeated.any():
        raise MeshError(f"{source}: triangle {int(np.argmax(repeated))} repeats a vertex")
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    scale = max(float(np.ptp(v, axis=0).max()), 1e-12)
    tiny = area2 < 1e-10 * scale**2
    if tiny.any():
        raise MeshError(f"{source}: triangle {int(np.argmax(tiny))} is degenerate (zero area)")
    used = np.zeros(len(v), dtype=bool)
    used[f.ravel()] = True
    if not used.all():
        raise MeshError(
            f"{source}: vertex {int(np.argmin(used))} is used by no triangle "
            "(unwelded or stray vertex)"
        )
    _check_welded(v, source, weld_tol * scale)
    _check_edges(f, len(v), source)


def _check_welded(v: np.ndarray, source: str, tol: float) -> None:
    from scipy.spatial import cKDTree

    pairs = cKDTree(v).query_pairs(r=tol, output_type="ndarray")
    if len(pairs):
        i, j = pairs[0]
        raise MeshError(
            f"{source}: vertices {i} and {j} coincide: the mesh is not welded "
            "(merge duplicate vertices before loading)"
        )


def _check_edges(f: np.ndarray, n_vertices: int, source: str) -> None:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    undirected = np.sort(directed, axis=1)
    uniq, inverse, counts = np.unique(undirected, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    if (counts > 2).any():
        e = uniq[int(np.argmax(counts > 2))]
        raise MeshError(f"{source}: edge {e[0]}-{e[1]} is shared by more than two triangles")
    forward = directed[:, 0] < directed[:, 1]
    # For an interior edge used twice, consistent orientation means one use each way.
    fwd_count = np.bincount(inverse, weights=forward, minlength=len(uniq))
    inconsistent = (counts == 2) & (fwd_count != 1)
    if inconsistent.any():
        e = uniq[int(np.argmax(inconsistent))]
        raise MeshError(
            f"{source}: triangles on edge {e[0]}-{e[1]} disagree in orientation "
            "(flip them so that all normals point the same way)"
        )
    # Edge connectivity: triangles linked through shared edges form one piece.
    n_f = len(f)
    tri = np.arange(3 * n_f) % n_f
    graph = coo_matrix((np.ones(3 * n_f), (tri, inverse)), shape=(n_f, len(uniq))).tocsr()
    adjacency = graph @ graph.T
    n_comp, _ = connected_components(adjacency, directed=False)
    if n_comp > 1:
        raise MeshError(
            f"{source}: the mesh has {n_comp} pieces not joined through shared edges "
            "(the cloth engine needs one edge-connected piece)"
        )
    del n_vertices


# -- OBJ + JSON sidecar ---------------------------------------------------------------------
def sidecar_path(obj_path: Path) -> Path:
    return obj_path.with_suffix(".features.json")


def _atomic_write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def obj_text(vertices: np.ndarray, faces: np.ndarray) -> str:
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    return "\n".join(lines) + "\n"


def save_garment(garment: Garment, obj_path: str | Path) -> tuple[Path, Path]:
    """Write ``garment`` as OBJ plus its features sidecar; returns both paths."""
    obj_path = Path(obj_path)
    side = sidecar_path(obj_path)
    _atomic_write(obj_path, obj_text(garment.vertices, garment.faces))
    meta = {
        "format": "assistdress.garment/1",
        "name": garment.name,
        "material": garment.material,
        "n_vertices": int(len(garment.vertices)),
        "features": {
            n: {"kind": f.kind, "closed": f.closed, "vertices": f.vertices.tolist()}
            for n, f in garment.features.items()
        },
        "regions": {n: np.flatnonzero(m).tolist() for n, m in garment.regions.items()},
    }
    _atomic_write(side, json.dumps(meta, indent=1))
    return obj_path, side


def read_obj(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of an OBJ file (polygons are fanned into triangles)."""
    verts, faces = [], []
    try:
        text = path.read_text()
    except OSError as exc:
        raise MeshError(f"{path}: cannot read: {exc.strerror}") from None
    for lineno, line in enumerate(text.splitlines(), 1):
        parts = line.split()
        if not parts:
            continue
        try:
            if parts[0] == "v":
                if len(parts) < 4:
                    raise MeshError(f"{path}:{lineno}: a vertex needs 3 coordinates")
                verts.append([float(x) for x in parts[1:4]])
            elif parts[0] == "f":
                ids = [int(p.split("/")[0]) for p in parts[1:]]
                ids = [i - 1 if i > 0 else len(verts) + i for i in ids]
                faces += [[ids[0], ids[k], ids[k + 1]] for k in range(1, len(ids) - 1)]
        except (ValueError, IndexError):
            raise MeshError(f"{path}:{lineno}: cannot parse {line.strip()!r}") from None
    return np.array(verts, dtype=float).reshape(-1, 3), np.array(faces, dtype=int).reshape(-1, 3)


def load_garment(obj_path: str | Path, material: str | None = None) -> Garment:
    """Read an OBJ and its features sidecar, and validate both.

    Raises:
        MeshError: the mesh is unusable (see :func:`validate_mesh`).
        FeatureError: the sidecar is missing, malformed, or names vertices the mesh lacks.
    """
    obj_path = Path(obj_path)
    v, f = read_obj(obj_path)
    validate_mesh(v, f, source=str(obj_path))
    side = sidecar_path(obj_path)
    try:
        meta = json.loads(side.read_text())
    except FileNotFoundError:
        raise FeatureError(f"{side}: features sidecar not found next to {obj_path.name}") from None
    except json.JSONDecodeError as exc:
        raise FeatureError(f"{side}: not valid JSON: {exc}") from None
    features = {}
    for name, spec in meta.get("features", {}).items():
        ids = np.asarray(spec.get("vertices", []), dtype=int)
        if len(ids) and (ids.min() < 0 or ids.max() >= len(v)):
            raise FeatureError(
                f"{side}: feature {name!r} names vertex {int(ids.max())}, "
                f"but {obj_path.name} has only {len(v)} vertices (ids 0..{len(v) - 1})"
            )
        try:
            features[name] = Feature(name, spec.get("kind", "loop"), ids, spec.get("closed", True))
        except FeatureError as exc:
            raise FeatureError(f"{side}: {exc}") from None
    regions = {}
    for name, ids in meta.get("regions", {}).items():
        ids = np.asarray(ids, dtype=int)
        if len(ids) and (ids.min() < 0 or ids.max() >= len(v)):
            raise FeatureError(f"{side}: region {name!r} names vertices outside 0..{len(v) - 1}")
        mask = np.zeros(len(v), dtype=bool)
        mask[ids] = True
        regions[name] = mask
    return Garment(
        meta.get("name", obj_path.stem),
        v,
        f,
        features,
        regions,
        material or meta.get("material", "cotton"),
    )
