"""The garment mesh validator and OBJ + features-sidecar I/O (pure tier: no PyBullet).

PyBullet's deformable world loops forever on an unwelded or disconnected mesh, so every
way a mesh can be unusable must be caught here with a message that says what is wrong.
"""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from sim.garment import (
    Feature,
    FeatureError,
    Garment,
    MeshError,
    load_garment,
    save_garment,
    sidecar_path,
    validate_mesh,
)


def grid(nx: int = 5, ny: int = 4, spacing: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """A welded, consistently oriented flat sheet of (nx-1)*(ny-1)*2 triangles."""
    xs, ys = np.meshgrid(np.arange(nx) * spacing, np.arange(ny) * spacing)
    v = np.stack([xs.ravel(), ys.ravel(), np.zeros(nx * ny)], axis=1)
    f = []
    for j in range(ny - 1):
        for i in range(nx - 1):
            a, b, c, d = j * nx + i, j * nx + i + 1, (j + 1) * nx + i + 1, (j + 1) * nx + i
            f += [(a, b, c), (a, c, d)]
    return v, np.array(f)


def test_welded_grid_passes():
    v, f = grid()
    assert validate_mesh(v, f) is None


def test_unwelded_duplicate_vertices_are_named():
    v, f = grid(nx=5)
    # Split the sheet along column 2: faces right of it use copies of that column's vertices.
    col = np.arange(2, len(v), 5)
    copies = len(v) + np.arange(len(col))
    remap = np.arange(len(v))
    remap[col] = copies
    right = v[f].mean(axis=1)[:, 0] > 0.2
    f = f.copy()
    f[right] = remap[f[right]]
    v = np.concatenate([v, v[col]])
    with pytest.raises(MeshError, match=r"coincide.*not welded"):
        validate_mesh(v, f, source="split.obj")


def test_two_disconnected_pieces():
    v, f = grid()
    v2 = np.concatenate([v, v + [0.0, 0.0, 1.0]])
    f2 = np.concatenate([f, f + len(v)])
    with pytest.raises(MeshError, match=r"2 pieces"):
        validate_mesh(v2, f2)


def test_pieces_touching_at_a_vertex_only_are_not_one_piece():
    # Two triangles sharing one vertex (a bow tie): vertex-connected, not edge-connected.
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]], dtype=float)
    f = np.array([[0, 1, 2], [0, 3, 4]])
    with pytest.raises(MeshError, match=r"2 pieces not joined through shared edges"):
        validate_mesh(v, f)


def test_degenerate_triangle_zero_area():
    v, f = grid(nx=5)
    f = np.concatenate([f, [[0, 1, 2]]])  # three vertices on one row: collinear
    with pytest.raises(MeshError, match=rf"triangle {len(f) - 1} is degenerate"):
        validate_mesh(v, f)


def test_triangle_repeating_a_vertex():
    v, f = grid()
    f = f.copy()
    f[3] = [f[3, 0], f[3, 0], f[3, 1]]
    with pytest.raises(MeshError, match=r"triangle 3 repeats a vertex"):
        validate_mesh(v, f)


def test_flipped_triangle():
    v, f = grid()
    f = f.copy()
    f[7] = f[7, ::-1]
    with pytest.raises(MeshError, match=r"disagree in orientation"):
        validate_mesh(v, f)


def test_edge_shared_by_three_triangles():
    v, f = grid()
    a, b = f[7, 0], f[7, 2]  # the diagonal of an interior quad: already used twice
    v = np.concatenate([v, [[0.15, 0.15, 0.1]]])
    f = np.concatenate([f, [[a, b, len(v) - 1]]])
    with pytest.raises(
        MeshError, match=rf"edge {min(a, b)}-{max(a, b)} is shared by more than two"
    ):
        validate_mesh(v, f)


def test_nan_vertex():
    v, f = grid()
    v = v.copy()
    v[6, 1] = np.nan
    with pytest.raises(MeshError, match=r"vertex 6 has a non-finite coordinate"):
        validate_mesh(v, f)


@pytest.mark.parametrize("bad", [-1, 20])
def test_face_index_out_of_range(bad):
    v, f = grid()  # 20 vertices
    f = f.copy()
    f[0, 1] = bad
    with pytest.raises(MeshError, match=r"face indices must lie in 0\.\.19"):
        validate_mesh(v, f)


def test_stray_vertex():
    v, f = grid()
    v = np.concatenate([v, [[5.0, 5.0, 5.0]]])
    with pytest.raises(MeshError, match=r"vertex 20 is used by no triangle"):
        validate_mesh(v, f)


def test_float_faces_and_bad_shapes():
    v, f = grid()
    with pytest.raises(MeshError, match="integers"):
        validate_mesh(v, f.astype(float))
    with pytest.raises(MeshError, match="vertices must be"):
        validate_mesh(v[:, :2], f)
    with pytest.raises(MeshError, match="faces must be"):
        validate_mesh(v, f[:, :2])


def test_message_names_the_source():
    v, f = grid()
    v = v.copy()
    v[0] = np.inf
    with pytest.raises(MeshError, match=r"^my_robe\.obj: "):
        validate_mesh(v, f, source="my_robe.obj")


def test_hostile_random_triangles_rejected_quickly():
    rng = np.random.default_rng(7)
    v = rng.normal(size=(5000, 3))
    f = rng.integers(0, len(v), size=(20000, 3))
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    t0 = time.perf_counter()
    with pytest.raises(MeshError):
        validate_mesh(v, f)
    assert time.perf_counter() - t0 < 2.0


def test_hostile_triangle_soup_rejected_quickly():
    # Independent triangles (the render-mesh layout): every vertex duplicated, no sharing.
    rng = np.random.default_rng(8)
    v = rng.uniform(size=(3 * 4000, 3))
    f = np.arange(len(v)).reshape(-1, 3)
    t0 = time.perf_counter()
    with pytest.raises(MeshError, match=r"pieces"):
        validate_mesh(v, f)
    assert time.perf_counter() - t0 < 2.0


# -- OBJ + sidecar ------------------------------------------------------------------------
def sheet_garment() -> Garment:
    v, f = grid(nx=6, ny=5)
    loop = np.array([0, 1, 2, 3, 4, 5])
    regions = {"left": v[:, 0] < 0.25, "right": v[:, 0] >= 0.25}
    return Garment(
        "sheet",
        v,
        f,
        {
            "edge": Feature("edge", "loop", loop, closed=False),
            "grip": Feature("grip", "patch", np.array([28, 29])),
        },
        regions,
        "denim",
    )


def test_save_load_round_trip(tmp_path):
    g = sheet_garment()
    obj, side = save_garment(g, tmp_path / "sub" / "sheet.obj")
    assert obj.exists() and side == sidecar_path(obj) and side.exists()
    back = load_garment(obj)
    assert back.name == "sheet" and back.material == "denim"
    np.testing.assert_allclose(back.vertices, g.vertices, atol=1e-6)
    np.testing.assert_array_equal(back.faces, g.faces)
    assert set(back.features) == set(g.features)
    for name, feat in g.features.items():
        got = back.features[name]
        assert (got.kind, got.closed) == (feat.kind, feat.closed)
        np.testing.assert_array_equal(got.vertices, feat.vertices)
    assert set(back.regions) == set(g.regions)
    for name, mask in g.regions.items():
        np.testing.assert_array_equal(back.regions[name], mask)
    assert load_garment(obj, material="cotton").material == "cotton"


def test_sidecar_vertex_ids_beyond_mesh(tmp_path):
    obj, side = save_garment(sheet_garment(), tmp_path / "sheet.obj")
    meta = json.loads(side.read_text())
    meta["features"]["grip"]["vertices"] = [3, 400]
    side.write_text(json.dumps(meta))
    with pytest.raises(FeatureError, match=r"'grip' names vertex 400.*only 30 vertices"):
        load_garment(obj)


def test_sidecar_region_beyond_mesh(tmp_path):
    obj, side = save_garment(sheet_garment(), tmp_path / "sheet.obj")
    meta = json.loads(side.read_text())
    meta["regions"]["left"] = [0, 30]
    side.write_text(json.dumps(meta))
    with pytest.raises(FeatureError, match=r"region 'left'.*0\.\.29"):
        load_garment(obj)


def test_sidecar_missing_or_malformed(tmp_path):
    obj, side = save_garment(sheet_garment(), tmp_path / "sheet.obj")
    side.write_text("{not json")
    with pytest.raises(FeatureError, match="not valid JSON"):
        load_garment(obj)
    side.unlink()
    with pytest.raises(FeatureError, match="sidecar not found"):
        load_garment(obj)


def test_sidecar_bad_feature_kind(tmp_path):
    obj, side = save_garment(sheet_garment(), tmp_path / "sheet.obj")
    meta = json.loads(side.read_text())
    meta["features"]["grip"]["kind"] = "button"
    side.write_text(json.dumps(meta))
    with pytest.raises(FeatureError, match=r"sheet\.features\.json.*kind must be one of"):
        load_garment(obj)


def test_load_unwelded_obj_raises_mesh_error(tmp_path):
    # Triangle soup as many exporters write it: three vertices per face, none shared.
    v, f = grid()
    soup = v[f].reshape(-1, 3)
    lines = [f"v {x} {y} {z}" for x, y, z in soup]
    lines += [f"f {3 * i + 1} {3 * i + 2} {3 * i + 3}" for i in range(len(f))]
    path = tmp_path / "soup.obj"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(MeshError, match=r"soup\.obj: vertices \d+ and \d+ coincide"):
        load_garment(path)


def test_obj_polygons_and_negative_indices(tmp_path):
    path = tmp_path / "quad.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf -4 -3 -2 -1\n")
    (tmp_path / "quad.features.json").write_text("{}")
    g = load_garment(path)
    np.testing.assert_array_equal(g.faces, [[0, 1, 2], [0, 2, 3]])
    assert g.name == "quad"


def test_obj_unparsable_face_names_line(tmp_path):
    path = tmp_path / "bad.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n")
    with pytest.raises(MeshError, match=r"bad\.obj:4: cannot parse"):
        load_garment(path)


def test_obj_vertex_with_two_coordinates_names_line(tmp_path):
    path = tmp_path / "short.obj"
    path.write_text("v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(MeshError, match=r"short\.obj:2"):
        load_garment(path)
