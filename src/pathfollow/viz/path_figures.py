"""Figures of a path alone: its shape, its moving frame, its curvature and torsion.

The equivalents of the paper's Fig. 3 (B-splines of degree 2-5 on one control polygon and
their curvature), Fig. 5b/10b (the frame along the path) and Fig. 8/11 (curvature and
torsion with the knots marked). Every function takes the data and an output path, writes
the PNG atomically (:func:`pathfollow.viz.style.save_figure`) and returns the path.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.lines import Line2D

from pathfollow.geometry.arclength import ArcLength
from pathfollow.geometry.bspline import BSplinePath
from pathfollow.geometry.continuity import (
    ContinuityReport,
    analyze_continuity,
    characteristic_length,
    curvature_torsion,
)
from pathfollow.viz.style import (
    DEGREE_COLORS,
    FRAME_COLORS,
    KNOT_LINE_STYLE,
    PATH_COLOR,
    POLYGON_STYLE,
    frame_axis_names,
    new_figure,
    save_figure,
)

__all__ = [
    "ORDERS_POLYGON",
    "curvature_torsion_figure",
    "frames_figure",
    "orders_figure",
    "path_figure",
]

#: The 2D control polygon of the Fig. 3 equivalent: two bends of opposite sense, so the
#: splines have an inflection (zero curvature) and visibly different corner cutting.
ORDERS_POLYGON: np.ndarray = np.array(
    [
        [0.0, 0.0],
        [1.0, 2.2],
        [3.0, 3.0],
        [4.2, 1.2],
        [5.0, -0.6],
        [6.8, -0.8],
        [8.0, 1.0],
        [7.6, 3.2],
        [9.6, 3.8],
    ]
)

_UNIT = "m"


def _span_samples(path: BSplinePath, per_span: int = 160) -> list[np.ndarray]:
    """Parameter grids, one per knot span, ends included.

    Each span is drawn on its own and evaluated with its own one-sided limits at both ends
    (see :func:`_eval_span`), so discontinuities at knots stay visible instead of bridged.
    """
    br = path.breaks
    return [np.linspace(lo, hi, per_span + 1) for lo, hi in itertools.pairwise(br)]


def _eval_span(path: BSplinePath, u: np.ndarray, nu: int = 0) -> np.ndarray:
    # Interior points: either side; the first point is the span's start (right limit).
    out = path.evaluate(u, nu, side="left")
    out[0] = path.evaluate(u[0], nu, side="right")
    return out


def _curvature_span(path: BSplinePath, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    kl, tl = curvature_torsion(path, u, side="left")
    kr, tr = curvature_torsion(path, u[:1], side="right")
    kl[0], tl[0] = kr[0], tr[0]
    return kl, tl


def _set_3d_box(ax: Any, pts: np.ndarray, pad: float = 0.06) -> None:
    """Equal scale on x, y, z: limits around ``pts`` (M, 3) and a matching box aspect."""
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = hi - lo
    # A flat coordinate still gets some height, or the box collapses to a sheet.
    span = np.maximum(span, 0.15 * span.max())
    mid = 0.5 * (lo + hi)
    lo, hi = mid - 0.5 * span * (1 + 2 * pad), mid + 0.5 * span * (1 + 2 * pad)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(hi - lo), zoom=1.15)


def _label_axes(ax: Any, dim: int) -> None:
    ax.set_xlabel(f"x [{_UNIT}]")
    ax.set_ylabel(f"y [{_UNIT}]")
    if dim == 3:
        ax.set_zlabel(f"z [{_UNIT}]")
    else:
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, lw=0.4, alpha=0.5)


def _new_axes(dim: int, pts: np.ndarray) -> tuple[Any, Any]:
    """Figure and axes; a 2D figure takes roughly the shape of the data ``pts`` (M, 2)."""
    if dim == 3:
        fig = new_figure(9.0, 6.2)
        ax = fig.add_subplot(projection="3d")
        ax.view_init(elev=24, azim=-58)
        return fig, ax
    extent = np.ptp(pts[:, :2], axis=0)
    aspect = float(np.clip(extent[1] / max(extent[0], 1e-12), 0.5, 1.1))
    fig = new_figure(9.0, 1.2 + 7.8 * aspect)
    return fig, fig.add_subplot()


def _coords(path: BSplinePath, pts: np.ndarray) -> list[np.ndarray]:
    return [pts[..., i] for i in range(path.dim)]


#: Control points up to which path_figure names each control point and knot.
_MAX_LABELLED = 30


def path_figure(
    path: BSplinePath,
    out: str | os.PathLike[str],
    title: str | None = None,
    waypoints: np.ndarray | None = None,
) -> Path:
    """The path with its control polygon, its knots and its ends.

    Parameters
    ----------
    path
        The B-spline path (2D or 3D).
    out
        PNG file to write.
    title
        Figure title; default states degree, number of control points and length.
    waypoints
        Shape (N, n): the waypoints the path was fitted to, drawn over it.

    Returns
    -------
    pathlib.Path
    """
    dim = path.dim
    a, b = path.domain
    u = np.linspace(a, b, 1500)
    r = path.evaluate(u)
    pts = path.control_points
    fig, ax = _new_axes(dim, np.vstack([r, pts]))
    ax.plot(*_coords(path, r), color=PATH_COLOR, lw=2.0, label="path r(u)")
    ax.plot(*_coords(path, pts), **POLYGON_STYLE, label="control polygon")
    ax.scatter(*_coords(path, pts), color="k", s=18, zorder=5, label="control points $P_i$")
    size = characteristic_length(path)
    # A fitted path has dozens of control points and knots: their labels would hide it.
    labelled = len(pts) <= _MAX_LABELLED
    for i, p in enumerate(pts if labelled else ()):
        ax.text(*(p + 0.015 * size), f"$P_{{{i}}}$", fontsize=8, color="0.15")
    if waypoints is not None:
        wp = np.asarray(waypoints, dtype=float)
        # A recording's hundreds of samples: small dots, which leave the path visible.
        many = len(wp) > 60
        ax.scatter(
            *_coords(path, wp),
            marker="." if many else "x",
            color="tab:orange",
            s=8 if many else 40,
            alpha=0.8 if many else 1.0,
            lw=0.0 if many else 1.2,
            zorder=8,
            label=f"waypoints ({len(wp)})",
        )
    knots, _ = path.interior_knots
    if knots.size and not labelled:
        ax.scatter(
            *_coords(path, path.evaluate(knots)),
            facecolor="white",
            edgecolor=PATH_COLOR,
            s=14,
            lw=1.0,
            zorder=6,
            label=f"knots r(u_j) ({knots.size})",
        )
    elif knots.size:
        rk = path.evaluate(knots)
        ax.scatter(
            *_coords(path, rk),
            facecolor="white",
            edgecolor=PATH_COLOR,
            s=48,
            lw=1.5,
            zorder=6,
            label="knots r(u_j)",
        )
        for uk, p in zip(knots, rk, strict=True):
            if dim == 3:
                ax.text(*(p - 0.035 * size), f"u={uk:.4g}", fontsize=7.5, color=PATH_COLOR)
            else:
                ax.annotate(
                    f"u={uk:.4g}",
                    p,
                    xytext=(6, -12),
                    textcoords="offset points",
                    fontsize=7.5,
                    color=PATH_COLOR,
                )
    ends = path.evaluate(np.array([a, b]))
    ax.scatter(
        *_coords(path, ends[:1]),
        marker="^",
        color="tab:green",
        s=60,
        zorder=7,
        label=f"start, u = {a:g}",
    )
    ax.scatter(
        *_coords(path, ends[1:]),
        marker="s",
        color="tab:red",
        s=50,
        zorder=7,
        label=f"end, u = {b:g}",
    )
    if dim == 3:
        _set_3d_box(ax, np.vstack([r, pts]))
    _label_axes(ax, dim)
    length = ArcLength(path).length
    ax.set_title(
        title
        or f"{'Rational B-spline' if path.rational else 'B-spline'} path: degree {path.degree}, "
        f"{len(pts)} control points, "
        f"u in [{a:g}, {b:g}], length {length:.4g} {_UNIT}",
        fontsize=10,
    )
    ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    return save_figure(fig, out)


def frames_figure(
    path: BSplinePath,
    u: np.ndarray,
    S: np.ndarray,
    out: str | os.PathLike[str],
    kind: str = "frenet",
    stations: int = 20,
    title: str | None = None,
) -> Path:
    """The moving frame drawn along the path (paper Fig. 5b, 10b).

    Parameters
    ----------
    path
        The B-spline path.
    u
        Sample parameters, shape (N,), increasing.
    S
        Frames at ``u``, shape (N, 3, 3), columns T, N, B (Bishop: T, N1, N2).
    out
        PNG file to write.
    kind
        ``"frenet"``, ``"planar"`` or ``"bishop"`` (legend names).
    stations
        Number of frames drawn, equally spaced in arc length.
    title
        Figure title.

    Returns
    -------
    pathlib.Path
    """
    u = np.asarray(u, dtype=float)
    S = np.asarray(S, dtype=float)
    arc = ArcLength(path)
    s_st = np.linspace(0.0, arc.length, stations)
    idx = np.unique(np.clip(np.searchsorted(u, arc.inverse(s_st)), 0, u.size - 1))
    names = frame_axis_names(kind)
    dim = path.dim
    r = path.evaluate(np.linspace(*path.domain, 1500), embed=True)
    fig, ax = _new_axes(dim, r)
    ro = path.evaluate(u[idx], embed=True)
    length = 0.07 * characteristic_length(path)
    ax.plot(*_coords(path, r), color="0.45", lw=1.3, label="path")
    handles = [Line2D([], [], color="0.45", lw=1.3, label="path r(u)")]
    for j, color in enumerate(FRAME_COLORS):
        vec = S[idx, :, j]
        if dim == 3:
            ax.quiver(
                *ro.T,
                *vec.T,
                length=length,
                normalize=True,
                color=color,
                lw=1.3,
                arrow_length_ratio=0.25,
            )
        elif j < 2:
            ax.quiver(
                ro[:, 0],
                ro[:, 1],
                vec[:, 0] * length,
                vec[:, 1] * length,
                color=color,
                angles="xy",
                scale_units="xy",
                scale=1,
                width=0.004,
            )
        else:
            ax.scatter(ro[:, 0], ro[:, 1], s=14, color=color, zorder=5)
        label = names[j] if dim == 3 or j < 2 else f"{names[j]} = e_z (out of the page)"
        handles.append(Line2D([], [], color=color, lw=2.2, label=label))
    if dim == 3:
        ends = np.vstack(
            [r, ro + length * S[idx, :, 0], ro + length * S[idx, :, 1], ro + length * S[idx, :, 2]]
        )
        _set_3d_box(ax, ends)
    else:
        ax.margins(0.08)
    _label_axes(ax, dim)
    label = {"frenet": "Serret-Frenet", "planar": "Planar", "bishop": "Bishop"}.get(kind, kind)
    ax.set_title(
        title or f"{label} frame along the path ({len(idx)} stations, equal arc length)",
        fontsize=10,
    )
    ax.legend(handles=handles, loc="upper left", fontsize=8, framealpha=0.9)
    return save_figure(fig, out)


def _mark_knots(ax: Axes, knots: np.ndarray, label: bool = True) -> None:
    for i, uk in enumerate(knots):
        ax.axvline(uk, **KNOT_LINE_STYLE, label="knots" if (label and i == 0) else None)


def _robust_ylim(ax: Axes, values: Sequence[np.ndarray]) -> bool:
    """Clip the y range where a few samples explode (torsion near zero curvature)."""
    y = np.concatenate([v[np.isfinite(v)] for v in values])
    if y.size == 0:
        return False
    lo, hi = np.percentile(y, [1, 99])
    full_lo, full_hi = y.min(), y.max()
    pad = 0.15 * max(hi - lo, 1e-12)
    if full_hi - full_lo > 4 * (hi - lo + 2 * pad) and hi > lo:
        ax.set_ylim(lo - pad, hi + pad)
        return True
    return False


def curvature_torsion_figure(
    path: BSplinePath,
    out: str | os.PathLike[str],
    report: ContinuityReport | None = None,
    title: str | None = None,
) -> Path:
    """Curvature and torsion against u with the knots marked (paper Fig. 8, 11).

    Each knot span is drawn on its own, with exact one-sided limits at its ends, so a jump
    at a knot shows as a break in the line (open circle: left limit, dot: right limit).
    A planar path shows its signed curvature only (tau = 0).

    Parameters
    ----------
    path
        The B-spline path.
    out
        PNG file to write.
    report
        Continuity analysis (default: computed); its verdict is printed under the plots.
    title
        Figure title.

    Returns
    -------
    pathlib.Path
    """
    report = report or analyze_continuity(path)
    knots, _ = path.interior_knots
    planar = path.dim == 2
    fig = new_figure(9.0, 4.2 if planar else 6.6)
    axes = [fig.add_subplot(1, 1, 1)] if planar else list(fig.subplots(2, 1, sharex=True))
    spans = [(u, *_curvature_span(path, u)) for u in _span_samples(path)]
    quantities = [("curvature", 1, "κ")] if planar else [("curvature", 1, "κ"), ("torsion", 2, "τ")]
    for ax, (name, col, sym) in zip(axes, quantities, strict=True):
        color = "tab:blue" if col == 1 else "tab:red"
        for i, sp in enumerate(spans):
            ax.plot(
                sp[0],
                sp[col],
                color=color,
                lw=1.6,
                label=("signed " if planar else "") + f"{name} {sym}(u)" if i == 0 else None,
            )
        for kn in report.knots:
            left, right = getattr(kn, name)
            jump = getattr(kn.jumps, name)
            if jump:
                ax.plot([kn.value], [left], "o", mfc="white", mec=color, ms=5, zorder=5)
                ax.plot([kn.value], [right], "o", color=color, ms=4, zorder=5)
        _mark_knots(ax, knots)
        ax.axhline(0.0, color="0.7", lw=0.6, zorder=0)
        clipped = _robust_ylim(ax, [sp[col] for sp in spans])
        ax.set_ylabel(f"{('signed ' if planar else '')}{name} {sym} [1/{_UNIT}]")
        ax.grid(True, lw=0.4, alpha=0.5)
        if clipped:
            ax.text(
                0.99,
                0.02,
                "y range clipped (near-zero curvature)",
                transform=ax.transAxes,
                ha="right",
                va="bottom",
                fontsize=7,
                color="0.35",
            )
        handles, _ = ax.get_legend_handles_labels()
        if any(getattr(kn.jumps, name) for kn in report.knots):
            handles += [
                Line2D([], [], ls="", marker="o", mfc="white", mec=color, label="left limit"),
                Line2D([], [], ls="", marker="o", color=color, ms=4, label="right limit"),
            ]
        ax.legend(handles=handles, loc="upper right", fontsize=8, framealpha=0.9)
    a, b = path.domain
    axes[-1].set_xlabel("path parameter u")
    axes[-1].set_xlim(a, b)
    arc = ArcLength(path)

    def to_s(x: np.ndarray) -> np.ndarray:
        return arc(np.clip(x, a, b))

    def to_u(s: np.ndarray) -> np.ndarray:
        return arc.inverse(np.clip(s, 0.0, arc.length))

    top = axes[0].secondary_xaxis("top", functions=(to_s, to_u))
    top.set_xlabel(f"arc length s [{_UNIT}]", fontsize=8)
    top.tick_params(labelsize=7)
    for uk in knots:
        axes[0].annotate(
            f"{uk:.4g}",
            (uk, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(2, -10),
            textcoords="offset points",
            fontsize=7,
            color="0.4",
        )
    what = "Signed curvature" if planar else "Curvature and torsion"
    fig.suptitle(title or f"{what}, degree {path.degree} path (knots dotted)", fontsize=10)
    fig.text(
        0.5, 0.005, report.verdict, ha="center", va="bottom", fontsize=8, color="0.2", wrap=True
    )
    fig.get_layout_engine().set(rect=(0, 0.04, 1, 0.96))
    return save_figure(fig, out)


def orders_figure(
    out: str | os.PathLike[str],
    control_points: np.ndarray | Sequence[Sequence[float]] = ORDERS_POLYGON,
    degrees: Sequence[int] = (2, 3, 4, 5),
    domain: tuple[float, float] = (0.0, 1.0),
) -> Path:
    """The paper's Fig. 3: B-splines of several degrees on one 2D control polygon.

    (a) the curves (degree 2 blue, 3 red, 4 magenta, 5 cyan; control points black) with
    their knots r(u_j) as circles; (b) their signed curvature against u. Each curve uses
    the clamped uniform knot vector on ``domain`` (eq. 22), so the number of interior knots
    is ``r - k``.

    Parameters
    ----------
    out
        PNG file to write.
    control_points
        2D polygon, shape (r + 1, 2), at least ``max(degrees) + 1`` points.
    degrees
        Degrees to draw.
    domain
        Parameter domain shared by the curves.

    Returns
    -------
    pathlib.Path
    """
    pts = np.asarray(control_points, dtype=float)
    fig = new_figure(13.0, 5.0)
    ax, axk = fig.subplots(1, 2, width_ratios=(1.3, 1.0))
    ax.plot(pts[:, 0], pts[:, 1], **POLYGON_STYLE, zorder=1)
    ax.plot(pts[:, 0], pts[:, 1], "o", color="k", ms=5, zorder=6, label="control points")
    for i, p in enumerate(pts):
        ax.annotate(f"$P_{{{i}}}$", p, xytext=(4, 4), textcoords="offset points", fontsize=8)
    other = iter(("tab:green", "tab:orange", "tab:brown", "tab:olive"))
    for k in degrees:
        color = DEGREE_COLORS.get(k) or next(other)
        path = BSplinePath.from_control_points(pts, k, domain)
        knots, _ = path.interior_knots
        for u in _span_samples(path):
            r = _eval_span(path, u)
            ax.plot(r[:, 0], r[:, 1], color=color, lw=1.6)
            axk.plot(u, _curvature_span(path, u)[0], color=color, lw=1.6)
        rk = path.evaluate(knots)
        ax.plot(rk[:, 0], rk[:, 1], "o", mfc="white", mec=color, mew=1.4, ms=6, zorder=5)
        kl, _ = curvature_torsion(path, knots, side="left")
        kr, _ = curvature_torsion(path, knots, side="right")
        axk.plot(knots, kl, "o", mfc="white", mec=color, mew=1.2, ms=5, zorder=5)
        axk.plot(knots, kr, "o", mfc="white", mec=color, mew=1.2, ms=5, zorder=5)
        for a in (ax, axk):
            a.plot(
                [], [], color=color, lw=1.6, marker="o", mfc="white", mec=color, label=f"k = {k}"
            )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"x [{_UNIT}]")
    ax.set_ylabel(f"y [{_UNIT}]")
    ax.set_title("(a) B-splines of degree k on one control polygon (○ knots)", fontsize=10)
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.legend(fontsize=8, loc="lower right", framealpha=0.9)
    axk.axhline(0.0, color="0.6", lw=0.7, zorder=0)
    axk.set_xlabel("path parameter u")
    axk.set_ylabel(f"signed curvature κ [1/{_UNIT}]")
    axk.set_xlim(*domain)
    axk.set_title("(b) curvature (○ at the knots: both one-sided limits)", fontsize=10)
    axk.grid(True, lw=0.4, alpha=0.5)
    axk.legend(fontsize=8, loc="lower center", framealpha=0.9)
    return save_figure(fig, out)
