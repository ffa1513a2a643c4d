"""The mobile manipulator moving along the path: an animated GIF and a static snapshot.

The robot is drawn as in the paper's Fig. 12, from the joint coordinates only
(reference-robot.md): the platform as a box around the axle midpoint oriented by theta,
the two wheels as discs at +-b on the axle, the vertical column of links 1-2 from the
mount ``M = (x + l cos theta, y + l sin theta, h)`` up to the carriage at ``h + q2``, and
link 3 from the carriage to the end effector along
``(sin q3 cos psi, sin q3 sin psi, cos q3)``, ``psi = theta + q1``.

As in :mod:`pathfollow.viz.run_figures`, figures are built without pyplot, so no backend
is selected and nothing stays registered after a call.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from mpl_toolkits.mplot3d.art3d import Poly3DCollection
from PIL import Image

from pathfollow.sim.io import atomic_path
from pathfollow.viz.run_figures import (
    DEFAULT_DPI,
    FRAME_COLORS,
    _label_3d,
    _set_3d_box,
    _title,
    load_trajectory,
    save_figure,
)

__all__ = ["RobotParts", "RobotShape", "robot_parts", "write_animation", "write_snapshot"]

_BODY_FACE = "#9fb3c8"
_BODY_EDGE = "#3b4a5a"
_WHEEL_FACE = "#222222"
_COLUMN_COLOR = "#4d4d4d"
_LINK3_COLOR = "#e08a1e"
_WHEEL_SEGMENTS = 20
# Parameter names of reference-robot.md, then the short names of the paper's formulas.
_PARAM_ALIASES: dict[str, tuple[str, ...]] = {
    "wheel_radius": ("wheel_radius", "R"),
    "half_track": ("half_track", "b"),
    "mount_offset": ("mount_offset", "l"),
    "mount_height": ("mount_height", "h"),
    "link3_length": ("link3_length", "l3"),
}


@dataclasses.dataclass(frozen=True)
class RobotShape:
    """What is needed to draw the reference robot (all in metres).

    The kinematic values default to reference-robot.md; the body box only sets the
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
        ``link3[1]`` is the end effector p of reference-robot.md.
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


def _polys(parts: RobotParts) -> list[np.ndarray]:
    # Body faces and wheels in one collection, so mplot3d depth-sorts them together
    # (separate collections are sorted as wholes and the far wheel would cover the box).
    return [*parts.body, *parts.wheels]


# Colours that must survive the GIF's 256-colour palette exactly.
_KEY_COLORS = (
    "tab:blue",
    "tab:red",
    *FRAME_COLORS,
    _BODY_FACE,
    _BODY_EDGE,
    _WHEEL_FACE,
    _COLUMN_COLOR,
    _LINK3_COLOR,
    "k",
)
_POLY_FACES = [_BODY_FACE] * 6 + [_WHEEL_FACE] * 2
_POLY_EDGES = [_BODY_EDGE] * 6 + ["#000000"] * 2


def _scene_points(tr: dict[str, np.ndarray], path: np.ndarray, shape: RobotShape) -> np.ndarray:
    """Every point the scene must contain over the run: path, end effector, robot extent."""
    q = tr["q"]
    reach = max(0.5 * np.hypot(shape.body_length, shape.body_width), shape.half_track)
    reach += shape.wheel_radius
    top = shape.mount_height + q[:, 4]
    plat = []
    for dx, dy in ((reach, reach), (-reach, -reach)):
        plat.append(np.column_stack([q[:, 0] + dx, q[:, 1] + dy, np.zeros(len(q))]))
    col = np.column_stack([q[:, 0], q[:, 1], top])
    return np.concatenate([path, tr["p"], *plat, col])


def _frame_indices(t: np.ndarray, n_frames: int) -> np.ndarray:
    """Sample indices of evenly spaced instants (the last sample always included)."""
    if t.size == 1 or n_frames <= 1:
        return np.zeros(1, dtype=int)
    times = np.linspace(t[0], t[-1], n_frames)
    idx = np.clip(np.searchsorted(t, times), 0, t.size - 1)
    return np.unique(idx)


class _BlittedGifWriter(PillowWriter):
    """A PillowWriter fed from the canvas as it stands (already blitted), not redrawn.

    ``PillowWriter.grab_frame`` re-renders the whole figure through ``savefig``, which is
    what makes 3D animations slow; here the caller updates the canvas and this only copies
    its pixels. Frames are quantized at once to one shared palette: a quarter of the
    memory of RGB frames, no colour flicker between frames, and a smaller GIF because
    Pillow then stores only the changed rectangle of each frame.
    """

    def setup(self, fig: Figure, outfile: str | os.PathLike[str], dpi: float | None = None) -> None:
        super().setup(fig, outfile, dpi=dpi)
        self._images: list[Image.Image] = []
        self._palette: Image.Image | None = None

    def _canvas_rgb(self) -> Image.Image:
        return Image.fromarray(np.asarray(self.fig.canvas.buffer_rgba())[..., :3])

    def fix_palette(self, key_colors: Sequence[Any] = (), colors: int = 256) -> None:
        """Take the palette from what the canvas shows now, plus exact key colours.

        Median cut alone merges colours that cover few pixels (a thin link, one frame
        axis) into their neighbours, so every artist's colour, and its blends toward
        white for the antialiased edges, gets a reserved entry.
        """
        white = np.full(3, 255.0)
        keys = [np.asarray(to_rgb(c)) * 255.0 for c in key_colors]
        reserved = [k * (1.0 - a) + white * a for k in keys for a in (0.0, 0.3, 0.6)]
        n_free = max(colors - len(reserved), 16)
        base = self._canvas_rgb().quantize(colors=n_free, method=Image.Quantize.MEDIANCUT)
        entries = list(base.getpalette() or [])[: 3 * n_free]
        entries += [round(float(v)) for rgb in reserved for v in rgb]
        palette = Image.new("P", (1, 1))
        palette.putpalette(entries[: 3 * 256])
        self._palette = palette

    def grab_frame(self, **savefig_kwargs: Any) -> None:
        rgb = self._canvas_rgb()
        if self._palette is None:
            self.fix_palette()
        self._images.append(rgb.quantize(palette=self._palette, dither=Image.Dither.NONE))

    def finish(self) -> None:
        if self._images:
            self._images[0].save(
                self.outfile,
                format="GIF",  # the temporary name ends in .tmp
                save_all=True,
                append_images=self._images[1:],
                duration=round(1000 / self.fps),
                loop=0,
            )


def write_animation(
    traj: Mapping[str, Any],
    out_path: str | os.PathLike[str],
    *,
    params: Any = None,
    path_xyz: np.ndarray | None = None,
    fps: int = 20,
    duration_s: float = 12.0,
    scenario_name: str = "",
    figsize: tuple[float, float] = (6.4, 4.6),
    dpi: float = 96,
    elev: float = 28.0,
    azim: float = -58.0,
) -> Path:
    """Write an animated GIF of the robot following the path.

    The run is resampled to ``fps * duration_s`` evenly spaced instants (fewer for a
    short run, so it never plays slower than real time), each drawn by updating the same
    artists. The GIF is written to a temporary file next to ``out_path`` and renamed
    into place only when complete.

    Parameters
    ----------
    traj : Mapping[str, array_like]
        Trajectory arrays (design.md); uses ``t, q, p, r, S``.
    out_path : path-like
        Destination ``.gif``.
    params : RobotShape, mapping, object or None
        Robot dimensions (see :meth:`RobotShape.from_params`).
    path_xyz : numpy.ndarray, shape (M, 3), optional
        The dense desired path; defaults to the frame origins ``r``.
    fps : int
        Frames per second of the GIF.
    duration_s : float
        Playing time of the GIF.
    scenario_name : str
        Shown in the title.
    figsize, dpi
        Frame size (inches) and resolution; the defaults give 614 x 441 pixels.
    elev, azim : float
        The fixed camera.

    Returns
    -------
    pathlib.Path
        The destination.
    """
    tr = load_trajectory(traj)
    shape = RobotShape.from_params(params)
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    t, q, p, r, S = tr["t"], tr["q"], tr["p"], tr["r"], tr["S"]
    path = r if path_xyz is None else np.asarray(path_xyz, dtype=float)
    span_t = float(t[-1] - t[0])
    n_frames = int(min(round(fps * duration_s), np.ceil(fps * span_t) + 1, t.size))
    frames = _frame_indices(t, max(n_frames, 1))
    # The trace is drawn from a bounded subsample: 40 000 points per frame would dominate
    # the rendering time and are invisible at GIF resolution.
    trace_idx = np.unique(np.linspace(0, t.size - 1, min(t.size, 2500)).astype(int))

    fig = Figure(figsize=figsize, dpi=dpi, layout="constrained")
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    _set_3d_box(ax, _scene_points(tr, path, shape), pad=0.02, min_frac=0.25, zoom=1.1)
    _label_3d(ax)
    ax.tick_params(labelsize=6, pad=0)
    ax.view_init(elev=elev, azim=azim)
    ax.plot(*path.T, color="tab:blue", lw=1.2, zorder=1)
    frame_len = 0.06 * float(np.ptp(path, axis=0).max() or 1.0)

    parts = robot_parts(q[frames[0]], shape)
    trace = ax.plot([], [], [], color="tab:red", ls="--", lw=1.1, zorder=2)[0]
    polys = Poly3DCollection(
        _polys(parts), facecolors=_POLY_FACES, edgecolors=_POLY_EDGES, linewidths=0.6, zorder=3
    )
    ax.add_collection3d(polys, autolim=False)
    column = ax.plot([], [], [], color=_COLUMN_COLOR, lw=4.5, solid_capstyle="round", zorder=4)[0]
    link3 = ax.plot([], [], [], color=_LINK3_COLOR, lw=3.5, solid_capstyle="round", zorder=5)[0]
    joints = ax.plot([], [], [], ls="none", marker="o", ms=4, mfc="white", mec="k", zorder=6)[0]
    tip = ax.plot([], [], [], ls="none", marker="o", ms=5, color="tab:red", zorder=7)[0]
    axes_lines = [ax.plot([], [], [], color=c, lw=1.8, zorder=8)[0] for c in FRAME_COLORS]
    ax.legend(
        handles=[
            Line2D([], [], color="tab:blue", lw=1.2, label="desired path"),
            Line2D([], [], color="tab:red", ls="--", lw=1.1, label="end effector"),
            *(
                Line2D([], [], color=c, lw=1.8, label=n)
                for c, n in zip(FRAME_COLORS, "TNB", strict=True)
            ),
        ],
        loc="upper left",
        fontsize=6,
        ncols=5,
        handlelength=1.5,
        columnspacing=0.8,
        frameon=False,
    )
    title = ax.set_title("", fontsize=9)

    def update(k: int) -> None:
        parts = robot_parts(q[k], shape)
        polys.set_verts(_polys(parts))
        column.set_data_3d(*parts.column.T)
        link3.set_data_3d(*parts.link3.T)
        joints.set_data_3d(*parts.column[1:].T)
        tip.set_data_3d(*parts.link3[1:].T)
        shown = trace_idx[trace_idx <= k]
        pts = np.concatenate([p[shown], p[k : k + 1]])
        trace.set_data_3d(*pts.T)
        for j, line in enumerate(axes_lines):
            seg = np.array([r[k], r[k] + frame_len * S[k, :, j]])
            line.set_data_3d(*seg.T)
        title.set_text(_title(scenario_name, f"t = {t[k]:6.2f} s"))

    moving = [trace, polys, column, link3, joints, tip, *axes_lines, title]
    canvas = FigureCanvasAgg(fig)
    # Lay out once with a full frame (the widest title), then freeze the layout and
    # keep everything that does not move as a bitmap: each frame restores it and draws
    # only the robot, the trace, the frame and the title (blitting). With a fixed
    # camera the 3D projection is the same for every frame, so this is exact, and it
    # is ~20x faster than redrawing the axes, ticks and panes per frame.
    update(int(frames[-1]))
    canvas.draw()
    fig.set_layout_engine("none")
    for artist in moving:
        artist.set_animated(True)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)

    def render(k: int) -> None:
        update(k)
        canvas.restore_region(background)
        polys.do_3d_projection()  # sorts the faces for this pose; draw_artist does not
        for artist in moving:
            ax.draw_artist(artist)

    try:
        with atomic_path(out, suffix=".gif") as tmp:
            writer = _BlittedGifWriter(fps=fps)
            with writer.saving(fig, str(tmp), fig.dpi):
                # The palette comes from the last instant, where the whole trace is drawn.
                render(int(frames[-1]))
                writer.fix_palette(_KEY_COLORS)
                for k in frames:
                    render(int(k))
                    writer.grab_frame()
    finally:
        fig.clear()
    return out


def write_snapshot(
    traj: Mapping[str, Any],
    out_path: str | os.PathLike[str],
    *,
    params: Any = None,
    path_xyz: np.ndarray | None = None,
    times: Sequence[float] | None = None,
    scenario_name: str = "",
    dpi: float = DEFAULT_DPI,
    elev: float = 30.0,
    azim: float = -58.0,
) -> Path:
    """Write a PNG of the robot at a few instants along the path (a static Fig. 12).

    Parameters
    ----------
    traj : Mapping[str, array_like]
        Trajectory arrays (design.md); uses ``t, q, p, r, S``.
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
        all_polys += _polys(parts)
        faces += _POLY_FACES
        edges += _POLY_EDGES
    # The limits are set from the whole scene below; autoscaling here is wasted work.
    ax.add_collection3d(
        Poly3DCollection(all_polys, facecolors=faces, edgecolors=edges, linewidths=0.6, zorder=3),
        autolim=False,
    )

    for k in idx:
        parts = robot_parts(q[k], shape)
        ax.plot(*parts.column.T, color=_COLUMN_COLOR, lw=4, solid_capstyle="round", zorder=4)
        ax.plot(*parts.link3.T, color=_LINK3_COLOR, lw=3, solid_capstyle="round", zorder=5)
        ax.plot(*parts.column[1:].T, ls="none", marker="o", ms=3.5, mfc="white", mec="k", zorder=6)
        ax.plot(*parts.link3[1:].T, ls="none", marker="o", ms=5, color="tab:red", zorder=7)
        for j, c in enumerate(FRAME_COLORS):
            seg = np.array([r[k], r[k] + frame_len * S[k, :, j]])
            ax.plot(*seg.T, color=c, lw=1.8, zorder=8)
        label_at = parts.column[-1] + np.array([0.0, 0.0, 0.12])
        ax.text(*label_at, f"t = {t[k]:.1f} s", fontsize=8, ha="center", zorder=9)
    _set_3d_box(ax, _scene_points(tr, path, shape), pad=0.02, min_frac=0.25, zoom=1.2)
    _label_3d(ax)
    ax.view_init(elev=elev, azim=azim)
    handles = [
        *ax.get_lines()[:3],
        *(
            Line2D([], [], color=c, lw=1.8, label=n)
            for c, n in zip(FRAME_COLORS, "TNB", strict=True)
        ),
    ]
    ax.legend(handles=handles, loc="upper left", fontsize=8)
    ax.set_title(_title(scenario_name, "the mobile manipulator along the path"))
    return save_figure(fig, out_path, dpi=dpi)
