"""The 3D scene of a run report: the robot as a fixed list of line traces (one set of
points per slider frame), points as plotly's ``x``/``y``/``z`` lists, and the fixed axis
box around everything the scene shows."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from pathfollow.viz.html_report.common import _finite_list


def _css(color: str) -> str:
    """A matplotlib colour (``"k"``, ``"tab:red"``, ``"0.6"``) as a CSS hex colour."""
    from matplotlib.colors import to_hex

    return to_hex(color)


def _polygon_outlines(polys: Sequence[np.ndarray]) -> np.ndarray:
    """Closed outlines of polygons as one NaN-separated polyline, shape (K, 3)."""
    pieces = []
    gap = np.full((1, 3), np.nan)
    for poly in polys:
        pieces += [poly, poly[:1], gap]
    return np.concatenate(pieces) if pieces else np.zeros((0, 3))


class _RobotTraces:
    """The robot at one time as a fixed list of 3D line traces (the same list every frame,
    so that plotly's frames can replace their data in place)."""

    def __init__(self, drawer: Any, q: np.ndarray) -> None:
        from pathfollow.viz.robot_drawing import ROLE_STYLES, ROLES, SKELETON_COLOR

        self.drawer = drawer
        # Polygons are grouped by fill colour (body, wheels, ...): one outline trace each.
        first = drawer.poses(q[:1])[0]
        self.poly_colors = list(dict.fromkeys(first.face_colors))
        self.line_roles = drawer.roles("line")
        self.marker_roles = drawer.roles("marker")
        self.styles = ROLE_STYLES
        self.roles = ROLES
        self.skeleton_color = SKELETON_COLOR

    def specs(self) -> list[dict[str, Any]]:
        """Name, colour, width and mode of each trace, in order."""
        out = [
            {"name": f"robot ({c})", "color": _css(c), "width": 3, "mode": "lines"}
            for c in self.poly_colors
        ]
        out.append({"name": "robot skeleton", "color": _css(self.skeleton_color), "width": 7})
        out += [
            {"name": f"robot {r}", "color": _css(self.styles[r].line), "width": 5, "mode": "lines"}
            for r in self.line_roles
        ]
        out += [
            {
                "name": f"robot {r} joints",
                "color": _css(self.styles[r].marker_edge),
                "mode": "markers",
            }
            for r in self.marker_roles
        ]
        out.append({"name": "end effector", "color": "#d62728", "mode": "markers"})
        return out

    def arrays(self, q: np.ndarray) -> list[list[np.ndarray]]:
        """Per configuration of ``q`` (n, n_q): each trace's points, (k, 3)."""
        frames = []
        for pose in self.drawer.poses(q):
            traces = []
            for c in self.poly_colors:
                polys = [
                    p for p, fc in zip(pose.polygons, pose.face_colors, strict=True) if fc == c
                ]
                traces.append(_polygon_outlines(polys))
            traces.append(pose.skeleton)
            traces += [pose.lines.get(r, np.zeros((0, 3))) for r in self.line_roles]
            traces += [pose.markers.get(r, np.zeros((0, 3))) for r in self.marker_roles]
            traces.append(np.asarray(pose.tip, dtype=float).reshape(1, 3))
            frames.append(traces)
        return frames


def _xyz(points: np.ndarray) -> dict[str, list[float | None]]:
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    return {
        "x": _finite_list(pts[:, 0]),
        "y": _finite_list(pts[:, 1]),
        "z": _finite_list(pts[:, 2]),
    }


def _scene_box(points: np.ndarray, pad: float = 0.05) -> tuple[list[list[float]], dict[str, float]]:
    """Fixed axis ranges around ``points`` and the matching aspect ratio (equal metres on
    every axis): fixed, so that the scene does not rescale from frame to frame."""
    pts = points[np.all(np.isfinite(points), axis=1)]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = np.maximum(hi - lo, 1e-3)
    # Keep a flat scene (a planar path) from collapsing to a sheet.
    span = np.maximum(span, 0.15 * span.max())
    mid = 0.5 * (lo + hi)
    half = 0.5 * span * (1.0 + 2.0 * pad)
    ranges = [[float(m - h), float(m + h)] for m, h in zip(mid, half, strict=True)]
    scale = float(span.max())
    # The longest axis at 1.8: plotly draws a box of aspect 1 much smaller than its domain.
    aspect = {k: float(1.8 * s / scale) for k, s in zip("xyz", span, strict=True)}
    return ranges, aspect
