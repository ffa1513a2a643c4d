"""The figures of a sweep report: parallel coordinates of the swept keys and the main
metrics coloured by status, and the clickable scatter of any swept key against any
metric; with the reading of the swept columns and of a saved variant trajectory."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pathfollow.viz.html_report.common import _finite_list

#: Main metrics of a sweep (parallel coordinates, scatter, table), in order.
SWEEP_METRICS = (
    "max_path_error_after_approach",
    "max_path_error",
    "final_path_error",
    "max_velocity_error_after_1s",
    "max_knot_control_jump",
    "wall_time_s",
)
#: Metrics spanning decades: shown as log10 on the parallel axes, on log axes elsewhere.
_LOG_METRICS = frozenset(SWEEP_METRICS[:5])
STATUS_COLORS = {
    "completed": "#2ca02c",
    "diverged": "#ff7f0e",
    "solver-failed": "#d62728",
    "failed": "#7f7f7f",
}


def _sweep_units(record: Mapping[str, Any], inputs: Sequence[str]) -> list[str]:
    """Units of the inputs as the sweep recorded them, or blanks (a sweep of an earlier build).

    Never from the base scenario found by name: the folder describes its own sweep.
    """
    names, units = record.get("inputs"), record.get("input_units")
    if (
        isinstance(names, list)
        and isinstance(units, list)
        and list(names) == list(inputs)
        and len(units) == len(inputs)
        and all(isinstance(u, str) for u in units)
    ):
        return list(units)
    return [""] * len(inputs)


def _numeric_axes(
    table: Any, axes: Sequence[str]
) -> list[tuple[str, np.ndarray, list[str] | None]]:
    """The swept columns as numbers: ``(label, values, tick texts or None)`` each.

    A vector key gives one column per component that varies; strings and booleans become
    category codes with their texts.
    """
    out: list[tuple[str, np.ndarray, list[str] | None]] = []
    for key in axes:
        if key not in table.column_names:
            continue
        values = table.column(key).to_pylist()
        if any(isinstance(v, list) for v in values):
            width = max((len(v) for v in values if isinstance(v, list)), default=0)
            for j in range(width):
                comp = np.array(
                    [float(v[j]) if isinstance(v, list) and len(v) > j and v[j] is not None
                     else np.nan for v in values]
                )  # fmt: skip
                if width == 1 or np.nanmax(comp) != np.nanmin(comp):
                    out.append((f"{key}[{j}]", comp, None))
        elif (
            values
            and all(isinstance(v, int | float) or v is None for v in values)
            and not any(isinstance(v, bool) for v in values)
        ):
            out.append((key, np.array([np.nan if v is None else float(v) for v in values]), None))
        else:
            cats = sorted({str(v) for v in values})
            out.append((key, np.array([float(cats.index(str(v))) for v in values]), cats))
    return out


def _load_variant_trajectory(path: Path, samples: int) -> dict[str, Any] | None:
    """A saved variant trajectory as ``{t, err, u}`` lists of at most ``samples`` points."""
    try:
        with np.load(path) as data:
            t = np.asarray(data["t"], dtype=float)
            d, dd = np.asarray(data["d"], float), np.asarray(data["d_des"], float)
            u = np.asarray(data["controls"], dtype=float).reshape(t.size, -1)
    except (OSError, KeyError, ValueError):
        return None
    if t.size == 0:
        return None
    # Even samples (and the last), for a light page; the table keeps the exact peaks.
    idx = np.unique(np.linspace(0, t.size - 1, min(samples, t.size)).round().astype(int))
    err = np.linalg.norm(d - dd, axis=1)
    return {
        "t": _finite_list(t[idx], 5),
        "err": _finite_list(err[idx], 4),
        "u": [_finite_list(u[idx, j], 4) for j in range(u.shape[1])],
    }


def _sweep_figures(
    numeric: list[tuple[str, np.ndarray, list[str] | None]],
    metrics: dict[str, np.ndarray],
    status: list[str],
) -> tuple[Any, Any]:
    """Parallel coordinates (not clickable in plotly) and the clickable scatter."""
    import plotly.graph_objects as go

    codes = {s: i for i, s in enumerate(STATUS_COLORS)}
    code = np.array([codes.get(s, len(codes) - 1) for s in status], dtype=float)
    n_codes = len(codes) - 1
    colorscale = []
    for s, c in STATUS_COLORS.items():
        lo, hi = codes[s] / (n_codes + 1), (codes[s] + 1) / (n_codes + 1)
        colorscale += [[lo, c], [hi, c]]
    dims = []
    for label, values, ticks in numeric:
        dim: dict[str, Any] = {"label": label, "values": _finite_list(values)}
        if ticks is not None:
            dim |= {"tickvals": list(range(len(ticks))), "ticktext": ticks}
        dims.append(dim)
    for key, values in metrics.items():
        v = np.where(values > 0, values, np.nan) if key in _LOG_METRICS else values
        shown = np.log10(v) if key in _LOG_METRICS else v
        finite = shown[np.isfinite(shown)]
        # A failed variant has no metrics: it is drawn just below the axis's range, on a
        # tick named "n/a", rather than dropped from every axis.
        lo = float(finite.min()) if finite.size else 0.0
        hi = float(finite.max()) if finite.size else 1.0
        na = lo - 0.08 * (hi - lo or 1.0)
        shown = np.where(np.isfinite(shown), shown, na)
        label = f"log10 {key}" if key in _LOG_METRICS else key
        dim = {"label": label, "values": _finite_list(shown), "range": [na, hi]}
        if not finite.size or finite.size < shown.size:
            ticks = np.linspace(lo, hi, 4)
            dim |= {
                "tickvals": [na, *ticks.tolist()],
                "ticktext": ["n/a", *(f"{x:.3g}" for x in ticks)],
            }
        dims.append(dim)
    parcoords = go.Figure(
        go.Parcoords(
            line={"color": code.tolist(), "colorscale": colorscale, "cmin": -0.5,
                  "cmax": n_codes + 0.5},
            dimensions=dims, labelangle=-20, labelside="bottom",
        ),
        layout={"height": 430, "margin": {"l": 80, "r": 80, "t": 30, "b": 80}},
    )  # fmt: skip

    # The scatter: any numeric column against any metric, one trace per status.
    xs = {label: values for label, values, _ in numeric} or {"index": np.arange(len(status))}
    x0, y0 = next(iter(xs)), next(iter(metrics))
    traces = []
    order = [s for s in STATUS_COLORS if s in status]
    for s in order:
        rows = [i for i, st in enumerate(status) if st == s]
        traces.append(
            go.Scatter(
                x=_finite_list(xs[x0][rows]), y=_finite_list(metrics[y0][rows]), mode="markers",
                name=s, customdata=rows, marker={"color": STATUS_COLORS[s], "size": 9,
                                                 "line": {"width": 0.5, "color": "#333"}},
                hovertemplate="row %{customdata}<br>x %{x:.4g}<br>y %{y:.4g}<extra>" + s
                + "</extra>",
            )
        )  # fmt: skip

    def per_trace(values: np.ndarray) -> list[list[float | None]]:
        return [_finite_list(values[[i for i, st in enumerate(status) if st == s]]) for s in order]

    menus = [
        {
            "buttons": [
                {"label": k, "method": "update",
                 "args": [{"x": per_trace(v)}, {"xaxis.title.text": k}]}
                for k, v in xs.items()
            ],
            "x": 0.0, "xanchor": "left", "y": 1.18, "yanchor": "top", "showactive": True,
        },
        {
            "buttons": [
                {"label": k, "method": "update",
                 "args": [{"y": per_trace(v)},
                          {"yaxis.title.text": k,
                           "yaxis.type": "log" if k in _LOG_METRICS else "linear"}]}
                for k, v in metrics.items()
            ],
            "x": 0.5, "xanchor": "left", "y": 1.18, "yanchor": "top", "showactive": True,
        },
    ]  # fmt: skip
    scatter = go.Figure(
        traces,
        layout={
            "height": 460, "margin": {"l": 80, "r": 30, "t": 80, "b": 60},
            "xaxis": {"title": {"text": x0}},
            "yaxis": {"title": {"text": y0}, "type": "log" if y0 in _LOG_METRICS else "linear",
                      "exponentformat": "power"},
            "updatemenus": menus, "hovermode": "closest", "clickmode": "event",
            "annotations": [
                {"text": "x:", "x": -0.04, "y": 1.155, "xref": "paper", "yref": "paper",
                 "showarrow": False},
                {"text": "y:", "x": 0.47, "y": 1.155, "xref": "paper", "yref": "paper",
                 "showarrow": False},
            ],
        },
    )  # fmt: skip
    return parcoords, scatter
