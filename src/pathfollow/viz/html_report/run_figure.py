"""The plotly figure of a run report: the desired and the performed path in 3D with the
robot at the slider's time, and under it the path error, the inputs (one panel per unit)
and, for a governed run, the speed factor, each with a time marker."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from pathfollow.viz.html_report.common import _finite_list, _minmax_decimate, _robust_range
from pathfollow.viz.html_report.scene import _RobotTraces, _scene_box, _xyz

if TYPE_CHECKING:
    from pathfollow.robot.description import MobileManipulator

#: Points per curve of a run report's time plots. Each curve is decimated by keeping the
#: minimum and the maximum of every bin, so spikes (at the knots) survive.
CURVE_POINTS = 4000
_PATH_COLOR, _PERFORMED_COLOR, _PLATFORM_COLOR, _MARKER_COLOR = (
    "#1f77b4",
    "#d62728",
    "#999999",
    "#444444",
)


def _input_labels(
    model: MobileManipulator | None, summary: Mapping[str, Any], n_u: int
) -> tuple[list[str], list[str]]:
    """Names and units of the inputs: the model's, the summary's, or numbered."""
    if model is not None and len(model.labels.u) == n_u:
        return list(model.labels.u), list(model.labels.u_units)
    robot = summary.get("robot")
    robot = robot if isinstance(robot, dict) else {}
    names, units = robot.get("inputs"), robot.get("input_units")
    if isinstance(names, list) and len(names) == n_u:
        units = units if isinstance(units, list) and len(units) == n_u else [""] * n_u
        return [str(n) for n in names], [str(u) for u in units]
    return [f"u{j + 1}" for j in range(n_u)], [""] * n_u


def _run_figure(
    tr: Mapping[str, np.ndarray],
    summary: Mapping[str, Any],
    *,
    model: MobileManipulator | None,
    path_xyz: np.ndarray,
    frames: int,
) -> Any:
    """The run's plotly figure: the 3D scene, the time plots, frames and the slider."""
    import plotly.graph_objects as go

    t = np.asarray(tr["t"], dtype=float)
    n = t.size
    controls = np.asarray(tr["controls"], dtype=float).reshape(n, -1)
    err = np.linalg.norm(np.asarray(tr["d"], float) - np.asarray(tr["d_des"], float), axis=1)
    p = np.asarray(tr["p"], dtype=float)
    q = np.asarray(tr["q"], dtype=float).reshape(n, -1)
    names, units = _input_labels(model, summary, controls.shape[1])
    speed = np.asarray(tr["speed_factor"], dtype=float) if "speed_factor" in tr else None
    governed = speed is not None and bool(np.any(speed != 1.0))
    frame_idx = np.unique(np.linspace(0, n - 1, max(2, min(frames, n))).round().astype(int))

    # The robot, when its model is known and matches the saved configurations.
    robot = None
    scene_pts = [path_xyz, p]
    if model is not None and model.n_q == q.shape[1]:
        from pathfollow.viz.robot_drawing import RobotDrawer, extent_samples

        drawer = RobotDrawer(model)
        robot = _RobotTraces(drawer, q)
        robot_frames = robot.arrays(q[frame_idx])
        scene_pts.append(drawer.points(q[extent_samples(t, frame_idx)]))
    else:
        scene_pts.append(np.column_stack([q[:, 0], q[:, 1], np.zeros(n)]))
    ranges, aspect = _scene_box(np.concatenate(scene_pts))

    # -- the static 3D traces ---------------------------------------------------------
    stride = max(1, n // 2000)
    data: list[Any] = [
        go.Scatter3d(
            **_xyz(path_xyz), mode="lines", name="desired path",
            line={"color": _PATH_COLOR, "width": 4}, scene="scene",
        ),
        go.Scatter3d(
            **_xyz(p[::stride]), mode="lines", name="performed path (end effector)",
            line={"color": _PERFORMED_COLOR, "width": 3, "dash": "dash"}, scene="scene",
        ),
        go.Scatter3d(
            **_xyz(np.column_stack([q[::stride, :2], np.zeros(q[::stride].shape[0])])),
            mode="lines", name="platform (x, y)", line={"color": _PLATFORM_COLOR, "width": 2},
            scene="scene",
        ),
    ]  # fmt: skip
    # -- the moving 3D traces: the robot, or at least the end effector ----------------
    moving: list[int] = []
    if robot is not None:
        for j, spec in enumerate(robot.specs()):
            pts = robot_frames[0][j]
            kw: dict[str, Any] = {"mode": spec.get("mode", "lines"), "name": spec["name"]}
            if kw["mode"] == "lines":
                kw["line"] = {"color": spec["color"], "width": spec["width"]}
            else:
                size = 6 if spec["name"] == "end effector" else 4
                kw["marker"] = {"color": spec["color"], "size": size}
            moving.append(len(data))
            data.append(
                go.Scatter3d(**_xyz(pts), scene="scene", hoverinfo="skip", showlegend=False, **kw)
            )
    else:
        moving.append(len(data))
        data.append(
            go.Scatter3d(
                **_xyz(p[frame_idx[:1]]), mode="markers", name="end effector",
                marker={"color": "#d62728", "size": 6}, scene="scene", showlegend=False,
            )
        )  # fmt: skip

    # -- the time plots -----------------------------------------------------------------
    unit_groups = list(dict.fromkeys(units))
    panels: list[tuple[str, bool]] = [("path error |d − d<sub>d</sub>| (m)", True)]
    panels += [(f"inputs ({u})" if u else "inputs", False) for u in unit_groups]
    if governed:
        panels.append(("speed factor s (–)", False))
    ranges_y: list[tuple[float, float]] = []
    palette = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf",
               "#bcbd22", "#7f7f7f", "#d62728")  # fmt: skip

    def axis(k: int) -> tuple[str, str]:
        return ("x", "y") if k == 0 else (f"x{k + 1}", f"y{k + 1}")

    positive = err[err > 0]
    floor = float(positive.min()) if positive.size else 1e-12
    xs, ys = _minmax_decimate(t, np.maximum(err, floor), CURVE_POINTS)
    data.append(
        go.Scatter(x=_finite_list(xs), y=_finite_list(ys), mode="lines", name="|d − d_d|",
                   line={"color": _PATH_COLOR, "width": 1.3}, xaxis="x", yaxis="y",
                   showlegend=False)
    )  # fmt: skip
    ranges_y.append((floor, float(np.nanmax(err)) if np.any(np.isfinite(err)) else 1.0))
    off_scale: dict[int, str] = {}
    for g, unit in enumerate(unit_groups, start=1):
        xa, ya = axis(g)
        cols = [j for j, u in enumerate(units) if u == unit]
        lo, hi, note = _robust_range(t, controls[:, cols], [names[j] for j in cols], unit)
        if note:
            off_scale[g] = note
        for j in cols:
            name, u = names[j], units[j]
            xs, ys = _minmax_decimate(t, controls[:, j], CURVE_POINTS)
            data.append(
                go.Scatter(x=_finite_list(xs), y=_finite_list(ys), mode="lines",
                           name=f"{name} ({u})" if u else name, xaxis=xa, yaxis=ya,
                           line={"color": palette[j % len(palette)], "width": 1.2},
                           legendgroup="inputs", legend="legend2")
            )  # fmt: skip
        ranges_y.append((lo, hi))
    if governed:
        assert speed is not None
        xa, ya = axis(len(panels) - 1)
        xs, ys = _minmax_decimate(t, speed, CURVE_POINTS)
        data.append(
            go.Scatter(x=_finite_list(xs), y=_finite_list(ys), mode="lines", name="s",
                       line={"color": "#2ca02c", "width": 1.3}, xaxis=xa, yaxis=ya,
                       showlegend=False)
        )  # fmt: skip
        ranges_y.append((0.0, 1.05))
    # Fixed y ranges (plotly's log axes take log10 of the ends).
    axis_ranges: list[list[float]] = []
    for k, (lo, hi) in enumerate(ranges_y):
        if panels[k][1]:
            axis_ranges.append([math.log10(lo), math.log10(max(hi, lo * 10)) + 0.1])
        else:
            pad = 0.05 * (hi - lo or 1.0)
            axis_ranges.append([lo - pad, hi + pad])
    # The time markers: a vertical segment per panel, spanning its whole y range.
    markers: list[int] = []
    for k, yr in enumerate(axis_ranges):
        xa, ya = axis(k)
        ends = [10.0 ** yr[0], 10.0 ** yr[1]] if panels[k][1] else yr
        markers.append(len(data))
        data.append(
            go.Scatter(x=[t[0], t[0]], y=ends, mode="lines", xaxis=xa, yaxis=ya,
                       line={"color": _MARKER_COLOR, "width": 1.5, "dash": "dot"},
                       hoverinfo="skip", showlegend=False, name="now")
        )  # fmt: skip

    # -- layout: the scene on top, the slider under it, then the time plots -------------
    scene_h, slider_h, panel_h, gap_h, bottom_h = 620, 110, 190, 45, 60
    height = scene_h + slider_h + len(panels) * (panel_h + gap_h) + bottom_h

    def frac(px: float) -> float:
        return 1.0 - px / height

    layout: dict[str, Any] = {
        "height": height,
        "margin": {"l": 70, "r": 140, "t": 40, "b": 20},
        "scene": {
            "domain": {"x": [0.0, 1.0], "y": [frac(scene_h), 1.0]},
            "xaxis": {"title": {"text": "x (m)"}, "range": ranges[0], "autorange": False},
            "yaxis": {"title": {"text": "y (m)"}, "range": ranges[1], "autorange": False},
            "zaxis": {"title": {"text": "z (m)"}, "range": ranges[2], "autorange": False},
            "aspectmode": "manual",
            "aspectratio": aspect,
            "camera": {"eye": {"x": -1.2, "y": -1.6, "z": 0.9}},
        },
        "legend": {"x": 0.0, "y": 1.0, "yanchor": "top", "bgcolor": "rgba(255,255,255,0.7)"},
        "legend2": {"x": 1.01, "xanchor": "left", "y": frac(scene_h + slider_h + panel_h + gap_h),
                    "yanchor": "top", "bgcolor": "rgba(255,255,255,0.7)", "font": {"size": 11}},
        "hovermode": "x",
        "uirevision": "keep",
    }  # fmt: skip
    t_range = [float(t[0]), float(t[-1])]
    knots = [float(k) for k in summary.get("knot_times") or [] if isinstance(k, int | float)]
    shapes = []
    for k, (title, log) in enumerate(panels):
        top = scene_h + slider_h + k * (panel_h + gap_h)
        xa, ya = axis(k)
        xkey, ykey = ("xaxis", "yaxis") if k == 0 else (f"xaxis{k + 1}", f"yaxis{k + 1}")
        yr = axis_ranges[k]
        layout[xkey] = {
            "domain": [0.0, 1.0], "anchor": ya, "range": t_range,
            "title": {"text": "t (s)" if k == len(panels) - 1 else ""},
            **({"matches": "x"} if k else {}),
        }  # fmt: skip
        layout[ykey] = {
            "domain": [frac(top + panel_h), frac(top)], "anchor": xa, "range": yr,
            "type": "log" if log else "linear", "title": {"text": title, "font": {"size": 12}},
            "exponentformat": "power" if log else "B",
        }  # fmt: skip
        shapes += [
            {"type": "line", "xref": xa, "yref": f"{ya} domain", "x0": kt, "x1": kt, "y0": 0,
             "y1": 1, "line": {"color": "#bbbbbb", "width": 1, "dash": "dash"}, "layer": "below"}
            for kt in knots
        ]  # fmt: skip
    layout["shapes"] = shapes
    layout["annotations"] = [
        {"text": note, "xref": f"{axis(k)[0]} domain", "yref": f"{axis(k)[1]} domain",
         "x": 0.995, "y": 0.02, "xanchor": "right", "yanchor": "bottom", "showarrow": False,
         "font": {"size": 10, "color": "#555"}, "bgcolor": "rgba(255,255,255,0.75)"}
        for k, note in off_scale.items()
    ]  # fmt: skip

    # -- frames and the slider ----------------------------------------------------------
    plotly_frames = []
    steps = []
    for f, i in enumerate(frame_idx):
        updates: list[dict[str, Any]] = []
        # Each update names its trace type: plotly.py would validate it as 2D otherwise.
        if robot is not None:
            updates += [{"type": "scatter3d", **_xyz(pts)} for pts in robot_frames[f]]
        else:
            updates.append({"type": "scatter3d", **_xyz(p[i : i + 1])})
        ti = float(t[i])
        updates += [{"type": "scatter", "x": [ti, ti]} for _ in markers]
        name = f"f{f}"
        plotly_frames.append({"name": name, "data": updates, "traces": moving + markers})
        steps.append(
            {
                "method": "animate",
                "label": f"{ti:.2f}",
                "args": [
                    [name],
                    {"mode": "immediate", "frame": {"duration": 0, "redraw": True},
                     "transition": {"duration": 0}},
                ],
            }
        )  # fmt: skip
    slider_y = frac(scene_h + 10)
    layout["sliders"] = [
        {
            "active": 0, "steps": steps, "x": 0.08, "len": 0.92, "y": slider_y, "yanchor": "top",
            "currentvalue": {"prefix": "t = ", "suffix": " s",
                             "font": {"size": 13, "color": "#222"}},
            "pad": {"t": 5, "b": 5}, "transition": {"duration": 0},
            # 150 tick labels would overlap: the current value above says the time.
            "font": {"color": "rgba(0,0,0,0)", "size": 8}, "ticklen": 4, "minorticklen": 0,
        }
    ]  # fmt: skip
    play = {"frame": {"duration": 60, "redraw": True}, "transition": {"duration": 0},
            "fromcurrent": True, "mode": "immediate"}  # fmt: skip
    pause = {"frame": {"duration": 0, "redraw": False}, "mode": "immediate",
             "transition": {"duration": 0}}  # fmt: skip
    layout["updatemenus"] = [
        {
            "type": "buttons", "direction": "left", "x": 0.0, "y": slider_y, "yanchor": "top",
            "xanchor": "left", "pad": {"t": 35, "r": 10}, "showactive": False,
            "buttons": [
                {"label": "▶", "method": "animate", "args": [None, play]},
                {"label": "❚❚", "method": "animate", "args": [[None], pause]},
            ],
        }
    ]  # fmt: skip
    return go.Figure(data=data, layout=layout, frames=plotly_frames)
