"""The Bishop frame: rotations, S' = upsilon S W, parallel transport, the Frenet relation
(theta' = -upsilon tau), knot continuity, zero curvature, initial normals (method.md §2)."""

from __future__ import annotations

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _paths import paper_path, random_path
from scipy.integrate import quad, solve_ivp

from pathfollow.cli import main
from pathfollow.errors import GeometryError, InputError
from pathfollow.geometry.bishop import CHEB_DEGREE, bishop_setup, initial_normal
from pathfollow.geometry.bspline import BSplinePath
from pathfollow.geometry.continuity import curvature_torsion
from pathfollow.geometry.defects import check_frame, frenet_defects
from pathfollow.geometry.frames import FramedPath, make_framed_path, sample_frames

E_Z = np.array([0.0, 0.0, 1.0])


def straight_and_inflection_path() -> BSplinePath:
    """A 3D cubic whose first span is straight (4 collinear points) and whose next spans
    hold a planar S-bend (an inflection) before it leaves the plane."""
    pts = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0], [4, 1, 0], [5, -1, 0], [6, 0, 0],
           [7, 1, 1], [8, 0, 2]]  # fmt: skip
    return BSplinePath.from_control_points(pts, 3, (0.0, 6.0))


PATHS = {
    "paper-k3": lambda: paper_path(3),
    "paper-k4": lambda: paper_path(4),
    "straight+inflection": straight_and_inflection_path,
}


@pytest.fixture(scope="module", params=list(PATHS))
def framed(request) -> tuple[BSplinePath, FramedPath]:
    path = PATHS[request.param]()
    return path, make_framed_path(path, "bishop")


def _interior_samples(path: BSplinePath, n: int, seed: int = 0, gap: float = 1e-3) -> np.ndarray:
    a, b = path.domain
    rng = np.random.default_rng(seed)
    u = rng.uniform(a + gap, b - gap, n)
    knots, _ = path.interior_knots
    if knots.size:
        u = u[np.min(np.abs(u[:, None] - knots[None, :]), axis=1) > gap]
    return u


def _rates_and_derivative(fp: FramedPath, u: np.ndarray, side: str = "right"):
    """(frame, d frame / du by jax.jvp), vmapped."""

    def one(v):
        return jax.jvp(lambda w: fp.frame(w, side), (v,), (jnp.ones_like(v),))

    fv, dfv = jax.jit(jax.vmap(one))(jnp.asarray(u))
    return jax.tree.map(np.asarray, fv), jax.tree.map(np.asarray, dfv)


def test_frames_are_rotations_with_the_path_tangent(framed):
    path, fp = framed
    u = np.linspace(*path.domain, 1201)
    fr = sample_frames(fp, u)
    S = fr["S"]
    np.testing.assert_allclose(np.einsum("nji,njk->nik", S, S), np.tile(np.eye(3), (u.size, 1, 1)),
                               atol=2e-15)  # fmt: skip
    np.testing.assert_allclose(np.linalg.det(S), 1.0, atol=2e-15)
    r1 = path.evaluate(u, 1, embed=True)
    np.testing.assert_allclose(fr["speed"], np.linalg.norm(r1, axis=1), rtol=1e-14)
    np.testing.assert_allclose(S[:, :, 0], r1 / fr["speed"][:, None], atol=1e-15)
    W = fr["W"]
    assert np.all(W[:, [0, 1, 2, 2], [0, 1, 2, 1]] == 0.0)  # Bishop W: no twist entry
    np.testing.assert_allclose(W, -np.transpose(W, (0, 2, 1)), atol=0)
    np.testing.assert_array_equal(W[:, 1, 0], fr["rates"][:, 0])
    np.testing.assert_array_equal(W[:, 2, 0], fr["rates"][:, 1])
    # k1 N1 + k2 N2 is the curvature vector (r' x r'') x r' / |r'|^4
    r2 = path.evaluate(u, 2, embed=True)
    kn = np.cross(np.cross(r1, r2), r1) / np.linalg.norm(r1, axis=1)[:, None] ** 4
    rebuilt = fr["rates"][:, :1] * S[:, :, 1] + fr["rates"][:, 1:] * S[:, :, 2]
    np.testing.assert_allclose(rebuilt, kn, atol=1e-13)


def test_frame_equation_by_jvp(framed):
    # S' = upsilon S W: the whole derivative, exactly what the controller's jax.jvp sees.
    path, fp = framed
    u = _interior_samples(path, 400, seed=1, gap=0.0)
    for side in ("right", "left"):
        fv, dfv = _rates_and_derivative(fp, u, side)
        model = fv.speed[:, None, None] * np.einsum("nij,njk->nik", fv.S, fv.W)
        scale = max(1.0, np.abs(model).max())
        err = np.abs(dfv.S - model).max() / scale
        assert err < 1e-11, (side, err)


def test_frame_equation_by_central_differences(framed):
    path, fp = framed
    u = _interior_samples(path, 80, seed=2)
    h = 1e-5
    n = u.size
    both = sample_frames(fp, np.concatenate([u, u + h, u - h]))  # one compilation
    fd = (both["S"][n : 2 * n] - both["S"][2 * n :]) / (2 * h)
    model = both["speed"][:n, None, None] * np.einsum("nij,njk->nik", both["S"][:n], both["W"][:n])
    err = np.abs(fd - model).max()
    assert err < 1e-8, err


def test_rotation_minimizing(framed):
    # N1' and N2' are parallel to T: the normals never turn about T (zero twist).
    path, fp = framed
    u = _interior_samples(path, 300, seed=3, gap=0.0)
    fv, dfv = _rates_and_derivative(fp, u)
    T, N2 = fv.S[:, :, 0], fv.S[:, :, 2]
    dN1, dN2 = dfv.S[:, :, 1], dfv.S[:, :, 2]
    twist = np.einsum("ni,ni->n", dN1, N2)
    assert np.abs(twist).max() < 1e-11
    for d in (dN1, dN2):
        off_t = d - np.einsum("ni,ni->n", d, T)[:, None] * T
        assert np.abs(off_t).max() < 1e-11
    # and N1' = -upsilon k1 T, N2' = -upsilon k2 T
    np.testing.assert_allclose(np.einsum("ni,ni->n", dN1, T), -fv.speed * fv.rates[:, 0],
                               atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(np.einsum("ni,ni->n", dN2, T), -fv.speed * fv.rates[:, 1],
                               atol=1e-12)  # fmt: skip


def _frenet_nb(path: BSplinePath, u: np.ndarray, side: str = "right"):
    r1 = path.evaluate(u, 1, side=side)
    r2 = path.evaluate(u, 2, side=side)
    b = np.cross(r1, r2)
    b /= np.linalg.norm(b, axis=1)[:, None]
    t = r1 / np.linalg.norm(r1, axis=1)[:, None]
    return np.cross(b, t), b


@pytest.mark.parametrize("degree", [3, 4])
def test_angle_to_frenet_integrates_minus_torsion(degree):
    # N1 = cos(theta) N + sin(theta) B with theta' = -upsilon tau (eq. 3: sign of the W
    # of method.md §2), so theta(u) - theta(a) = -int_a^u tau ds, by quadrature per span.
    path = paper_path(degree)
    fp = make_framed_path(path, "bishop")
    breaks = path.breaks
    u = np.sort(np.concatenate([np.linspace(0, 20, 81), breaks]))
    fr = sample_frames(fp, u)
    N, B = _frenet_nb(path, u)
    N1 = fr["S"][:, :, 1]
    theta = np.unwrap(np.arctan2(np.einsum("ni,ni->n", N1, B), np.einsum("ni,ni->n", N1, N)))

    def tau_ds(v: float) -> float:
        _, tau = curvature_torsion(path, np.array([v]))
        return float(tau[0] * np.linalg.norm(path.evaluate(v, 1)))

    # The integrand jumps at the knots of a C2 path: integrate span by span.
    cumulative = np.zeros(u.size)
    for i in range(1, u.size):
        lo, hi = u[i - 1], u[i]
        cumulative[i] = cumulative[i - 1] + quad(tau_ds, lo, hi, epsabs=1e-14, epsrel=1e-13)[0]
    err = np.abs((theta - theta[0]) + cumulative).max()
    assert err < 1e-11, err  # measured ~5e-15 (angle) and ~2e-14 (ODE)
    assert np.ptp(theta) > 0.5  # the test has teeth: the frames really rotate apart
    kappa, _ = curvature_torsion(path, u)
    np.testing.assert_allclose(fr["rates"][:, 0], kappa * np.cos(theta), atol=1e-12)
    np.testing.assert_allclose(fr["rates"][:, 1], -kappa * np.sin(theta), atol=1e-12)


def test_matches_an_independent_ode_solution(framed):
    # N1' = -T <T', N1> integrated by DOP853 span by span from the numpy path: a different
    # method than the set-up's Chebyshev collocation.
    path, fp = framed

    def rhs(v: float, y: np.ndarray) -> np.ndarray:
        r1 = path.evaluate(v, 1, embed=True)
        r2 = path.evaluate(v, 2, embed=True)
        sp = np.linalg.norm(r1)
        t = r1 / sp
        dt = np.cross(np.cross(r1, r2), r1) / sp**3
        return -t * np.dot(dt, y)

    # Step from point to point (the knots among them, so no step straddles one) and read
    # each solution at a step's end, not from the dense-output interpolant.
    grid = np.unique(np.concatenate([np.linspace(*path.domain, 41), path.breaks]))
    y = initial_normal(path)
    expected = [y]
    for lo, hi in itertools.pairwise(grid):
        sol = solve_ivp(rhs, (lo, hi), y, method="DOP853", rtol=1e-13, atol=1e-15)
        assert sol.success
        y = sol.y[:, -1]
        expected.append(y)
    checks = grid
    fr = sample_frames(fp, np.array(checks))
    err = np.abs(fr["S"][:, :, 1] - np.array(expected)).max()
    assert err < 1e-11, err  # measured ~5e-15 (angle) and ~2e-14 (ODE)


@pytest.mark.slow
def test_continuous_at_the_knots_of_a_c2_path_where_frenet_jumps():
    path = paper_path(3)
    knots, _ = path.interior_knots
    fp = make_framed_path(path, "bishop")
    left = sample_frames(fp, knots, side="left")
    right = sample_frames(fp, knots, side="right")
    np.testing.assert_allclose(left["S"], right["S"], atol=1e-10)
    np.testing.assert_allclose(left["W"], right["W"], atol=1e-10)  # r'' is continuous
    assert np.abs(left["W"]).max() > 0.05
    frenet = make_framed_path(path, "frenet")
    fl, fr_ = sample_frames(frenet, knots, side="left"), sample_frames(frenet, knots, "right")
    jumps = np.abs(fl["W"] - fr_["W"]).max(axis=(1, 2))
    assert np.all(jumps > 0.1), jumps  # the torsion entry jumps at every knot
    # the Bishop rate of change is still discontinuous there (r''' jumps): sanity that the
    # one-sided evaluation does pick different spans
    _, dl = _rates_and_derivative(fp, knots, "left")
    _, dr = _rates_and_derivative(fp, knots, "right")
    assert np.all(np.abs(dl.W - dr.W).max(axis=(1, 2)) > 1e-3)


def test_zero_curvature_is_fine():
    path = straight_and_inflection_path()
    defects = frenet_defects(path)
    assert len(defects) >= 2  # the straight span and the inflection
    with pytest.raises(GeometryError):
        check_frame(path, "frenet")
    check_frame(path, "bishop")
    fp = make_framed_path(path, "bishop")
    fr = sample_frames(fp, np.linspace(0.0, 1.0, 51))  # the straight first span
    assert np.all(np.isfinite(fr["S"]))
    np.testing.assert_allclose(fr["rates"], 0.0, atol=1e-15)
    np.testing.assert_allclose(fr["S"], np.tile(fr["S"][0], (51, 1, 1)), atol=1e-14)
    np.testing.assert_allclose(fr["S"][0], np.eye(3), atol=1e-15)  # default: N1 = e_z x e_x
    # k1 changes sign smoothly through the planar S-bend (Frenet's N would flip there).
    u = np.linspace(1.0, 3.0, 401)
    k1 = sample_frames(fp, u)["rates"][:, 0]
    assert k1.min() < -0.1 and k1.max() > 0.1 and np.abs(np.diff(k1)).max() < 0.05


def test_planar_path_default_is_the_planar_frame():
    pts = [[0, 0], [1, 2], [3, 3], [4, 1], [5, -1], [7, 0], [8, 2]]
    path = BSplinePath.from_control_points(pts, 3, (0.0, 1.0), height=0.3)
    u = np.linspace(0, 1, 301)
    b = sample_frames(make_framed_path(path, "bishop"), u)
    p = sample_frames(make_framed_path(path, "planar"), u)
    np.testing.assert_allclose(b["S"], p["S"], atol=1e-13)
    np.testing.assert_allclose(b["rates"][:, 0], p["rates"][:, 0], rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(b["rates"][:, 1], 0.0, atol=1e-13)


def test_user_normal_is_honoured():
    path = paper_path(3)
    t0 = path.evaluate(0.0, 1)
    t0 /= np.linalg.norm(t0)
    for normal in ([0.3, -1.0, 2.0], [0.0, 1.0, 0.0], [5.0, 0.0, 0.0]):
        fp = make_framed_path(path, "bishop", normal)
        S = sample_frames(fp, np.array([0.0]))["S"][0]
        n = np.asarray(normal)
        want = n - np.dot(n, t0) * t0
        np.testing.assert_allclose(S[:, 1], want / np.linalg.norm(want), atol=1e-15)
    # A different start normal rotates the whole frame by a constant angle about T.
    u = np.linspace(0, 20, 41)
    s1 = sample_frames(make_framed_path(path, "bishop", [0, 0, 1]), u)["S"]
    s2 = sample_frames(make_framed_path(path, "bishop"), u)["S"]
    cos = np.einsum("ni,ni->n", s1[:, :, 1], s2[:, :, 1])
    sin = np.einsum("ni,ni->n", s1[:, :, 1], s2[:, :, 2])
    ang = np.arctan2(sin, cos)
    assert np.ptp(ang) < 1e-12
    assert ang[0] == pytest.approx(np.pi / 2, abs=1e-14)  # N1 = the default N2


@pytest.mark.parametrize(
    "normal",
    [
        [1.0, 0.0, -1.0],
        [1e-9, 0.0, -1e-9],
        [0.0, 0.0, 0.0],
        [np.nan, 0, 1],
        [np.inf, 0, 1],
        [0.0, 1.0],
        "up",
        [[0, 1, 0]],
    ],
)
def test_bad_normals_are_input_errors(normal):
    # the paper path starts along T(0) = (1, 0, -1)/sqrt(2)
    with pytest.raises(InputError) as err:
        make_framed_path(paper_path(3), "bishop", normal)
    assert err.value.field == "path.bishop_normal"
    assert not isinstance(err.value, GeometryError)


def test_default_normal_is_deterministic():
    path = paper_path(4)
    e1 = np.asarray(bishop_setup(path))
    e2 = np.asarray(bishop_setup(paper_path(4)))
    np.testing.assert_array_equal(e1, e2)
    assert e1.shape[1:] == (CHEB_DEGREE + 2, 3)
    u = np.linspace(0, 20, 101)
    f1 = sample_frames(make_framed_path(path, "bishop"), u)
    f2 = sample_frames(make_framed_path(paper_path(4), "bishop"), u)
    for key in f1:
        np.testing.assert_array_equal(f1[key], f2[key])
    # documented default: N1(a) = unit(e_z x T(a)), so N2(a) leans towards e_z
    t0 = f1["S"][0, :, 0]
    n1 = np.cross(E_Z, t0)
    np.testing.assert_allclose(f1["S"][0, :, 1], n1 / np.linalg.norm(n1), atol=1e-15)
    assert f1["S"][0, 2, 2] > 0


def test_vertical_start_uses_e_x():
    path = BSplinePath.from_control_points([[0, 0, 0], [0, 0, 1], [1, 0, 2], [1, 1, 3]], 3)
    S = sample_frames(make_framed_path(path, "bishop"), np.array([0.0]))["S"][0]
    np.testing.assert_allclose(S[:, 0], E_Z, atol=1e-15)
    np.testing.assert_allclose(S[:, 1], [0.0, -1.0, 0.0], atol=1e-15)  # e_x x e_z
    np.testing.assert_allclose(S[:, 2], [1.0, 0.0, 0.0], atol=1e-15)


def test_vanishing_tangent_is_a_geometry_error():
    # a triple control point of a cubic: r' = 0 where the curve passes through it
    pts = [[0, 0, 0], [1, 0, 0], [2, 1, 0], [2, 1, 0], [2, 1, 0], [3, 0, 1], [4, 0, 0]]
    path = BSplinePath.from_control_points(pts, 3, (0.0, 4.0))
    with pytest.raises(GeometryError) as err:
        make_framed_path(path, "bishop")
    assert err.value.field == "path.control_points"


def test_a_corner_turns_the_frame_by_the_minimal_rotation():
    # a triple interior knot of a cubic: C0, the tangent jumps at u = 1
    pts = [[0, 0, 0], [1, 0, 0], [2, 0, 0.3], [3, 0, 0], [3, 1, 0], [3, 2, 1], [3, 3, 0]]
    path = BSplinePath.from_control_points(pts, 3, knots=[0, 0, 0, 0, 1, 1, 1, 2, 2, 2, 2])
    fp = make_framed_path(path, "bishop")
    one = np.array([1.0])
    sm, sp = sample_frames(fp, one, "left")["S"][0], sample_frames(fp, one, "right")["S"][0]
    tm, tp = sm[:, 0], sp[:, 0]
    assert np.dot(tm, tp) < 0.9  # a real corner
    axis = np.cross(tm, tp)
    axis /= np.linalg.norm(axis)
    r = sp @ sm.T  # the rotation taking the left frame to the right one
    np.testing.assert_allclose(r @ axis, axis, atol=1e-14)  # ... is about T- x T+
    np.testing.assert_allclose(r @ tm, tp, atol=1e-14)


def test_jit_jvp_and_extrapolation():
    path = paper_path(3)
    fp = make_framed_path(path, "bishop")
    f = jax.jit(lambda v: fp.frame(v))
    for v in (-1e-3, 20.0 + 1e-3):
        fv = f(jnp.asarray(v))
        S = np.asarray(fv.S)
        np.testing.assert_allclose(S.T @ S, np.eye(3), atol=2e-15)
    # a second-order jvp (the controller differentiates laws containing W) is finite
    g = jax.jit(
        lambda v: jax.jvp(
            lambda w: jax.jvp(lambda x: fp.frame(x).W, (w,), (1.0,))[1], (v,), (1.0,)
        )[1]
    )
    assert np.all(np.isfinite(np.asarray(g(jnp.asarray(7.3)))))


@pytest.mark.parametrize("seed", range(6))
def test_random_paths_of_any_degree(seed):
    # degrees 1-5, 2D and 3D, repeated knots (C0 corners included): set-up succeeds and
    # S' = upsilon S W holds to ~1e-11 of the rate's size (the worst place is a piece end,
    # where the Chebyshev derivative amplifies rounding most).
    rng = np.random.default_rng(100 + seed)
    path = random_path(rng, 1 + seed % 5, dim=2 + seed % 2)
    fp = make_framed_path(path, "bishop")
    u = np.linspace(*path.domain, 1001)
    fv, dfv = _rates_and_derivative(fp, u)
    model = fv.speed[:, None, None] * np.einsum("nij,njk->nik", fv.S, fv.W)
    scale = np.maximum(1.0, np.abs(model).max(axis=(1, 2)))
    err = (np.abs(dfv.S - model).max(axis=(1, 2)) / scale).max()
    assert err < 5e-11, err
    np.testing.assert_allclose(np.einsum("nji,njk->nik", fv.S, fv.S),
                               np.tile(np.eye(3), (u.size, 1, 1)), atol=2e-15)  # fmt: skip


def test_cli_writes_the_bishop_frame_and_rates(tmp_path, capsys):
    out = tmp_path / "g"
    with pytest.raises(SystemExit) as exc:
        main(["path", "paper-k3", "--frame", "bishop", "--samples", "101", "--out", str(out)])
    assert exc.value.code == 0, capsys.readouterr().err
    lines = (out / "geometry.csv").read_text().splitlines()
    assert "frame bishop" in lines[0] and "curvature = k1, torsion = k2" in lines[0]
    assert "N = N1, B = N2" in lines[0]
    names = lines[1].split(",")
    table = np.array([[float(x) for x in row.split(",")] for row in lines[2:]])
    col = {n: table[:, i] for i, n in enumerate(names)}
    fr = sample_frames(make_framed_path(paper_path(3), "bishop"), col["u"])
    np.testing.assert_allclose(col["curvature"], fr["rates"][:, 0], atol=1e-14)
    np.testing.assert_allclose(col["torsion"], fr["rates"][:, 1], atol=1e-14)
    for j, axis in enumerate("TNB"):
        got = np.stack([col[f"{axis}{c}"] for c in "xyz"], axis=1)
        np.testing.assert_allclose(got, fr["S"][:, :, j], atol=1e-14)


def test_cli_rejects_a_bad_normal_before_writing(tmp_path, capsys):
    scenario = tmp_path / "s.toml"
    scenario.write_text(
        "[path]\ncontrol_points = [[0, 0, 0], [1, 0, 0], [2, 1, 0], [3, 0, 1]]\n"
        'frame = "bishop"\nbishop_normal = [2, 0, 0]\n'
    )
    out = tmp_path / "never"
    with pytest.raises(SystemExit) as exc:
        main(["path", str(scenario), "--out", str(out)])
    assert exc.value.code == 2
    assert "path.bishop_normal" in capsys.readouterr().err
    assert not out.exists()
