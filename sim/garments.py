"""Procedural garments: robe, jacket, vest (a torso with optional sleeves) and shorts.

Every generator takes a :class:`GarmentSizing` (plain numbers, metres, in the frame of a
person standing at the origin facing +x with z up) and a target triangle count, and
returns a welded, edge-connected, consistently oriented :class:`~sim.garment.Garment`
whose normals point away from the body. The torso is a parametric surface
``(theta, z) -> ellipse(a(z), b(z))`` with ``theta`` measured from the front (+x) toward
the left (+y); sleeves are tubes whose first ring *is* the armhole's vertex loop, so the
mesh is welded by construction.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from sim.garment import Feature, Garment, validate_mesh


@dataclass(frozen=True)
class GarmentSizing:
    """Body measurements a garment is cut to (m), standing frame (floor at z = 0)."""

    shoulder_z: float = 1.42
    neck_z: float = 1.47
    waist_z: float = 1.05
    hip_z: float = 0.93
    crotch_z: float = 0.82
    knee_z: float = 0.50
    chest_half_depth: float = 0.115
    chest_half_width: float = 0.19
    hip_half_width: float = 0.16
    neck_radius: float = 0.05
    arm_length: float = 0.58
    upper_arm_radius: float = 0.045
    forearm_radius: float = 0.036
    thigh_radius: float = 0.07
    leg_y: float = 0.09

    @classmethod
    def for_human(cls, human) -> GarmentSizing:
        """Sizing for a ``humans.Human`` standing at the origin."""
        s = human.shape
        tree = human.tree
        T = tree.fk(human.pose({"pelvis_tz": human.standing_root_height()}))

        def z_of(name: str) -> float:
            return float(T[tree.index(name), 2, 3])

        def y_of(name: str) -> float:
            return float(T[tree.index(name), 1, 3])

        return cls(
            shoulder_z=z_of("l_shoulder_flexion") + 0.02 * s.height_m,
            neck_z=z_of("neck_flexion") + 0.02 * s.height_m,
            waist_z=z_of("spine_flexion") + 0.03 * s.height_m,
            hip_z=z_of("pelvis_rx"),
            crotch_z=z_of("pelvis_rx") - 0.06 * s.height_m,
            knee_z=z_of("l_knee"),
            chest_half_depth=s.radius("torso"),
            chest_half_width=y_of("l_shoulder_flexion"),
            hip_half_width=y_of("l_hip_flexion") + s.radius("thigh"),
            neck_radius=s.radius("neck"),
            arm_length=s.length("upper_arm") + s.length("forearm"),
            upper_arm_radius=s.radius("upperarm"),
            forearm_radius=s.radius("forearm"),
            thigh_radius=s.radius("thigh"),
            leg_y=y_of("l_hip_flexion"),
        )


@dataclass(frozen=True)
class TorsoStyle:
    """How a torso garment is cut."""

    name: str
    hem_z_offset: float  # hem height relative to the hip (negative: below)
    ease: float  # extra room around the chest (m)
    front_gap: float  # half-angle of the open front (rad); 0 closes the front
    sleeves: bool
    sleeve_fraction: float = 1.0  # sleeve length as a fraction of the arm
    sleeve_droop: float = 0.7  # sleeve axis below horizontal (rad)
    sleeve_sweep: float = 0.0  # sleeve axis swept backward from lateral (rad)
    armhole_depth: float = 0.20
    armhole_width: float = 0.14  # at least this wide at every resolution (m, around the torso)
    cuff_ease: float = 0.03
    material: str = "cotton"


ROBE = TorsoStyle(
    "robe",
    hem_z_offset=-0.35,
    ease=0.07,
    front_gap=1.05,
    sleeves=True,
    armhole_depth=0.22,
    armhole_width=0.17,
    cuff_ease=0.04,
    sleeve_droop=0.9,
    sleeve_sweep=0.4,
    material="terry",
)
# The jacket is cut open at the front (an unzipped jacket's fronts fall at the sides of
# the chest): with its fronts 0.22 rad apart, a jacket placed behind the person to be
# put on started with its fronts 9 cm inside the chest (the run stopped at its first step).
JACKET = TorsoStyle(
    "jacket",
    hem_z_offset=-0.05,
    ease=0.05,
    front_gap=0.9,
    sleeves=True,
    armhole_depth=0.20,
    cuff_ease=0.03,
    material="denim",
)
# The vest is cut open like the robe (its fronts at the sides of the chest): hung 12 cm
# behind the person to be put on, a 2k vest with its fronts 0.25 rad apart starts with 216
# vertices up to 7 cm inside the body's spheres; cut open at 1.05 rad, 24 up to 1.5 cm.
VEST = TorsoStyle(
    "vest",
    hem_z_offset=0.02,
    ease=0.05,
    front_gap=1.05,
    sleeves=False,
    armhole_depth=0.22,
    material="cotton",
)


def _grid_index(n_theta: int):
    return lambda i, j: j * (n_theta + 1) + i


# ``fixed_armholes``: each armhole's top edge this far below the shoulder line, and its
# front edge this far round from the open front (rad). Both are where the 1324-triangle
# robe's grid happens to put them (top 1.385 m, front edge at 78 deg for a 1.75 m person),
# the resolution the UR5e valet was tuned at.
FIXED_ARMHOLE_DROP_M = 0.06
FIXED_ARMHOLE_FRONT_RAD = 0.32


def _pieces(edges: list[float], lengths: list[float], h: float, least: list[int]) -> np.ndarray:
    """Grid coordinates that run through every value of ``edges``: each interval split into
    as many equal steps as its ``lengths`` (m) holds steps of ``h``, at least ``least``."""
    out = [np.array([edges[0]])]
    for lo, hi, length, n_min in zip(edges[:-1], edges[1:], lengths, least, strict=True):
        n = max(n_min, int(round(length / h)))
        out.append(np.linspace(lo, hi, n + 1)[1:])
    return np.concatenate(out)


def _fixed_armhole_grid(
    st: TorsoStyle, a: float, b: float, shoulder_z: float, h: float, z0: float, z1: float
):
    """Rows and columns that put both armholes' edges on grid lines: the same rectangle at
    every resolution (``a``, ``b``: the torso's half depth and width at the chest). Returns
    (z, theta, holes)."""
    z_top = shoulder_z - FIXED_ARMHOLE_DROP_M
    z_bottom = z_top - st.armhole_depth
    if not z0 < z_bottom:
        raise ValueError(f"{st.name}: the armhole reaches below the hem")
    z = _pieces(
        [z0, z_bottom, z_top, z1], [z_bottom - z0, st.armhole_depth, z1 - z_top], h, [1, 2, 1]
    )
    g = st.front_gap
    half = st.armhole_width / (2 * a)
    t_front = max(np.pi / 2 - half, g + FIXED_ARMHOLE_FRONT_RAD)
    t_back = t_front + 2 * half
    if not t_back < np.pi - 0.05:
        raise ValueError(f"{st.name}: the armhole reaches the back's middle")

    def arc(lo: float, hi: float) -> float:
        t = np.linspace(lo, hi, 64)
        p = np.stack([a * np.cos(t), b * np.sin(t)], axis=1)
        return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())

    # The left half (y > 0), then its mirror image: an even column count, mirrored columns.
    left = _pieces(
        [g, t_front, t_back, np.pi],
        [arc(g, t_front), arc(t_front, t_back), arc(t_back, np.pi)],
        h,
        [1, 2, 1],
    )
    theta = np.concatenate([left, 2 * np.pi - left[::-1][1:]])
    n_theta = len(theta) - 1
    i_lo = int(np.searchsorted(left, t_front - 1e-9))
    i_hi = int(np.searchsorted(left, t_back - 1e-9))
    j_lo = int(np.searchsorted(z, z_bottom - 1e-9))
    j_hi = int(np.searchsorted(z, z_top - 1e-9))
    holes = [(i_lo, i_hi, j_lo, j_hi), (n_theta - i_hi, n_theta - i_lo, j_lo, j_hi)]
    return z, theta, holes


def _torso(
    sz: GarmentSizing,
    st: TorsoStyle,
    h: float,
    symmetric: bool = False,
    fixed_armholes: bool = False,
):
    """Torso grid vertices, faces, and index ranges of the two armholes (``symmetric``,
    ``fixed_armholes``: see :func:`torso_garment`)."""
    z0 = sz.hip_z + st.hem_z_offset
    z1 = sz.neck_z
    a_body = sz.chest_half_depth + st.ease
    b_body = sz.chest_half_width + st.ease
    a_neck = sz.neck_radius + 0.035
    b_neck = sz.neck_radius + 0.05

    def axes(z):
        t = np.clip((z - sz.shoulder_z + 0.03) / (z1 - sz.shoulder_z + 0.03), 0.0, 1.0)
        t = t**0.7
        return a_body + (a_neck - a_body) * t, b_body + (b_neck - b_body) * t

    g = st.front_gap
    has_armholes = st.sleeves or st.name == "vest"
    fixed = fixed_armholes and has_armholes
    if fixed:
        z, theta, holes = _fixed_armhole_grid(st, a_body, b_body, sz.shoulder_z, h, z0, z1)
        n_theta, n_z = len(theta) - 1, len(z) - 1
    else:
        mean_perimeter = np.pi * (a_body + b_body) * (1 - g / np.pi)
        n_theta = max(8, int(round(mean_perimeter / h)))
        if symmetric:  # an even column count: the alternating diagonals are then mirrored
            n_theta = max(8, 2 * int(round(mean_perimeter / h / 2)))
        n_z = max(4, int(round((z1 - z0) / h)))
        theta = np.linspace(g, 2 * np.pi - g, n_theta + 1)
        z = np.linspace(z0, z1, n_z + 1)
        holes = []
    idx = _grid_index(n_theta)
    verts = np.zeros(((n_theta + 1) * (n_z + 1), 3))
    for j, zj in enumerate(z):
        a, b = axes(zj)
        verts[idx(np.arange(n_theta + 1), j)] = np.stack(
            [a * np.cos(theta), b * np.sin(theta), np.full(n_theta + 1, zj)], axis=1
        )
    if has_armholes and not fixed:
        # The top stays below where the torso narrows toward the neck (shoulder - 3 cm):
        # a top row inside the taper pinched the opening out of its plane. The bottom is
        # rounded down, so that the opening is at least armhole_depth - 2 cm deep.
        j_hi = max(2, int(np.searchsorted(z, sz.shoulder_z - 0.03 + 1e-6) - 1))
        j_lo = int(np.searchsorted(z, z[j_hi] - (st.armhole_depth - 0.02) + 1e-6) - 1)
        j_lo = int(np.clip(j_lo, 0, j_hi - 2))
        # Round the armhole's sides outward to grid columns: rounding to the nearest
        # column made its width swing with the resolution (24 cm at 300 triangles, 9 cm
        # at 2k, where the hand no longer found the collapsed opening).
        step = theta[1] - theta[0]
        for center in (np.pi / 2, 3 * np.pi / 2):
            half = st.armhole_width / (2 * a_body)  # at the sides the arc runs along x
            i_lo = int(np.floor((center - half - g) / step + 1e-6))
            i_hi = int(np.ceil((center + half - g) / step - 1e-6))
            if center - half <= g + 0.05:
                raise ValueError(
                    f"{st.name}: the armhole reaches the open front (front_gap {st.front_gap} rad "
                    "is too wide for the armhole); narrow the gap or the armhole"
                )
            # Keep at least one column of cloth between the armhole and the front edge;
            # an armhole pushed off the edge keeps its width toward the back.
            front, back = max(0, 1 - i_lo), max(0, i_hi - (n_theta - 1))
            i_lo, i_hi = i_lo - back, i_hi + front
            i_lo = int(np.clip(i_lo, 1, n_theta - 3))
            i_hi = int(np.clip(max(i_hi, i_lo + 2), i_lo + 1, n_theta - 1))
            holes.append((i_lo, i_hi, j_lo, j_hi))
    faces = []
    for j in range(n_z):
        for i in range(n_theta):
            if any(il <= i < ih and jl <= j < jh for il, ih, jl, jh in holes):
                continue
            a, b, c, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
            if (i + j) % 2:  # with n_theta even, column n_theta-1-i is column i's mirror
                faces += [(a, b, c), (a, c, d)]
            else:
                faces += [(a, b, d), (b, c, d)]
    return verts, np.array(faces), holes, idx, n_theta, n_z, theta


def _hole_loop(hole, idx) -> np.ndarray:
    """Vertex ids around a rectangular grid hole, in order."""
    il, ih, jl, jh = hole
    loop = [idx(i, jl) for i in range(il, ih)]
    loop += [idx(ih, j) for j in range(jl, jh)]
    loop += [idx(i, jh) for i in range(ih, il, -1)]
    loop += [idx(il, j) for j in range(jh, jl, -1)]
    return np.array(loop)


def _sleeve(
    verts,
    loop,
    side: float,
    sz: GarmentSizing,
    st: TorsoStyle,
    h: float,
    mirror: bool = False,
    even: bool = False,
):
    """Rings of a sleeve leaving the armhole ``loop``; returns new vertices and faces
    (``mirror``: quads split along the other diagonal, for the mirror image of a sleeve
    whose loop runs the other way round; ``even``: see :func:`torso_garment`)."""
    ring0 = verts[loop]
    c0 = ring0.mean(axis=0)
    cd, sd = np.cos(st.sleeve_droop), np.sin(st.sleeve_droop)
    s = np.array([-np.sin(st.sleeve_sweep) * cd, side * np.cos(st.sleeve_sweep) * cd, -sd])
    e1 = np.cross(s, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(s, e1)
    rel = ring0 - c0
    phi = np.arctan2(rel @ e2, rel @ e1)
    if even:
        # Round each ring at the loop's own arc length, winding the way its angles run.
        seg = np.linalg.norm(np.roll(ring0, -1, axis=0) - ring0, axis=1)
        arc = np.concatenate([[0.0], np.cumsum(seg)[:-1]]) / seg.sum()
        turn = np.sign(np.sum(np.angle(np.exp(1j * np.diff(np.append(phi, phi[0]))))))
        phi = phi[0] + turn * 2.0 * np.pi * arc
    length = st.sleeve_fraction * sz.arm_length
    r_start = np.mean(np.linalg.norm(rel - np.outer(rel @ s, s), axis=1))
    r_cuff = sz.forearm_radius + st.cuff_ease + 0.02
    n_rings = max(3, int(round(length / h)))
    n = len(loop)
    new = []
    for k in range(1, n_rings + 1):
        t = k / n_rings
        r = r_start + (r_cuff - r_start) * t
        circle = c0 + s * length * t + r * (np.outer(np.cos(phi), e1) + np.outer(np.sin(phi), e2))
        w = min(1.0, t / 0.25)
        new.append((1 - w) * (ring0 + s * length * t) + w * circle)
    new = np.concatenate(new)
    base = len(verts)
    ring_ids = [loop] + [base + k * n + np.arange(n) for k in range(n_rings)]
    faces = stitch_rings(ring_ids, other_diagonal=mirror)
    return new, np.array(faces), ring_ids[-1], np.concatenate(ring_ids[1:])


def stitch_rings(
    rings: list[np.ndarray], other_diagonal: bool = False
) -> list[tuple[int, int, int]]:
    """Two triangles per quad between consecutive vertex rings of equal length (a tube),
    split along A[i]-B[i+1] (``other_diagonal``: A[i+1]-B[i]; the diagonals wind round the
    tube one way or the other)."""
    faces = []
    for A, B in zip(rings[:-1], rings[1:], strict=True):
        n = len(A)
        for i in range(n):
            i2 = (i + 1) % n
            if other_diagonal:
                faces += [(A[i], A[i2], B[i]), (A[i2], B[i2], B[i])]
            else:
                faces += [(A[i], A[i2], B[i2]), (A[i], B[i2], B[i])]
    return faces


def orient_faces(faces: np.ndarray) -> np.ndarray:
    """Flip triangles so that neighbours agree in orientation (breadth-first over edges)."""
    faces = faces.copy()
    edge_faces: dict[tuple[int, int], list[int]] = {}
    for fi, f in enumerate(faces):
        for k in range(3):
            e = tuple(sorted((int(f[k]), int(f[(k + 1) % 3]))))
            edge_faces.setdefault(e, []).append(fi)
    seen = np.zeros(len(faces), dtype=bool)
    for start in range(len(faces)):
        if seen[start]:
            continue
        seen[start] = True
        queue = deque([start])
        while queue:
            fi = queue.popleft()
            f = faces[fi]
            for k in range(3):
                a, b = int(f[k]), int(f[(k + 1) % 3])
                for nb in edge_faces[tuple(sorted((a, b)))]:
                    if nb == fi or seen[nb]:
                        continue
                    g = list(faces[nb])
                    # Consistent neighbours traverse the shared edge as b -> a.
                    same_way = any(g[m] == a and g[(m + 1) % 3] == b for m in range(3))
                    if same_way:
                        faces[nb] = faces[nb][::-1]
                    seen[nb] = True
                    queue.append(nb)
    return faces


def _compact(g: Garment) -> Garment:
    """Drop vertices no triangle uses (the inside of armholes) and renumber the rest."""
    used = np.zeros(len(g.vertices), dtype=bool)
    used[g.faces.ravel()] = True
    new_id = np.cumsum(used) - 1
    features = {
        n: replace(f, vertices=new_id[f.vertices[used[f.vertices]]]) for n, f in g.features.items()
    }
    regions = {n: m[used] for n, m in g.regions.items()}
    return replace(
        g, vertices=g.vertices[used], faces=new_id[g.faces], features=features, regions=regions
    )


def _outward(verts: np.ndarray, faces: np.ndarray, probe_face: int, outward: np.ndarray):
    a, b, c = verts[faces[probe_face]]
    n = np.cross(b - a, c - a)
    return faces if np.dot(n, outward) > 0 else faces[:, ::-1]


def _spacing(area: float, target_triangles: int) -> float:
    if not 50 <= target_triangles <= 200_000:
        raise ValueError(f"target_triangles must be within 50..200000, got {target_triangles}")
    return float(np.sqrt(2.0 * area / target_triangles))


def torso_garment(
    style: TorsoStyle,
    sizing: GarmentSizing | None = None,
    target_triangles: int = 2000,
    symmetric: bool = False,
    even_sleeves: bool = False,
    fixed_armholes: bool = False,
) -> Garment:
    """A robe, jacket or vest: an open-front torso with optional sleeves.

    ``symmetric``: triangulate the left half as the mirror image of the right (an even
    number of columns round the torso, so that its alternating diagonals are mirrored, and
    the left sleeve's diagonals winding round it the other way), so that the mass-spring
    cloth has no handedness. Off by default (all shipped scenarios but the UR5e valet were
    tuned on the default mesh), whose vertices are mirror-symmetric but whose diagonals are
    not (448 of a 1088-triangle robe's faces have a mirror image), so its sleeves shear and
    twist alike, not as mirrors.

    ``even_sleeves``: space each sleeve ring's vertices round the sleeve by the armhole
    loop's arc length. By default they sit at the angles the loop's vertices have seen
    along the sleeve's axis, which bunch where the rectangular loop is seen edge-on: the
    default 2124-triangle robe has 24 edges under a fifth of the median edge (the
    shortest 7% of it), its 8480-triangle version 96 (3%), a 324-triangle jacket 0.7 mm
    ones (0.7%), which also make its largest edge strain read 30x. Off by default: every
    shipped scenario was tuned on the default mesh.

    ``fixed_armholes``: lay the torso's rows and columns so that both armholes' edges fall
    on grid lines (each stretch between them evenly divided), so that the armhole is the
    same rectangle at every resolution: its top :data:`FIXED_ARMHOLE_DROP_M` below the
    shoulder line, ``armhole_depth`` deep, ``armhole_width`` wide, its front edge
    :data:`FIXED_ARMHOLE_FRONT_RAD` from the open front. By default a uniform grid rounds the
    edges to its lines, which moves the armhole with the resolution: for a 1.75 m person
    the robe's armhole top lies at 1.39 m at 320 triangles, 1.34 m at 636, 1.385 m at 1324,
    1.41 m at 2080, and its centroid 7 cm further back at 320 than at 8572, so that a
    queue whose grips and reaches were tuned at one resolution meets its armholes elsewhere
    at another. Its columns always mirror (an even count).
    """
    sz = sizing or GarmentSizing()
    # Area estimate at unit spacing, then choose the spacing that meets the target.
    height = sz.neck_z - (sz.hip_z + style.hem_z_offset)
    perim = np.pi * (sz.chest_half_depth + sz.chest_half_width + 2 * style.ease)
    area = perim * height * (1 - style.front_gap / np.pi)
    if style.sleeves:
        r_armhole = (style.armhole_width + style.armhole_depth) / np.pi  # rectangle's perimeter
        r = 0.5 * (r_armhole + sz.forearm_radius + style.cuff_ease + 0.02)
        area += 2 * 2 * np.pi * r * style.sleeve_fraction * sz.arm_length
    h = _spacing(area, target_triangles)
    g = _torso_garment(style, sz, h, symmetric, even_sleeves, fixed_armholes)
    if abs(g.n_triangles - target_triangles) > 0.1 * target_triangles:
        # The estimate missed (openings, rounding): one correction of the spacing.
        h *= float(np.sqrt(g.n_triangles / target_triangles))
        g = _torso_garment(style, sz, h, symmetric, even_sleeves, fixed_armholes)
    return g


def _torso_garment(
    style: TorsoStyle,
    sz: GarmentSizing,
    h: float,
    symmetric: bool = False,
    even_sleeves: bool = False,
    fixed_armholes: bool = False,
) -> Garment:
    """A torso garment at grid spacing ``h`` (m)."""
    verts, faces, holes, idx, n_theta, n_z, theta = _torso(sz, style, h, symmetric, fixed_armholes)
    n_torso = len(verts)
    features: dict[str, Feature] = {}
    regions: dict[str, np.ndarray] = {}
    all_faces = [faces]
    for hole, side, label in zip(holes, (1.0, -1.0), ("left", "right"), strict=False):
        loop = _hole_loop(hole, idx)
        features[f"{label}_armhole"] = Feature(f"{label}_armhole", "loop", loop)
        il, ih, jl, jh = hole
        # The cloth just above the armhole: where a helper holds a garment open.
        above = [idx(i, j) for j in (jh, min(jh + 1, n_z)) for i in range(il, ih + 1)]
        features[f"{label}_shoulder"] = Feature(f"{label}_shoulder", "patch", np.array(above))
        if style.sleeves:
            mirror = symmetric and side > 0  # the left sleeve as the right's mirror image
            new, sf, cuff, sleeve_ids = _sleeve(
                verts, loop, side, sz, style, h, mirror, even_sleeves
            )
            verts = np.concatenate([verts, new])
            all_faces.append(sf)
            features[f"{label}_cuff"] = Feature(f"{label}_cuff", "loop", cuff)
            regions[f"{label}_sleeve"] = sleeve_ids
            # The top of the armhole seam and the sleeve's first ring under it: where a
            # helper holds a sleeve open and pulls it up the arm (as a hand holds a lone
            # sleeve's opening).
            z = verts[loop, 2]
            top = z >= z.max() - 0.25 * (z.max() - z.min())
            features[f"{label}_armhole_top"] = Feature(
                f"{label}_armhole_top",
                "patch",
                np.concatenate([loop[top], sleeve_ids[: len(loop)][top]]),
            )
    faces = orient_faces(np.concatenate(all_faces))
    faces = _outward(verts, faces, 0, verts[faces[0]].mean(axis=0) * np.array([1, 1, 0]))
    V = len(verts)
    masks = {}
    torso_mask = np.zeros(V, dtype=bool)
    torso_mask[:n_torso] = True
    masks["torso"] = torso_mask
    for name, ids in regions.items():
        m = np.zeros(V, dtype=bool)
        m[ids] = True
        masks[name] = m
    top = np.array([idx(i, n_z) for i in range(n_theta + 1)])
    features["collar"] = Feature("collar", "loop", top, closed=False)
    features["hem"] = Feature(
        "hem", "loop", np.array([idx(i, 0) for i in range(n_theta + 1)]), closed=False
    )
    below = np.array([idx(i, n_z - 1) for i in range(n_theta + 1)])

    def patch(lo: float, hi: float) -> np.ndarray:
        sel = (theta >= lo) & (theta <= hi)
        return np.concatenate([top[sel], below[sel]])

    # Grips: shoulders from behind (an assistant), the back of the collar (self-dressing).
    features["grip_left"] = Feature("grip_left", "patch", patch(np.pi / 2 + 0.35, np.pi / 2 + 0.85))
    features["grip_right"] = Feature(
        "grip_right", "patch", patch(1.5 * np.pi - 0.85, 1.5 * np.pi - 0.35)
    )
    features["grip_collar"] = Feature("grip_collar", "patch", patch(np.pi - 0.3, np.pi + 0.3))
    features["front_left"] = Feature(
        "front_left", "patch", np.array([idx(0, j) for j in range(n_z - 3, n_z + 1)])
    )
    features["front_right"] = Feature(
        "front_right", "patch", np.array([idx(n_theta, j) for j in range(n_z - 3, n_z + 1)])
    )
    g = _compact(Garment(style.name, verts, faces, features, masks, style.material))
    validate_mesh(g.vertices, g.faces, source=f"generated {style.name}")
    return g


def shorts(sizing: GarmentSizing | None = None, target_triangles: int = 2000) -> Garment:
    """Shorts: a closed waist tube that splits into two leg tubes at the crotch.

    The waist tube's bottom ring is divided into a front and a back half; each leg's top
    ring is made of one half of the front, one half of the back and the shared crotch
    seam, so every vertex is shared and the mesh is welded.
    """
    sz = sizing or GarmentSizing()
    ease = 0.04
    a, b = sz.chest_half_depth + ease, sz.hip_half_width + ease
    z_waist, z_crotch = sz.waist_z, sz.crotch_z
    leg_len = 0.6 * (sz.crotch_z - sz.knee_z)
    r_leg = sz.thigh_radius + ease + 0.02
    area = np.pi * (a + b) * (z_waist - z_crotch) + 2 * 2 * np.pi * r_leg * leg_len
    h = _spacing(area, target_triangles)
    # Waist ring count: a multiple of 4 so the crotch splits it evenly.
    n = max(16, 4 * int(round(np.pi * (a + b) / h / 4)))
    n_z = max(3, int(round((z_waist - z_crotch) / h)))
    theta = np.linspace(0, 2 * np.pi, n, endpoint=False)
    verts = []
    for j in range(n_z + 1):
        z = z_waist - (z_waist - z_crotch) * j / n_z
        verts.append(np.stack([a * np.cos(theta), b * np.sin(theta), np.full(n, z)], axis=1))
    verts = np.concatenate(verts)
    ring = lambda j: j * n + np.arange(n)  # noqa: E731
    faces = []
    for j in range(n_z):
        A, B = ring(j), ring(j + 1)
        for i in range(n):
            i2 = (i + 1) % n
            faces += [(A[i], B[i], B[i2]), (A[i], B[i2], A[i2])]
    bottom = ring(n_z)
    # Crotch seam: from front centre (theta=0) to back centre (theta=pi) through x.
    front_i, back_i = 0, n // 2
    n_seam = max(1, int(round(2 * a / h)) - 1)
    seam_x = np.linspace(a, -a, n_seam + 2)[1:-1]
    seam = np.stack([seam_x, np.zeros(n_seam), np.full(n_seam, z_crotch)], axis=1)
    seam_ids = len(verts) + np.arange(n_seam)
    verts = np.concatenate([verts, seam])
    features: dict[str, Feature] = {}
    masks: dict[str, np.ndarray] = {}
    for label, side in (("left", 1), ("right", -1)):
        # Left leg: theta in [0, pi] (y > 0); its top ring goes around the bottom half-ring
        # and back along the seam.
        if side == 1:
            half = bottom[front_i : back_i + 1]
            top_ring = np.concatenate([half, seam_ids[::-1]])
        else:
            half = np.concatenate([bottom[back_i:], bottom[:1]])
            top_ring = np.concatenate([half, seam_ids])
        m = len(top_ring)
        pts = verts[top_ring]
        c = np.array([0.0, side * sz.leg_y, z_crotch])
        rel = pts - c
        phi = np.arctan2(rel[:, 1], rel[:, 0])
        n_rings = max(2, int(round(leg_len / h)))
        start = len(verts)
        new = []
        for k in range(1, n_rings + 1):
            t = k / n_rings
            circle = c + np.stack([r_leg * np.cos(phi), r_leg * np.sin(phi), np.zeros(m)], 1)
            circle[:, 2] -= leg_len * t
            w = min(1.0, t / 0.3)
            new.append((1 - w) * (pts - [0, 0, leg_len * t]) + w * circle)
        verts = np.concatenate([verts] + new)
        rings = [top_ring] + [start + k * m + np.arange(m) for k in range(n_rings)]
        faces += stitch_rings(rings)
        features[f"{label}_leg_opening"] = Feature(f"{label}_leg_opening", "loop", rings[-1])
        masks[f"{label}_leg"] = np.concatenate(rings[1:])
    faces = orient_faces(np.array(faces))
    faces = _outward(verts, faces, 0, np.array([1.0, 0.0, 0.0]))
    V = len(verts)
    region_masks = {}
    for name, ids in masks.items():
        mk = np.zeros(V, dtype=bool)
        mk[ids] = True
        region_masks[name] = mk
    hips = np.zeros(V, dtype=bool)
    hips[: (n_z + 1) * n] = True
    hips[seam_ids] = True
    region_masks["hips"] = hips
    waist = ring(0)
    features["waistband"] = Feature("waistband", "loop", waist)

    def band(sel: np.ndarray) -> np.ndarray:  # the waistband and the ring under it
        return np.concatenate([waist[sel], ring(1)[sel]])

    features["grip_left"] = Feature("grip_left", "patch", band((theta > 0.2) & (theta < 1.2)))
    features["grip_right"] = Feature(
        "grip_right", "patch", band((theta > 2 * np.pi - 1.2) & (theta < 2 * np.pi - 0.2))
    )
    # At the hips (theta = +-pi/2): where a person holds the waistband open to step in
    # and pulls it up to the waist, its front and back halves either side of the hands.
    for label, centre in (("left", np.pi / 2), ("right", 3 * np.pi / 2)):
        features[f"grip_{label}_hip"] = Feature(
            f"grip_{label}_hip", "patch", band(np.abs(theta - centre) < 0.45)
        )
    g = Garment("shorts", verts, faces, features, region_masks, "denim")
    validate_mesh(g.vertices, g.faces, source="generated shorts")
    return g


def sleeve(
    radius: float = 0.08, length: float = 0.5, target_triangles: int = 500, material: str = "cotton"
) -> Garment:
    """A single open tube along +x from the origin (a sleeve on its own, for tests).

    It is named like a left sleeve, so the dressing metrics apply: ``left_armhole`` is the
    ring at x = 0 (where the hand goes in), ``left_cuff`` the ring at x = length, region
    ``left_sleeve`` the whole tube; grip patches ``grip_far_top`` / ``grip_near_top`` are
    the top of each end ring and the ring next to it.
    """
    h = _spacing(2 * np.pi * radius * length, target_triangles)
    n = max(8, int(round(2 * np.pi * radius / h)))
    n_rings = max(2, int(round(length / h)))
    phi = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rings = []
    for k in range(n_rings + 1):
        x = length * k / n_rings
        rings.append(np.stack([np.full(n, x), radius * np.cos(phi), radius * np.sin(phi)], axis=1))
    verts = np.concatenate(rings)
    ring = lambda k: k * n + np.arange(n)  # noqa: E731
    faces = orient_faces(np.array(stitch_rings([ring(k) for k in range(n_rings + 1)])))
    faces = _outward(verts, faces, 0, verts[faces[0]].mean(axis=0) * np.array([0, 1, 1]))
    top = np.abs(phi - np.pi / 2) < np.pi / 4
    features = {
        "left_armhole": Feature("left_armhole", "loop", ring(0)),
        "left_cuff": Feature("left_cuff", "loop", ring(n_rings)),
        "grip_far_top": Feature(
            "grip_far_top", "patch", np.concatenate([ring(n_rings)[top], ring(n_rings - 1)[top]])
        ),
        "grip_near_top": Feature(
            "grip_near_top", "patch", np.concatenate([ring(0)[top], ring(1)[top]])
        ),
    }
    regions = {"left_sleeve": np.ones(len(verts), dtype=bool)}
    g = Garment("sleeve", verts, faces, features, regions, material)
    validate_mesh(g.vertices, g.faces, source="generated sleeve")
    return g


TORSO_KINDS = ("robe", "jacket", "vest")  # torso garments: the ones `symmetric` applies to
GARMENT_KINDS = (*TORSO_KINDS, "shorts", "sleeve")


def make_garment(
    kind: str,
    sizing: GarmentSizing | None = None,
    target_triangles: int = 2000,
    material: str | None = None,
    symmetric: bool = False,
    even_sleeves: bool = False,
    fixed_armholes: bool = False,
) -> Garment:
    """Generate a garment by kind name (``symmetric``, ``even_sleeves``, ``fixed_armholes``:
    robe, jacket and vest only, see :func:`torso_garment`).

    Raises:
        KeyError: for an unknown kind, listing the known ones.
        ValueError: ``symmetric`` or ``even_sleeves`` for a garment that is not a torso
            garment.
    """
    styles = {"robe": ROBE, "jacket": JACKET, "vest": VEST}
    options = (
        ("symmetric triangulation", symmetric),
        ("even_sleeves", even_sleeves),
        ("fixed_armholes", fixed_armholes),
    )
    for name, on in options:
        if on and kind not in TORSO_KINDS:
            raise ValueError(f"{name} is for robe, jacket and vest, not {kind!r}")
    if kind == "shorts":
        g = shorts(sizing, target_triangles)
    elif kind == "sleeve":
        g = sleeve(target_triangles=target_triangles)
    elif kind in styles:
        g = torso_garment(
            styles[kind], sizing, target_triangles, symmetric, even_sleeves, fixed_armholes
        )
    else:
        raise KeyError(
            f"unknown garment kind {kind!r}; expected one of: {', '.join(GARMENT_KINDS)}"
        )
    return replace(g, material=material) if material else g
