"""Continuity at the knots: multiplicity, class C^(k-m), jumps, the verdict, knots.json."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _bspline_oracle import curve_derivative
from _paths import PAPER_POINTS, paper_path
from scipy.interpolate import BSpline, insert

from pathfollow.geometry.bspline import BSplinePath
from pathfollow.geometry.continuity import JUMP_RTOL, analyze_continuity, curvature_torsion


def _oracle_kappa_tau(path, u, side):
    U = list(map(float, path.knots))
    P = path.control_points.tolist()
    r1, r2, r3 = (np.array(curve_derivative(U, P, path.degree, p, u, side)) for p in (1, 2, 3))
    b = np.cross(r1, r2)
    return np.linalg.norm(b) / np.linalg.norm(r1) ** 3, b @ r3 / (b @ b)


def test_paper_k3_is_c2_with_torsion_jumps():
    path = paper_path(3)
    rep = analyze_continuity(path)
    assert [kn.value for kn in rep.knots] == [4.0, 8.0, 12.0, 16.0]
    assert [kn.multiplicity for kn in rep.knots] == [1, 1, 1, 1]
    assert rep.continuity_at_knots == [2, 2, 2, 2]
    for kn in rep.knots:
        assert kn.jumps.d2 == 0.0 and kn.jumps.curvature == 0.0
        assert kn.jumps.d3 > 1e-3 and kn.jumps.torsion > 1e-3
        # the jump is the one the literal formulas give
        _, tl = _oracle_kappa_tau(path, kn.value, "left")
        _, tr = _oracle_kappa_tau(path, kn.value, "right")
        assert kn.jumps.torsion == pytest.approx(abs(tr - tl), rel=1e-10)
        assert kn.torsion == pytest.approx((tl, tr), rel=1e-10)
    top = max(kn.jumps.torsion for kn in rep.knots)
    assert not rep.fit
    assert rep.verdict == (
        f"C2 at 4 knots: torsion jumps up to {top:.3g} — the Frenet-based controller needs "
        "C3 (degree >= 4) or a Bishop frame"
    )


def test_paper_k4_is_c3_with_continuous_torsion():
    rep = analyze_continuity(paper_path(4))
    assert [kn.value for kn in rep.knots] == [5.0, 10.0, 15.0]
    assert rep.continuity_at_knots == [3, 3, 3]
    for kn in rep.knots:
        assert kn.jumps == type(kn.jumps)(0.0, 0.0, 0.0, 0.0)
        assert kn.torsion[0] == pytest.approx(kn.torsion[1], rel=1e-9, abs=1e-12)
    assert rep.fit
    assert rep.verdict == (
        "C3 at 3 knots: curvature and torsion continuous — fit for the Frenet-based controller"
    )


def test_third_derivative_jump_equals_scipys_piecewise_constant_derivative():
    path = paper_path(3)
    d3 = path.spline.derivative(3)  # degree 0 on the knots 0, 4, ..., 20: one constant per span
    consts = d3.c[: len(d3.t) - 1]  # scipy pads c with trailing zeros
    assert consts.shape == (5, 3)
    expected = np.linalg.norm(np.diff(consts, axis=0), axis=1)
    got = [kn.jumps.d3 for kn in analyze_continuity(path).knots]
    np.testing.assert_allclose(got, expected, rtol=1e-12)


def test_quadratic_path_has_curvature_jumps():
    pts = [[0, 0, 0], [1, 0, 0.5], [2, 1, 0], [2, 2, 1], [1, 3, 0]]
    path = BSplinePath.from_control_points(pts, 2, (0.0, 3.0))
    rep = analyze_continuity(path)
    assert rep.continuity_at_knots == [1, 1]
    for kn in rep.knots:
        kl, _ = _oracle_kappa_tau(path, kn.value, "left")
        kr, _ = _oracle_kappa_tau(path, kn.value, "right")
        assert kn.jumps.curvature == pytest.approx(abs(kr - kl), rel=1e-10)
        assert kn.jumps.curvature > 1e-3
    assert rep.verdict.startswith("C1 at 2 knots: curvature jumps up to")
    assert "a Bishop frame C2 (degree >= 3)" in rep.verdict


def test_double_knot_lowers_the_class_at_that_knot_only():
    knots = [0, 0, 0, 0, 0, 5, 10, 10, 15, 20, 20, 20, 20, 20]  # degree 4, 9 points
    pts = np.vstack([PAPER_POINTS, [[0.0, 1.0, 0.0]]])
    path = BSplinePath.from_control_points(pts, 4, knots=knots)
    rep = analyze_continuity(path)
    assert [(kn.value, kn.multiplicity, kn.continuity) for kn in rep.knots] == [
        (5.0, 1, 3),
        (10.0, 2, 2),
        (15.0, 1, 3),
    ]
    jumps = {kn.value: kn.jumps for kn in rep.knots}
    assert jumps[5.0].torsion == 0.0 and jumps[15.0].torsion == 0.0
    assert jumps[10.0].d3 > 0 and jumps[10.0].torsion > 0 and jumps[10.0].d2 == 0.0
    assert rep.verdict.startswith("C2 at 1 knot, C3 at 2 knots: torsion jumps up to")
    assert "needs C3 (degree >= 5)" in rep.verdict


@pytest.mark.parametrize(
    "last", [[4.0, 0.0, 3.0], [4.0, 0.0, 2.0]], ids=["twisted", "planar-in-3d"]
)
def test_an_inserted_knot_is_reported_continuous(last):
    # A single cubic with a knot inserted is still one polynomial: the nominal class is C2
    # but every jump must be below the tolerance, i.e. reported as exactly 0. The second
    # curve lies in a plane (tau = 0 up to rounding) in 3D.
    bez_pts = np.array([[0, 0, 0], [1, 2, 0], [3, 2, 1], last], dtype=float)
    bez = BSpline(np.r_[[0.0] * 4, [1.0] * 4], bez_pts, 3)
    t, c, _ = insert(0.37, (bez.t, list(bez.c.T), 3))
    pts = np.array(c).T[: len(t) - 4]
    path = BSplinePath.from_control_points(pts, 3, knots=t)
    np.testing.assert_allclose(path(np.linspace(0, 1, 9)), bez(np.linspace(0, 1, 9)), atol=1e-14)
    rep = analyze_continuity(path)
    assert rep.continuity_at_knots == [2]
    assert rep.knots[0].jumps == type(rep.knots[0].jumps)(0.0, 0.0, 0.0, 0.0)
    assert rep.fit and rep.verdict.startswith("C2 at 1 knot: curvature and torsion continuous")
    # ...while a real jump far smaller than the path's own scale is still seen
    bumped_pts = pts.copy()
    bumped_pts[2] += [0.0, 1e-6, 1e-6]
    bumped = analyze_continuity(BSplinePath.from_control_points(bumped_pts, 3, knots=t))
    assert bumped.knots[0].jumps.d3 > 0 and bumped.knots[0].jumps.torsion > 0
    assert not bumped.fit


def test_planar_path_verdict_and_zero_torsion():
    pts = [[0, 0], [1, 2], [3, 3], [4, 1], [5, -1], [7, 0], [8, 2]]
    rep = analyze_continuity(BSplinePath.from_control_points(pts, 3, (0.0, 1.0)))
    assert all(kn.jumps.torsion == 0.0 and kn.jumps.curvature == 0.0 for kn in rep.knots)
    assert (
        rep.verdict == "C2 at 3 knots: curvature continuous — fit for the planar-frame controller"
    )
    rep2 = analyze_continuity(BSplinePath.from_control_points(pts, 2, (0.0, 1.0)))
    assert not rep2.fit and "the planar-frame controller needs C2 (degree >= 3)" in rep2.verdict


def test_torsion_undefined_where_curvature_vanishes_at_a_knot():
    # The first span is straight (4 collinear points), so at u = 1 kappa = 0 from the left
    # and from the right (C2), and the torsion is undefined there.
    pts = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0], [4, 1, 0], [5, 3, 1]]
    rep = analyze_continuity(BSplinePath.from_control_points(pts, 3, (0.0, 3.0)))
    first = rep.knots[0]
    assert first.value == 1.0 and first.jumps.torsion is None
    doc = json.loads(rep.to_json())
    assert doc["knots"][0]["jumps"]["torsion"] is None
    assert "torsion undefined at u = 1 (zero curvature)" in rep.verdict and not rep.fit


def test_knots_json_schema():
    rep = analyze_continuity(paper_path(3))
    doc = json.loads(rep.to_json())
    assert doc["degree"] == 3 and doc["verdict"] == rep.verdict
    assert doc["jump_rtol"] == JUMP_RTOL
    assert [set(kn) for kn in doc["knots"]] == [
        {"value", "multiplicity", "continuity", "jumps"}
    ] * 4
    assert all(set(kn["jumps"]) == {"d2", "d3", "curvature", "torsion"} for kn in doc["knots"])
    assert [kn["value"] for kn in doc["knots"]] == [4.0, 8.0, 12.0, 16.0]


def test_no_interior_knots():
    bez = BSplinePath.from_control_points([[0, 0, 0], [1, 2, 0], [3, 2, 1], [4, 0, 2.0]], 3)
    rep = analyze_continuity(bez)
    assert rep.knots == () and rep.fit and rep.verdict.startswith("no interior knots")


def test_curvature_torsion_numpy_matches_the_oracle_inside_spans():
    path = paper_path(3)
    u = np.array([1.3, 5.5, 9.1, 14.2, 18.8])
    kappa, tau = curvature_torsion(path, u)
    ref = np.array([_oracle_kappa_tau(path, float(x), "right") for x in u])
    np.testing.assert_allclose(kappa, ref[:, 0], rtol=1e-12)
    np.testing.assert_allclose(tau, ref[:, 1], rtol=1e-11, atol=1e-13)
