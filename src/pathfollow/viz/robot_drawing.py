"""The reference robot drawn from its joint coordinates, and the static snapshot figure.

The robot is drawn as in the paper's Fig. 12, from the joint coordinates only
(docs/robots.md): the platform as a box around the axle midpoint oriented by theta,
the two wheels as discs at +-b on the axle, the vertical column of links 1-2 from the
mount ``M = (x + l cos theta, y + l sin theta, h)`` up to the carriage at ``h + q2``, and
link 3 from the carriage to the end effector along
``(sin q3 cos psi, sin q3 sin psi, cos q3)``, ``psi = theta + q1``.

Both the run figures (``robot-snapshots.png``) and the animation draw the robot from here.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from pathfollow.viz.style import (
    DPI,
    FRAME_COLORS,
    label_3d,
    load_trajectory,
    run_title,
    save_figure,
    set_3d_box,
)

__all__ = ["RobotParts", "RobotShape", "robot_parts", "write_snapshot"]

_BODY_FACE = "#9fb3c8"
_BODY_EDGE = "#3b4a5a"
_WHEEL_FACE = "#222222"
COLUMN_COLOR = "#4d4d4d"
LINK3_COLOR = "#e08a1e"
_WHEEL_SEGMENTS = 20
# Parameter names of docs/robots.md, then the short names of the paper's formulas.
_PARAM_ALIASES: dict[str, tuple[str, ...]] = {
    "wheel_radius": ("wheel_radius", "R"),
    "half_track": ("half_track", "b"),
    "mount_offset": ("mount_offset", "l"),
    "mount_height": ("mount_height", "h"),
    "link3_length": ("link3_length", "l3"),
}
#: Colours of the robot's parts (the GIF's palette keeps them exact).
ROBOT_COLORS: tuple[str, ...] = (_BODY_FACE, _BODY_EDGE, _WHEEL_FACE, COLUMN_COLOR, LINK3_COLOR)


@dataclasses.dataclass(frozen=True)
class RobotShape:
    """What is needed to draw the reference robot (all in metres).

    The kinematic values default to docs/robots.md; the body box only sets the
    look (it has no role in the model).
    """

    wheel_radius: float = 0.1
    half_track: float = 0.3
    mount_offset: float = 0.2
    mount_height: float = 0.3
    link3_length: float = 0.8
    body_length: float = 0.6
    body_width: float = 0.5
    body_height: float = 0.15

    @classmethod
    def from_params(cls, params: Any = None) -> RobotShape:
        """Build from robot parameters given as a dataclass, an object, a mapping or None.

        Parameters
        ----------
        params : RobotShape, mapping, object or None
            Anything with the keys/attributes ``wheel_radius, half_track, mount_offset,
            mount_height, link3_length`` (or ``R, b, l, h, l3``); missing ones keep the
            reference values. None gives the reference robot.

        Returns
        -------
        RobotShape
        """
        if params is None:
            return cls()
        if isinstance(params, RobotShape):
            return params
        values: dict[str, float] = {}
        for field, names in _PARAM_ALIASES.items():
            for name in names:
                if isinstance(params, Mapping):
                    found = params.get(name)
                else:
                    found = getattr(params, name, None)
                if found is not None:
                    values[field] = float(found)
                    break
        return cls(**values)


class RobotParts(NamedTuple):
    """The robot's drawable pieces at one configuration (world coordinates).

    Attributes
    ----------
    body : numpy.ndarray, shape (6, 4, 3)
        The platform box's faces.
    wheels : numpy.ndarray, shape (2, K, 3)
        Right and left wheel discs as polygons.
    column : numpy.ndarray, shape (3, 3)
        Links 1-2: the foot of the column on the box's lid, the mount M and the
        carriage.
    link3 : numpy.ndarray, shape (2, 3)
        The carriage and the end effector.
    """

    body: np.ndarray
    wheels: np.ndarray
    column: np.ndarray
    link3: np.ndarray


def robot_parts(q: np.ndarray, shape: RobotShape | None = None) -> RobotParts:
    """Geometry of the robot at configuration ``q``.

    Parameters
    ----------
    q : numpy.ndarray, shape (6,)
        ``(x, y, theta, q1, q2, q3)``.
    shape : RobotShape, optional
        Dimensions; the reference robot by default.

    Returns
    -------
    RobotParts
        ``link3[1]`` is the end effector p of docs/robots.md.
    """
    s = shape or RobotShape()
    x, y, th, q1, q2, q3 = (float(v) for v in q)
    fwd = np.array([np.cos(th), np.sin(th), 0.0])
    left = np.array([-np.sin(th), np.cos(th), 0.0])
    up = np.array([0.0, 0.0, 1.0])
    base = np.array([x, y, 0.0])

    # The box is centred on the axle so the wheels stand beside it (and mplot3d's
    # painter's sort keeps the near wheel in front of the box's side); the column
    # rises from its lid through the mount M, which may be above it.
    z_bot = max(s.wheel_radius - 0.5 * s.body_height, 0.0)
    z_top = min(z_bot + s.body_height, s.mount_height)
    hl, hw = 0.5 * s.body_length, 0.5 * s.body_width
    corners = np.array(
        [
            base + a * hl * fwd + c * hw * left + z * up
            for z in (z_bot, z_top)
            for a, c in ((-1, -1), (1, -1), (1, 1), (-1, 1))
        ]
    )
    faces_idx = ((0, 1, 2, 3), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7))
    body = np.array([corners[list(f)] for f in faces_idx])

    ang = np.linspace(0.0, 2.0 * np.pi, _WHEEL_SEGMENTS, endpoint=False)
    disc = s.wheel_radius * (np.cos(ang)[:, None] * fwd + np.sin(ang)[:, None] * up)
    wheels = np.array(
        [base + side * s.half_track * left + s.wheel_radius * up + disc for side in (-1.0, 1.0)]
    )

    mount = base + s.mount_offset * fwd + s.mount_height * up
    carriage = mount + q2 * up
    psi = th + q1
    tip = carriage + s.link3_length * np.array(
        [np.sin(q3) * np.cos(psi), np.sin(q3) * np.sin(psi), np.cos(q3)]
    )
    foot = base + s.mount_offset * fwd + z_top * up
    return RobotParts(body, wheels, np.array([foot, mount, carriage]), np.array([carriage, tip]))


def robot_polygons(parts: RobotParts) -> list[np.ndarray]:
    """The body's faces and the wheels, for one :class:`Poly3DCollection` (see POLY_FACES)."""
    # Body faces and wheels in one collection, so mplot3d depth-sorts them together
    # (separate collections are sorted as wholes and the far wheel would cover the box).
    return [*parts.body, *parts.wheels]


POLY_FACES = [_BODY_FACE] * 6 + [_WHEEL_FACE] * 2
POLY_EDGES = [_BODY_EDGE] * 6 + ["#000000"] * 2


def scene_points(tr: dict[str, np.ndarray], path: np.ndarray, shape: RobotShape) -> np.ndarray:
    """Every point the scene must contain over the run: path, end effector, robot extent.

    Parameters
    ----------
    tr
        Trajectory arrays (uses ``q`` and ``p``).
    path
        The desired path, shape (M, 3).
    shape
        The robot's dimensions.

    Returns
    -------
    numpy.ndarray, shape (K, 3)
    """
    q = tr["q"]
    reach = max(0.5 * np.hypot(shape.body_length, shape.body_width), shape.half_track)
    reach += shape.wheel_radius
    top = shape.mount_height + q[:, 4]
    plat = []
    for dx, dy in ((reach, reach), (-reach, -reach)):
        plat.append(np.column_stack([q[:, 0] + dx, q[:, 1] + dy, np.zeros(len(q))]))
    col = np.column_stack([q[:, 0], q[:, 1], top])
    return np.concatenate([path, tr["p"], *plat, col])


def write_snapshot(
    traj: Mapping[str, Any],
    out_path: str | os.PathLike[str],
    *,
    params: Any = None,
    path_xyz: np.ndarray | None = None,
    times: Sequence[float] | None = None,
    scenario_name: str = "",
    dpi: float = DPI,
    elev: float = 30.0,
    azim: float = -58.0,
) -> Path:
    """Write a PNG of the robot at a few instants along the path (a static Fig. 12).

    Parameters
    ----------
    traj : Mapping[str, array_like]
        Trajectory arrays (docs/results.md); uses ``t, q, p, r, S``.
    out_path : path-like
        Destination ``.png``, written atomically.
    params : RobotShape, mapping, object or None
        Robot dimensions (see :meth:`RobotShape.from_params`).
    path_xyz : numpy.ndarray, shape (M, 3), optional
        The dense desired path; defaults to the frame origins ``r``.
    times : sequence of float, optional
        Instants to draw (clipped to the run); five evenly spaced ones by default.
    scenario_name : str
        Shown in the title.
    dpi : float
        Resolution.
    elev, azim : float
        The camera.

    Returns
    -------
    pathlib.Path
        The destination.
    """
    tr = load_trajectory(traj)
    shape = RobotShape.from_params(params)
    t, q, p, r, S = tr["t"], tr["q"], tr["p"], tr["r"], tr["S"]
    path = r if path_xyz is None else np.asarray(path_xyz, dtype=float)
    if times is None:
        times = np.linspace(t[0], t[-1], 5)
    times_arr = np.clip(np.asarray(times, dtype=float), t[0], t[-1])
    idx = np.unique(np.clip(np.searchsorted(t, times_arr), 0, t.size - 1))
    frame_len = 0.07 * float(np.ptp(path, axis=0).max() or 1.0)

    fig = Figure(figsize=(9.0, 7.5), layout="constrained")
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    ax.plot(*path.T, color="tab:blue", lw=1.5, zorder=1, label="desired path")
    ax.plot(*p.T, color="tab:red", ls="--", lw=1.1, zorder=2, label="performed path")
    ax.plot(
        q[:, 0], q[:, 1], np.zeros(len(q)), color="0.6", lw=0.8, zorder=1, label="platform (x, y)"
    )
    all_polys, faces, edges = [], [], []
    for k in idx:
        parts = robot_parts(q[k], shape)
        all_polys += robot_polygons(parts)
        faces += POLY_FACES
        edges += POLY_EDGES
    # The limits are set from the whole scene below; autoscaling here is wasted work.
    ax.add_collection3d(
        Poly3DCollection(all_polys, facecolors=faces, edgecolors=edges, linewidths=0.6, zorder=3),
        autolim=False,
    )

    for k in idx:
        parts = robot_parts(q[k], shape)
        ax.plot(*parts.column.T, color=COLUMN_COLOR, lw=4, solid_capstyle="round", zorder=4)
        ax.plot(*parts.link3.T, color=LINK3_COLOR, lw=3, solid_capstyle="round", zorder=5)
        ax.plot(*parts.column[1:].T, ls="none", marker="o", ms=3.5, mfc="white", mec="k", zorder=6)
        ax.plot(*parts.link3[1:].T, ls="none", marker="o", ms=5, color="tab:red", zorder=7)
        for j, c in enumerate(FRAME_COLORS):
            seg = np.array([r[k], r[k] + frame_len * S[k, :, j]])
            ax.plot(*seg.T, color=c, lw=1.8, zorder=8)
        label_at = parts.column[-1] + np.array([0.0, 0.0, 0.12])
        ax.text(*label_at, f"t = {t[k]:.1f} s", fontsize=8, ha="center", zorder=9)
    set_3d_box(ax, scene_points(tr, path, shape), pad=0.02, min_frac=0.25, zoom=1.2)
    label_3d(ax)
    ax.view_init(elev=elev, azim=azim)
    handles = [
        *ax.get_lines()[:3],
        *(
            Line2D([], [], color=c, lw=1.8, label=n)
            for c, n in zip(FRAME_COLORS, "TNB", strict=True)
        ),
    ]
    ax.legend(handles=handles, loc="upper left", fontsize=8)
    ax.set_title(run_title(scenario_name, "the mobile manipulator along the path"))
    return save_figure(fig, out_path, dpi=dpi, tight=True)
