"""Plane geometry of outlines (fingerlift.geometry) against closed forms: areas, the ellipse's
equation and equal arc lengths, resampling that keeps corners, distances, simplicity."""

from __future__ import annotations

import numpy as np
import pytest

from fingerlift.geometry import (ellipse_outline, ensure_ccw, point_segment_distance, polygon_is_simple,
                                 resample_polygon, signed_area)

SQUARE = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])  # counter-clockwise, area 4


def test_the_signed_area_is_positive_counter_clockwise():
    assert signed_area(SQUARE) == 4.0 and signed_area(SQUARE[::-1]) == -4.0
    tri = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 4.0]])
    assert signed_area(tri) == pytest.approx(6.0, rel=1e-15)
    assert signed_area(ensure_ccw(SQUARE[::-1])) == 4.0 and ensure_ccw(SQUARE) is SQUARE


@pytest.mark.parametrize("width, height, n", [(0.164, 0.118, 24), (0.1, 0.1, 37), (0.3, 0.05, 400)])
def test_the_ellipse_outline_lies_on_the_ellipse_at_equal_arc_lengths(width, height, n):
    P = ellipse_outline(width, height, n)
    a, b = width / 2, height / 2
    assert P.shape == (n, 2) and signed_area(P) > 0
    np.testing.assert_allclose((P[:, 0] / a) ** 2 + ((P[:, 1] - b) / b) ** 2, 1.0, rtol=1e-12)
    # first and last points straddle the bottom (0, 0) symmetrically
    assert P[0, 0] == pytest.approx(-P[-1, 0], abs=1e-12 * a) and P[0, 1] == pytest.approx(P[-1, 1], abs=1e-12 * b)
    assert P[0, 0] > 0 > P[-1, 0]
    # equal arcs: the chords differ only by the curvature, at most (h^2 / 24) kappa^2 of a chord h
    chords = np.linalg.norm(np.roll(P, -1, axis=0) - P, axis=1)
    h = chords.mean()
    kappa_max = max(a / b ** 2, b / a ** 2)
    assert np.ptp(chords) <= 2 * h ** 3 * kappa_max ** 2 / 24 + 1e-9 * h
    # the inscribed polygon's area below pi a b by O(1 / n^2)
    assert 0 < np.pi * a * b - signed_area(P) <= np.pi * a * b * (2 * np.pi / n) ** 2 * max(a / b, b / a)


def test_resampling_keeps_every_corner_and_spreads_points_by_edge_length():
    rect = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 1.0], [0.0, 1.0]])  # perimeter 8
    out = resample_polygon(rect[::-1], 16)  # clockwise in, counter-clockwise out
    assert len(out) == 16 and signed_area(out) == pytest.approx(3.0)
    for corner in rect:
        assert np.min(np.linalg.norm(out - corner, axis=1)) == 0.0
    assert point_segment_distance(out[5], rect) == pytest.approx(0.0, abs=1e-15)  # every point on an edge
    # 12 points beyond the corners, shared 4.5 : 1.5 : 4.5 : 1.5 by length; largest remainders (ties:
    # the first edges) give the edges 5, 2, 4 and 1 interior points, so pieces of 3/6, 1/3, 3/5, 1/2
    steps = np.linalg.norm(np.roll(out, -1, axis=0) - out, axis=1)
    np.testing.assert_allclose(steps, [0.5] * 6 + [1 / 3] * 3 + [0.6] * 5 + [0.5] * 2, rtol=1e-12)
    even = np.linalg.norm(np.roll(resample_polygon(SQUARE, 16), -1, axis=0) - resample_polygon(SQUARE, 16), axis=1)
    np.testing.assert_allclose(even, 0.5, rtol=1e-12)  # 16 points on a perimeter of 8, equal edges: even
    assert len(resample_polygon(rect, 2)) == 4  # never fewer points than corners


def test_distances_and_simplicity():
    assert point_segment_distance(np.array([1.0, 1.0]), SQUARE) == 1.0  # the centre: 1 to every side
    assert point_segment_distance(np.array([5.0, 6.0]), SQUARE) == pytest.approx(5.0)  # to the corner (2, 2)
    assert point_segment_distance(np.array([1.0, -0.5]), SQUARE) == pytest.approx(0.5)
    assert polygon_is_simple(SQUARE)
    assert not polygon_is_simple(np.array([[0.0, 0.0], [2.0, 2.0], [2.0, 0.0], [0.0, 2.0]]))  # a bow-tie
