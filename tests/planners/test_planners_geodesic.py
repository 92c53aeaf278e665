"""Two-layer geodesic field: accuracy on analytic surfaces and the layer/side restrictions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import Delaunay

from planners.geodesic import GeodesicField, TwoLayerMesh, boundary_vertices, loop_side


def flat_sheet(n=2000, seed=0):
    rng = np.random.default_rng(seed)
    P = np.vstack([rng.uniform(-1, 1, (n, 2)), [[0.0, 0.0]]])
    F = Delaunay(P).simplices
    X = np.c_[P, np.zeros(len(P))]
    nz = np.cross(X[F[:, 1]] - X[F[:, 0]], X[F[:, 2]] - X[F[:, 0]])[:, 2]
    F[nz < 0] = F[nz < 0][:, [0, 2, 1]]
    return X, F


def tube(n_around=48, n_along=61, radius=0.1, length=0.6):
    """An open cylinder along z; faces oriented with normals pointing outwards."""
    th = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    z = np.linspace(0, length, n_along)
    T, Z = np.meshgrid(th, z)  # (along, around)
    X = np.stack([radius * np.cos(T), radius * np.sin(T), Z], -1).reshape(-1, 3)
    idx = np.arange(n_along * n_around).reshape(n_along, n_around)
    a = idx[:-1]
    b = np.roll(idx[:-1], -1, axis=1)
    c = idx[1:]
    d = np.roll(idx[1:], -1, axis=1)
    F = np.r_[np.c_[a.ravel(), b.ravel(), d.ravel()], np.c_[a.ravel(), d.ravel(), c.ravel()]]
    return X, F, idx, th, z


def test_flat_sheet_matches_euclidean():
    X, F = flat_sheet()
    source = len(X) - 1  # the origin
    field = GeodesicField.from_mesh(X, F, [source])
    exact = np.linalg.norm(X, axis=1)
    far = exact > 0.1
    rel = np.abs(field.inner[far] - exact[far]) / exact[far]
    assert rel.mean() < 0.05
    assert np.all(field.inner >= exact - 1e-9)  # graph paths are never shorter


def test_tube_distance_along_surface():
    X, F, idx, th, z = tube()
    r = 0.1
    source = idx[30, 0]  # middle ring, angle 0: not on a boundary
    field = GeodesicField.from_mesh(X, F, [source])
    dth = np.minimum(th, 2 * np.pi - th)[None, :]
    exact = np.hypot(r * dth, z[:, None] - z[30]).reshape(-1)
    far = exact > 0.05
    rel = np.abs(field.inner[far] - exact[far]) / exact[far]
    assert rel.mean() < 0.05
    # Across the tube (half way round) the surface path is pi r, not the chord 2 r.
    assert field.inner[idx[30, 24]] == pytest.approx(np.pi * r, rel=0.05)


def test_boundary_of_open_tube_is_its_two_rims():
    X, F, idx, _, _ = tube()
    b = boundary_vertices(F, len(X))
    expected = np.zeros(len(X), bool)
    expected[idx[0]] = expected[idx[-1]] = True
    np.testing.assert_array_equal(b, expected)


def test_layers_differ_near_source_and_agree_on_boundary():
    X, F, idx, _, z = tube()
    mesh = TwoLayerMesh(X, F)
    source = idx[30, 0]
    f = mesh.field([source], layer="inner")
    nb = idx[31, 0]
    assert f.inner[nb] < 0.02
    # The outer copy is reached only around a rim: down to a cuff and back up.
    assert f.outer[nb] > 2 * 0.29
    rims = np.r_[idx[0], idx[-1]]
    np.testing.assert_array_equal(f.inner[rims], f.outer[rims])
    # Starting on the outer layer swaps the roles.
    g = mesh.field([source], layer="outer")
    assert g.outer[nb] < 0.02 and g.inner[nb] > 2 * 0.29
    np.testing.assert_allclose(g.outer, f.inner)


def test_first_step_restriction_cuts_the_intended_layer():
    """A loop round the middle of a tube (an armhole); the first step goes to z < mid only."""
    X, F, idx, _, z = tube()
    mesh = TwoLayerMesh(X, F)
    loop = idx[30]
    torso_side = loop_side(F, loop, seed=idx[5, 0], n_vertices=len(X))
    assert torso_side[idx[29]].all() and not torso_side[idx[31]].any()
    free = mesh.field(loop, "inner")
    cut = mesh.field(loop, "inner", allowed_first_step=torso_side)
    spacing = z[1] - z[0]
    # Unrestricted: both neighbouring rings are one step away.
    assert np.all(free.inner[idx[31]] < 1.5 * spacing)
    assert np.all(free.inner[idx[29]] < 1.5 * spacing)
    # Restricted: the torso side is unchanged, the sleeve side is reached only the long way
    # (inner to the z = 0 rim, outer across the loop to the z = L rim, inner back): ~ 2 L.
    np.testing.assert_allclose(cut.inner[idx[29]], free.inner[idx[29]])
    assert np.all(cut.inner[idx[31]] > 1.9 * 0.6)
    assert np.all(cut.inner[torso_side] < 0.31)


def test_feature_on_the_rim_and_input_checks():
    X, F, idx, _, _ = tube()
    mesh = TwoLayerMesh(X, F)
    f = mesh.field(idx[0], "inner")  # a cuff
    np.testing.assert_array_equal(f.inner[idx[0]], 0.0)
    assert np.all(np.isfinite(f.inner)) and np.all(np.isfinite(f.outer))
    with pytest.raises(ValueError, match="layer"):
        mesh.field([0], "middle")
    with pytest.raises(ValueError, match="feature"):
        mesh.field([len(X)])
    with pytest.raises(ValueError, match="allowed_first_step"):
        mesh.field([0], allowed_first_step=np.ones(3, bool))
