"""Cube-map feedback: the direction of the visible point of smallest geodesic distance."""

from __future__ import annotations

import numpy as np
import pytest

from planners.cubemap import FACE_NAMES, CubeMapFeedback, cube_directions


def sheet(n=33, size=1.0, z=0.0):
    """A square grid in the plane z, normals +z."""
    xs = np.linspace(-size, size, n)
    X, Y = np.meshgrid(xs, xs)
    V = np.c_[X.ravel(), Y.ravel(), np.full(n * n, z)]
    idx = np.arange(n * n).reshape(n, n)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    return V, np.r_[np.c_[a, b, d], np.c_[a, d, c]]


def angle_deg(u, v):
    return np.degrees(np.arccos(np.clip(u @ v / np.linalg.norm(u) / np.linalg.norm(v), -1, 1)))


@pytest.fixture(scope="module")
def cm():
    return CubeMapFeedback(32)


def test_cube_directions_cover_the_sphere():
    d = cube_directions(8)
    assert d.shape == (6, 8, 8, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0)
    centre = d[:, 3:5, 3:5].mean(axis=(1, 2))
    expected = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    assert np.all(np.einsum("ij,ij->i", centre, expected) > 0.98)
    assert len(FACE_NAMES) == 6


@pytest.mark.parametrize("spot", [(0.5, 0.5), (-0.6, 0.2), (0.0, -0.7)])
def test_direction_points_at_low_spot(cm, spot):
    V, F = sheet()
    p = np.array([spot[0], spot[1], 0.0])
    outer = np.linalg.norm(V - p, axis=1)
    inner = outer + 5.0
    eye = np.array([0.0, 0.0, 0.3])
    fb = cm.feedback(eye, V, F, inner, outer)
    assert fb.direction is not None
    assert angle_deg(fb.direction, p - eye) < 4.0
    assert fb.distance < 0.08  # a pixel at a grazing angle spans several cm
    assert np.linalg.norm(fb.hit_point - p) < 0.08
    assert fb.hit_count > 0


def test_goal_behind_the_eye(cm):
    """Two walls, x = +0.5 (far from the feature) and x = -0.5 (holding the low spot)."""
    V1, F1 = sheet(z=0.0)
    front = V1[:, [2, 0, 1]] + [0.5, 0, 0]
    back = V1[:, [2, 0, 1]] - [0.5, 0, 0]
    V = np.r_[front, back]
    F = np.r_[F1, F1 + len(V1)]
    p = np.array([-0.5, 0.3, -0.2])
    field = np.r_[np.full(len(V1), 3.0), np.linalg.norm(back - p, axis=1)]
    fb = cm.feedback(np.zeros(3), V, F, field, field)
    assert fb.direction[0] < -0.5
    assert angle_deg(fb.direction, p) < 4.0


def test_layer_follows_face_orientation(cm):
    V, F = sheet()
    a, b = np.array([0.5, 0.5, 0.0]), np.array([-0.5, -0.5, 0.0])
    inner = np.linalg.norm(V - a, axis=1)
    outer = np.linalg.norm(V - b, axis=1)
    eye = np.array([0.0, 0.0, 0.3])
    seen_from_front = cm.feedback(eye, V, F, inner, outer)  # normals face the eye
    assert angle_deg(seen_from_front.direction, b - eye) < 4.0
    seen_from_back = cm.feedback(eye, V, F[:, ::-1], inner, outer)  # flipped: inner faces it
    assert angle_deg(seen_from_back.direction, a - eye) < 4.0
    images = cm.render(eye, V, F, inner, outer)
    assert images.values.shape == images.depth.shape == images.layer.shape == (6, 32, 32)
    assert set(np.unique(images.layer)) == {-1, 1}
    assert np.all(images.layer[5] == 1)  # the -z face sees only the sheet's outer side


def test_no_hit_and_unreachable(cm):
    far = np.array([[100.0, 0, 0], [100.0, 0.001, 0], [100.0, 0, 0.001]])
    f = np.array([[0, 1, 2]])
    fb = cm.feedback(np.zeros(3), far, f, np.zeros(3), np.zeros(3))
    assert fb.direction is None and fb.hit_count == 0 and fb.distance == np.inf
    V, F = sheet()
    inf = np.full(len(V), np.inf)
    fb = cm.feedback(np.array([0, 0, 0.3]), V, F, inf, inf)
    assert fb.direction is None and fb.hit_count > 0


def test_ties_go_to_the_nearest_hit(cm):
    V, F = sheet()
    zero = np.zeros(len(V))
    eye = np.array([0.3, -0.2, 0.25])
    fb = cm.feedback(eye, V, F, zero, zero)
    assert fb.direction[2] < -0.99  # straight down: the nearest point of the sheet
