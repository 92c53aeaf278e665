"""Procedural garments (pure tier): size, validity, features, regions and orientation."""

from __future__ import annotations

import numpy as np
import pytest

from humans import Human
from sim.garment import boundary_edges, unique_edges, validate_mesh
from sim.garments import GARMENT_KINDS, GarmentSizing, make_garment

EXPECTED_FEATURES = {
    "robe": {
        "left_armhole",
        "right_armhole",
        "left_cuff",
        "right_cuff",
        "collar",
        "hem",
        "grip_left",
        "grip_right",
        "grip_collar",
    },
    "jacket": {
        "left_armhole",
        "right_armhole",
        "left_cuff",
        "right_cuff",
        "collar",
        "hem",
        "grip_left",
        "grip_right",
        "grip_collar",
    },
    "vest": {"left_armhole", "right_armhole", "collar", "hem", "grip_left", "grip_right"},
    "shorts": {
        "waistband",
        "left_leg_opening",
        "right_leg_opening",
        "grip_left",
        "grip_right",
        "grip_left_hip",
        "grip_right_hip",
    },
}
EXPECTED_REGIONS = {
    "robe": {"torso", "left_sleeve", "right_sleeve"},
    "jacket": {"torso", "left_sleeve", "right_sleeve"},
    "vest": {"torso"},
    "shorts": {"hips", "left_leg", "right_leg"},
}
# Which region each opening belongs to (a sleeve's armhole ring is part of the torso).
FEATURE_REGION = {
    "left_cuff": "left_sleeve",
    "right_cuff": "right_sleeve",
    "left_armhole": "torso",
    "right_armhole": "torso",
    "collar": "torso",
    "left_leg_opening": "left_leg",
    "right_leg_opening": "right_leg",
    "waistband": "hips",
}

# The paper's garments; "sleeve" (a lone tube for controller tests) is checked on its own.
CASES = [(kind, tri) for kind in GARMENT_KINDS if kind != "sleeve" for tri in (500, 2000)]


@pytest.fixture(scope="module")
def sizing():
    return GarmentSizing.for_human(Human())


@pytest.fixture(scope="module")
def garments(sizing):
    return {(k, t): make_garment(k, sizing, t) for k, t in CASES}


def edge_set(faces):
    return {tuple(e) for e in unique_edges(faces)}


def loop_pairs(feature):
    v = feature.vertices.tolist()
    pairs = list(zip(v[:-1], v[1:], strict=True))
    if feature.closed:
        pairs.append((v[-1], v[0]))
    return [tuple(sorted(p)) for p in pairs]


@pytest.mark.parametrize(("kind", "target"), CASES)
def test_triangle_count_near_target(garments, kind, target):
    n = garments[kind, target].n_triangles
    assert abs(n - target) <= 0.2 * target, n


@pytest.mark.parametrize(("kind", "target"), CASES)
def test_valid_mesh_and_expected_names(garments, kind, target):
    g = garments[kind, target]
    validate_mesh(g.vertices, g.faces, source=kind)
    assert g.name == kind
    assert EXPECTED_FEATURES[kind] <= set(g.features)
    assert set(g.regions) == EXPECTED_REGIONS[kind]
    for f in g.features.values():
        assert f.vertices.min() >= 0 and f.vertices.max() < len(g.vertices)
        assert len(np.unique(f.vertices)) == len(f.vertices), f.name


@pytest.mark.parametrize(("kind", "target"), CASES)
def test_loops_are_cycles_of_mesh_edges(garments, kind, target):
    g = garments[kind, target]
    edges = edge_set(g.faces)
    boundary = {tuple(e) for e in boundary_edges(g.faces)}
    loops = [f for f in g.features.values() if f.kind == "loop"]
    assert loops
    for f in loops:
        assert len(f.vertices) >= 4, f.name
        pairs = loop_pairs(f)
        missing = [p for p in pairs if p not in edges]
        assert not missing, f"{kind}.{f.name}: consecutive vertices without an edge: {missing}"
        # Openings the body passes through are the mesh's border, except an armhole that a
        # sleeve continues (an interior ring).
        sleeve_joint = f.name.endswith("armhole") and f"{f.name[:-7]}cuff" in g.features
        on_border = sum(p in boundary for p in pairs)
        assert on_border == (0 if sleeve_joint else len(pairs)), f.name


@pytest.mark.parametrize(("kind", "target"), CASES)
def test_closed_openings(garments, kind, target):
    g = garments[kind, target]
    for name in (
        "left_armhole",
        "right_armhole",
        "left_cuff",
        "right_cuff",
        "waistband",
        "left_leg_opening",
        "right_leg_opening",
    ):
        if name in g.features:
            assert g.features[name].closed, name
    for name in ("collar", "hem"):  # open front: polylines, not cycles
        if name in g.features:
            assert not g.features[name].closed, name


@pytest.mark.parametrize(("kind", "target"), CASES)
def test_regions_partition_the_vertices(garments, kind, target):
    g = garments[kind, target]
    masks = np.array([m for m in g.regions.values()])
    assert masks.shape == (len(g.regions), len(g.vertices))
    np.testing.assert_array_equal(masks.sum(axis=0), 1)  # disjoint and covering
    for feat, region in FEATURE_REGION.items():
        if feat in g.features and region in g.regions:
            assert g.regions[region][g.features[feat].vertices].all(), (feat, region)


@pytest.mark.parametrize(("kind", "target"), CASES)
def test_normals_point_away_from_the_body(garments, kind, target):
    g = garments[kind, target]
    v, f = g.vertices, g.faces
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    normal = np.cross(b - a, c - a)
    centre = (a + b + c) / 3
    for name, mask in g.regions.items():
        faces_in = mask[f].all(axis=1)
        if name in ("torso", "hips"):
            out = centre[faces_in] * [1.0, 1.0, 0.0]  # away from the vertical body axis
        else:
            # Away from the tube's axis: armhole (or leg top) centre to the opening's centre.
            end = g.features[
                {
                    "left_sleeve": "left_cuff",
                    "right_sleeve": "right_cuff",
                    "left_leg": "left_leg_opening",
                    "right_leg": "right_leg_opening",
                }[name]
            ]
            p1 = v[end.vertices].mean(axis=0)
            p0 = v[mask].mean(axis=0) * 2 - p1
            axis = (p1 - p0) / np.linalg.norm(p1 - p0)
            rel = centre[faces_in] - p0
            out = rel - np.outer(rel @ axis, axis)
        share = np.mean(np.einsum("ij,ij->i", normal[faces_in], out) > 0)
        assert share > 0.85, (name, share)


def test_left_is_plus_y(garments):
    g = garments["robe", 500]
    left = g.vertices[g.features["left_cuff"].vertices].mean(axis=0)
    right = g.vertices[g.features["right_cuff"].vertices].mean(axis=0)
    assert left[1] > 0.3 and right[1] < -0.3
    assert abs(left[1] + right[1]) < 1e-6  # mirror images
    g = garments["shorts", 500]
    assert g.vertices[g.features["left_leg_opening"].vertices][:, 1].mean() > 0


def test_the_shorts_hip_grips_sit_on_the_waistband_at_each_side(garments):
    for target in (500, 2000):
        g = garments["shorts", target]
        waist_z = g.vertices[g.features["waistband"].vertices][:, 2].max()
        for name, side in (("grip_left_hip", 1), ("grip_right_hip", -1)):
            p = g.vertices[g.features[name].vertices]
            assert len(p) >= 4, name
            assert np.all(side * p[:, 1] > 0.1), name  # at the side, not the front
            assert np.all(waist_z - p[:, 2] < 0.1), name  # on the waistband
            assert abs(p[:, 0].mean()) < 0.02, name  # centred front to back


def test_grips_sit_at_the_top_behind_the_shoulders(garments, sizing):
    g = garments["robe", 2000]
    top = g.vertices[:, 2].max()
    for name, side in (("grip_left", 1), ("grip_right", -1)):
        p = g.vertices[g.features[name].vertices]
        assert np.all(p[:, 2] > top - 0.15), name
        assert np.all(p[:, 0] < 0), name  # behind the person (who faces +x)
        assert np.all(side * p[:, 1] > 0), name


def test_garment_fits_around_the_sizing(garments, sizing):
    g = garments["robe", 2000]
    assert g.vertices[:, 2].max() == pytest.approx(sizing.neck_z, abs=1e-6)
    torso = g.vertices[g.regions["torso"]]
    at_chest = torso[np.abs(torso[:, 2] - (sizing.shoulder_z - 0.3)) < 0.05]
    assert np.all(np.abs(at_chest[:, 1]) <= sizing.chest_half_width + 0.07 + 1e-6)
    assert np.all(
        np.hypot(
            at_chest[:, 0] / (sizing.chest_half_depth + 0.07),
            at_chest[:, 1] / (sizing.chest_half_width + 0.07),
        )
        > 0.95
    )


def test_unknown_kind_and_bad_target():
    with pytest.raises(KeyError, match="unknown garment kind 'gown'.*robe"):
        make_garment("gown")
    with pytest.raises(ValueError, match="50..200000"):
        make_garment("robe", target_triangles=10)


def test_material_override_and_determinism(sizing):
    a = make_garment("jacket", sizing, 500)
    b = make_garment("jacket", sizing, 500, material="cotton")
    assert a.material == "denim" and b.material == "cotton"
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.faces, b.faces)


def test_finer_target_gives_finer_mesh(sizing):
    counts = [make_garment("robe", sizing, t).n_triangles for t in (300, 1000, 4000)]
    assert counts[0] < counts[1] < counts[2]


def test_sleeve_is_a_tube_named_like_a_left_sleeve():
    g = make_garment("sleeve", None, 400)
    validate_mesh(g.vertices, g.faces, source="sleeve")
    assert {"left_armhole", "left_cuff", "grip_far_top", "grip_near_top"} <= set(g.features)
    assert g.regions["left_sleeve"].all()
    armhole = g.vertices[g.features["left_armhole"].vertices]
    cuff = g.vertices[g.features["left_cuff"].vertices]
    assert np.allclose(armhole[:, 0], 0.0) and np.allclose(cuff[:, 0], 0.5)
    assert abs(g.n_triangles - 400) / 400 < 0.25


@pytest.mark.parametrize("kind", ["robe", "jacket", "vest"])
def test_armholes_are_as_wide_at_every_resolution(sizing, kind):
    # The armhole's sides are rounded outward to grid columns. Rounded to the nearest
    # column, the robe's armhole was 24 cm wide at 300 triangles and 9 cm at 2k, where
    # it collapsed and the hand did not find it (issue 4).
    from sim.garments import JACKET, ROBE, VEST

    want = {"robe": ROBE, "jacket": JACKET, "vest": VEST}[kind].armhole_width
    for target in (300, 800, 2000, 8000):
        g = make_garment(kind, sizing, target)
        for side in ("left", "right"):
            xy = g.vertices[g.feature(f"{side}_armhole").vertices, :2]
            chord = np.linalg.norm(xy[:, None] - xy[None], axis=2).max()
            assert chord > 0.9 * want, (target, side, chord)  # a chord of the arc


@pytest.mark.parametrize("kind", ["robe", "jacket"])
def test_a_garment_held_behind_the_person_starts_clear_of_the_body(kind):
    # robe-assisted (and the jacket draft) place the garment 15 cm behind the person: no
    # vertex may start inside the body (cloth that starts inside stays there).
    human = Human()
    tree = human.tree
    centers = tree.sphere_centers(tree.fk(human.standing()))
    radii = tree.sphere_radius
    g = make_garment(kind, GarmentSizing.for_human(human), 600)
    v = g.vertices + np.array([-0.15, 0.0, 0.0])
    depth = radii[None, :] - np.linalg.norm(v[:, None, :] - centers[None, :, :], axis=2)
    assert depth.max() < 0.0, f"{kind}: a vertex starts {1000 * depth.max():.0f} mm inside"


def _mirror_faces(g):
    from scipy.spatial import cKDTree

    dist, mirror = cKDTree(g.vertices).query(g.vertices * [1.0, -1.0, 1.0])
    assert dist.max() < 1e-9  # the vertices are mirror images either way
    faces = {tuple(sorted(f)) for f in g.faces}
    return sum(tuple(sorted(mirror[f])) in faces for f in g.faces)


@pytest.mark.parametrize("kind", ["robe", "jacket", "vest"])
@pytest.mark.parametrize("target", [300, 1000, 2000])
def test_a_symmetric_garment_is_triangulated_as_its_own_mirror_image(sizing, kind, target):
    g = make_garment(kind, sizing, target, symmetric=True)
    validate_mesh(g.vertices, g.faces)
    assert abs(g.n_triangles - target) <= 0.15 * target
    assert _mirror_faces(g) == len(g.faces)  # every triangle has its mirror image
    left, right = (g.vertices[g.features[f"{s}_armhole"].vertices] for s in ("left", "right"))
    np.testing.assert_allclose(np.sort(left[:, 1]), np.sort(-right[:, 1]), atol=1e-9)
    if kind == "robe":  # the default mesh (the shipped scenarios' own) is not
        assert _mirror_faces(make_garment(kind, sizing, target)) < 0.5 * len(g.faces)


def test_symmetric_is_only_for_torso_garments(sizing):
    with pytest.raises(ValueError, match="robe, jacket and vest"):
        make_garment("shorts", sizing, 500, symmetric=True)


def _edge_lengths(g):
    e = g.edges()
    return np.linalg.norm(g.vertices[e[:, 0]] - g.vertices[e[:, 1]], axis=1)


@pytest.mark.parametrize(("kind", "target"), [("robe", 2000), ("robe", 8000), ("jacket", 600)])
def test_even_sleeves_space_each_sleeve_ring_round_the_sleeve(sizing, kind, target):
    plain = make_garment(kind, sizing, target)
    even = make_garment(kind, sizing, target, even_sleeves=True)
    validate_mesh(even.vertices, even.faces)
    # The same mesh but for where the sleeve vertices sit round the sleeve.
    np.testing.assert_array_equal(even.faces, plain.faces)
    assert even.features.keys() == plain.features.keys()
    for name, f in plain.features.items():
        np.testing.assert_array_equal(even.features[name].vertices, f.vertices)
    torso = plain.regions["torso"]
    np.testing.assert_array_equal(even.vertices[torso], plain.vertices[torso])
    # The default's angles bunch where the armhole is seen edge-on along the sleeve.
    for g, shortest in ((plain, 0.1), (even, 0.3)):
        lengths = _edge_lengths(g)
        assert (lengths.min() < shortest * np.median(lengths)) == (g is plain)
    for side in ("left", "right"):  # the cuff divided round as the armhole loop is
        loop, cuff = (
            even.vertices[even.features[f"{side}_{f}"].vertices] for f in ("armhole", "cuff")
        )
        ratio = [np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1) for p in (cuff, loop)]
        ratio = ratio[0] / ratio[1]
        assert ratio.max() < 1.02 * ratio.min()


def test_even_sleeves_are_only_for_torso_garments(sizing):
    with pytest.raises(ValueError, match="robe, jacket and vest"):
        make_garment("shorts", sizing, 500, even_sleeves=True)


def _armhole_box(g, side):
    p = g.vertices[g.features[f"{side}_armhole"].vertices]
    return np.concatenate([p.min(axis=0), p.max(axis=0)])


def test_fixed_armholes_are_the_same_rectangle_at_every_resolution(sizing):
    from sim.garments import FIXED_ARMHOLE_DROP_M, ROBE

    boxes = {}
    for target in (300, 600, 1300, 2100, 8000):
        g = make_garment("robe", sizing, target, symmetric=True, fixed_armholes=True)
        validate_mesh(g.vertices, g.faces)
        assert abs(g.n_triangles - target) < 0.15 * target
        boxes[target] = [_armhole_box(g, side) for side in ("left", "right")]
        left, right = boxes[target]
        # Top and depth as asked, the right armhole the left's mirror image.
        assert left[5] == pytest.approx(sizing.shoulder_z - FIXED_ARMHOLE_DROP_M)
        assert left[5] - left[2] == pytest.approx(ROBE.armhole_depth)
        np.testing.assert_allclose(right[[0, 2, 3, 5]], left[[0, 2, 3, 5]], atol=1e-9)
        np.testing.assert_allclose(right[[4, 1]], -left[[1, 4]], atol=1e-9)
    first = boxes[300][0]
    for target, (left, _) in boxes.items():  # corners on grid lines (a side bulges between)
        np.testing.assert_allclose(
            left[[0, 1, 2, 3, 5]], first[[0, 1, 2, 3, 5]], atol=1e-9, err_msg=f"{target}"
        )
    # The uniform grid's armhole moves with the resolution (that is what the option is for).
    tops = [_armhole_box(make_garment("robe", sizing, t), "left")[5] for t in (300, 600, 2100)]
    assert max(tops) - min(tops) > 0.03


def test_fixed_armholes_cut_every_torso_garment_and_no_other(sizing):
    for kind in ("jacket", "vest"):
        g = make_garment(kind, sizing, 600, fixed_armholes=True)
        validate_mesh(g.vertices, g.faces)
        assert len(g.features["left_armhole"].vertices) >= 6
    with pytest.raises(ValueError, match="fixed_armholes is for robe, jacket and vest"):
        make_garment("shorts", sizing, 500, fixed_armholes=True)
