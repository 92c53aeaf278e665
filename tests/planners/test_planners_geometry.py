"""The alignment success test: plane fit, projection, point in polygon, segment crossing."""

from __future__ import annotations

import numpy as np

from planners.geometry import (
    fit_plane,
    point_in_polygon,
    project_to_plane,
    segment_crosses_loop,
    segment_plane_intersection,
)


def rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q


def circle(n=24, r=0.1):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([r * np.cos(t), r * np.sin(t), np.zeros(n)], axis=1)


U_SHAPE = np.array(  # concave: a U opening upwards, the notch is x in (1, 2), y > 1
    [[0, 0], [3, 0], [3, 3], [2, 3], [2, 1], [1, 1], [1, 3], [0, 3]], dtype=float
)


def test_fit_plane_recovers_normal():
    R = rotation(0)
    rng = np.random.default_rng(1)
    P = np.c_[rng.uniform(-1, 1, (50, 2)), 0.001 * rng.normal(size=50)] @ R.T + [1, 2, 3]
    c, n = fit_plane(P)
    assert abs(abs(n @ R[:, 2]) - 1) < 1e-4
    np.testing.assert_allclose(c, P.mean(axis=0))


def test_point_in_polygon_convex_and_concave():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    assert point_in_polygon([0.5, 0.5], square)
    assert not point_in_polygon([1.5, 0.5], square)
    assert point_in_polygon([0.5, 2.5], U_SHAPE)  # left arm
    assert point_in_polygon([2.5, 2.5], U_SHAPE)  # right arm
    assert point_in_polygon([1.5, 0.5], U_SHAPE)  # base
    assert not point_in_polygon([1.5, 2.0], U_SHAPE)  # the notch
    assert not point_in_polygon([-1, 1.0], U_SHAPE)


def test_segment_crosses_loop_inside_outside_parallel():
    R, o = rotation(2), np.array([0.3, -0.2, 1.0])
    loop = circle() @ R.T + o
    n = R[:, 2]
    assert segment_crosses_loop(o - 0.1 * n, o + 0.1 * n, loop)
    assert segment_crosses_loop(o + 0.1 * n, o - 0.1 * n, loop)  # either direction
    off = o + 0.2 * R[:, 0]
    assert not segment_crosses_loop(off - 0.1 * n, off + 0.1 * n, loop)  # outside the loop
    assert not segment_crosses_loop(o + 0.01 * n, o + 0.1 * n, loop)  # short of the plane
    u = R[:, 0]
    assert not segment_crosses_loop(o + 0.01 * n - 0.05 * u, o + 0.01 * n + 0.05 * u, loop)
    assert segment_plane_intersection(o - u, o + u, o, n) is None  # in-plane: parallel


def test_segment_crosses_concave_loop():
    R, o = rotation(3), np.array([0.0, 0.0, 0.5])
    loop = np.c_[0.05 * U_SHAPE, np.zeros(len(U_SHAPE))] @ R.T + o
    n = R[:, 2]

    def through(x, y):
        p = o + R @ np.array([0.05 * x, 0.05 * y, 0.0])
        return segment_crosses_loop(p - 0.05 * n, p + 0.05 * n, loop)

    assert through(0.5, 2.5)
    assert through(1.5, 0.5)
    assert not through(1.5, 2.0)  # the notch is outside a concave loop


def test_projection_keeps_in_plane_distances():
    R, o = rotation(4), np.array([1.0, 1.0, 1.0])
    loop = circle(r=0.2) @ R.T + o
    c, n = fit_plane(loop)
    P2 = project_to_plane(loop, c, n)
    np.testing.assert_allclose(np.linalg.norm(P2, axis=1), 0.2, atol=1e-9)
