"""Where frames are undefined: zero curvature (Frenet) and zero speed (every frame)."""

from __future__ import annotations

import numpy as np
import pytest
from _paths import paper_path
from numpy.polynomial import Polynomial

from pathfollow.errors import GeometryError, InputError
from pathfollow.geometry.bspline import BSplinePath
from pathfollow.geometry.defects import check_frame, frenet_defects, zero_speed_points

BEZIER = np.array([[0.0, 0.0], [1.0, 2.5], [3.0, -1.0], [4.5, 0.5]])


def _bezier_inflections(P):
    """Roots in (0, 1) of x'y'' - y'x'' of a cubic Bezier, from the Bernstein form."""
    t = Polynomial([0, 1])
    b = [(1 - t) ** 3, 3 * t * (1 - t) ** 2, 3 * t**2 * (1 - t), t**3]
    x = sum(bi * p for bi, p in zip(b, P[:, 0], strict=True))
    y = sum(bi * p for bi, p in zip(b, P[:, 1], strict=True))
    cross = x.deriv() * y.deriv(2) - y.deriv() * x.deriv(2)
    roots = cross.roots()
    return sorted(r.real for r in roots if abs(r.imag) < 1e-12 and 0 < r.real < 1)


@pytest.mark.parametrize("dim", [2, 3])
def test_inflection_of_a_cubic_bezier(dim):
    expected = _bezier_inflections(BEZIER)
    assert len(expected) == 1 and abs(expected[0] - 0.5) > 0.02  # not at a symmetric spot
    pts = BEZIER if dim == 2 else np.column_stack([BEZIER, np.zeros(4)])
    a, b = 2.0, 5.0
    path = BSplinePath.from_control_points(pts, 3, (a, b))
    found = frenet_defects(path)
    assert len(found) == 1
    assert found[0].u == pytest.approx(a + (b - a) * expected[0], abs=1e-10)
    assert found[0].ratio < 1e-8


def test_paper_paths_have_no_defects():
    for k in (3, 4):
        path = paper_path(k)
        assert frenet_defects(path) == []
        assert zero_speed_points(path) == []
        check_frame(path, "frenet")


def test_straight_piece_is_one_defect_and_frenet_is_refused():
    pts = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0], [4, 1, 0], [5, 3, 1]]
    path = BSplinePath.from_control_points(pts, 3, (0.0, 3.0))
    found = frenet_defects(path)
    assert len(found) == 1 and found[0].u == 0.0  # one stretch, reported where it starts
    with pytest.raises(GeometryError) as err:
        check_frame(path, "frenet")
    assert err.value.field == "path.frame"
    assert 'use frame = "bishop"' in str(err.value)
    assert "planar" not in str(err.value)  # a 3D path gets no planar suggestion
    check_frame(path, "bishop")  # r' never vanishes: fine for the Bishop frame


def test_straight_spans_of_a_quadratic_are_reported_at_their_start():
    # degree 2: a span is straight where its 3 control points are collinear
    pts = [(0, 0), (1, 2), (3, 3), (4, 1), (5, -1), (7, 0), (8, 2), (9, 4)]
    path = BSplinePath.from_control_points(pts, 2, (0.0, 1.0))
    assert [d.u for d in frenet_defects(path)] == [pytest.approx(1 / 3), pytest.approx(5 / 6)]


def test_planar_s_curve_frenet_vs_planar():
    path = BSplinePath.from_control_points(BEZIER, 3, (0.0, 1.0))
    with pytest.raises(GeometryError) as err:
        check_frame(path, "frenet")
    u0 = _bezier_inflections(BEZIER)[0]
    assert str(err.value) == (
        f"path.frame: the Frenet frame is undefined at u = {u0:.6g} (zero curvature: "
        'straight piece or inflection); use frame = "bishop" (or "planar" for a 2D path)'
    )
    check_frame(path, "planar")


@pytest.mark.parametrize("kind", ["frenet", "planar", "bishop"])
def test_repeated_control_points_stop_every_frame(kind):
    # three coincident points: r'(u) = 0 at the knot u = 1 between the two straight spans
    pts = [[0, 0], [1, 1], [1, 1], [1, 1], [4, 1], [5, 3]]
    path = BSplinePath.from_control_points(pts, 3, (0.0, 3.0))
    assert zero_speed_points(path) == [pytest.approx(1.0, abs=1e-9)]
    with pytest.raises(GeometryError) as err:
        check_frame(path, kind)
    assert err.value.field == "path.control_points"
    assert str(err.value).startswith("path.control_points: r'(u) vanishes at u = 1 ")
    assert "(repeated consecutive control points?)" in str(err.value)


def test_zero_speed_at_the_start():
    path = BSplinePath.from_control_points([[0, 0, 0], [0, 0, 0], [1, 0, 1], [3, 1, 0]], 3)
    assert zero_speed_points(path) == [0.0]
    assert any(np.isnan(d.ratio) for d in frenet_defects(path))


def test_inflection_exactly_at_a_knot_is_reported_once():
    pts = [(0, 0), (1, 1), (2, 0), (3, -1), (4, 0)]  # point-symmetric about (2, 0) = r(2)
    path = BSplinePath.from_control_points(pts, 3, (0.0, 4.0))
    found = frenet_defects(path)
    assert [round(d.u, 9) for d in found] == [2.0]


def test_frame_kind_is_validated():
    path = paper_path(3)
    with pytest.raises(InputError, match=r"path\.frame: must be one of"):
        check_frame(path, "frenett")
    with pytest.raises(InputError, match="'planar' needs 2D control points"):
        check_frame(path, "planar")


def test_a_remembered_check_is_per_path_and_frame():
    """A sweep's variants reuse the first check of their path; a frame found defined on one
    path says nothing of another frame, or of the same points at another degree."""
    pts = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [3.0, 1.0, 0.5], [4.0, 3.0, 1.0]]
    path = BSplinePath.from_control_points(pts, 3, (0.0, 1.0))
    check_frame(path, "bishop")
    check_frame(path, "bishop")
    with pytest.raises(GeometryError, match="zero curvature"):
        check_frame(path, "frenet")
    curved = [[0.0, 0.0, 0.0], [1.0, 0.5, 0.0], [2.0, 0.0, 0.4], [3.0, 1.0, 0.5], [4.0, 3.0, 1.0]]
    check_frame(BSplinePath.from_control_points(curved, 3, (0.0, 1.0)), "frenet")
    with pytest.raises(GeometryError, match="zero curvature"):
        check_frame(BSplinePath.from_control_points(pts, 3, (0.0, 1.0)), "frenet")
