"""The mobile manipulator moving along the path: an animated GIF.

The robot, whichever model it is, is drawn by :mod:`pathfollow.viz.robot_drawing` (which
also makes the static snapshot, re-exported here). As everywhere in :mod:`pathfollow.viz`,
figures are built without pyplot, so no backend is selected and nothing stays registered
after a call.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from mpl_toolkits.mplot3d.art3d import Poly3DCollection
from PIL import Image

from pathfollow.sim.io import atomic_path
from pathfollow.viz.robot_drawing import (
    ROBOT_COLORS,
    TIP_STYLE,
    ZORDER,
    RobotDrawer,
    RobotPose,
    default_model,
    extent_samples,
    line_style,
    marker_style,
    scene_points,
    skeleton_style,
    write_snapshot,
)
from pathfollow.viz.style import (
    FRAME_COLORS,
    frame_axis_names,
    label_3d,
    load_trajectory,
    run_title,
    set_3d_box,
)

if TYPE_CHECKING:
    from pathfollow.robot.description import MobileManipulator

__all__ = ["RobotDrawer", "RobotPose", "write_animation", "write_snapshot"]

# Colours that must survive the GIF's 256-colour palette exactly.
_KEY_COLORS = ("tab:blue", "tab:red", *FRAME_COLORS, *ROBOT_COLORS, "k")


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
    model: MobileManipulator | None = None,
    path_xyz: np.ndarray | None = None,
    fps: int = 20,
    duration_s: float = 12.0,
    scenario_name: str = "",
    frame: str = "frenet",
    figsize: tuple[float, float] = (6.4, 4.6),
    dpi: float = 96,
    elev: float = 28.0,
    azim: float = -58.0,
) -> Path:
    """Write an animated GIF of the robot following the path.

    The run is resampled to ``fps * duration_s`` evenly spaced instants (fewer for a
    short run, so it never plays slower than real time), each drawn by updating the same
    artists. The robot's frames are evaluated at those instants only, in one compiled call.
    The GIF is written to a temporary file next to ``out_path`` and renamed into place
    only when complete.

    Parameters
    ----------
    traj : Mapping[str, array_like]
        Trajectory arrays (docs/results.md); uses ``t, q, p, r, S``.
    out_path : path-like
        Destination ``.gif``.
    model : MobileManipulator, optional
        The robot that ran (its frames, shapes and sizes); the reference robot by default.
    path_xyz : numpy.ndarray, shape (M, 3), optional
        The dense desired path; defaults to the frame origins ``r``.
    fps : int
        Frames per second of the GIF.
    duration_s : float
        Playing time of the GIF.
    scenario_name : str
        Shown in the title.
    frame : str
        The moving frame drawn with the robot (``"frenet"`` or ``"bishop"``), for the
        legend's names of its axes.
    figsize, dpi
        Frame size (inches) and resolution; the defaults give 614 x 441 pixels.
    elev, azim : float
        The fixed camera.

    Returns
    -------
    pathlib.Path
        The destination.
    """
    model = model if model is not None else default_model()
    tr = load_trajectory(traj, sizes=(model.n_q, model.n_z))
    drawer = RobotDrawer(model)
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
    # The robot at the frames' instants only, all at once.
    poses = dict(zip(frames.tolist(), drawer.poses(q[frames]), strict=True))

    fig = Figure(figsize=figsize, dpi=dpi, layout="constrained")
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    robot = drawer.points(q[extent_samples(t, frames)])
    set_3d_box(ax, scene_points(tr, path, robot), pad=0.02, min_frac=0.25, zoom=1.1)
    label_3d(ax)
    ax.tick_params(labelsize=6, pad=0)
    ax.view_init(elev=elev, azim=azim)
    ax.plot(*path.T, color="tab:blue", lw=1.2, zorder=1)
    frame_len = 0.06 * float(np.ptp(path, axis=0).max() or 1.0)

    first = poses[int(frames[0])]
    trace = ax.plot([], [], [], color="tab:red", ls="--", lw=1.1, zorder=2)[0]
    skeleton_lw, line_lw = 4.5, 3.5
    polys = Poly3DCollection(
        first.polygons,
        facecolors=first.face_colors,
        edgecolors=first.edge_colors,
        linewidths=0.6,
        zorder=ZORDER["polygons"],
    )
    ax.add_collection3d(polys, autolim=False)
    skeleton = ax.plot([], [], [], **skeleton_style(skeleton_lw))[0]
    lines = {
        role: ax.plot([], [], [], **line_style(role, skeleton_lw if role == "link" else line_lw))[0]
        for role in drawer.roles("line")
    }
    markers = {
        role: ax.plot([], [], [], **marker_style(role, 4))[0] for role in drawer.roles("marker")
    }
    tip = ax.plot([], [], [], **TIP_STYLE)[0]
    axes_lines = [ax.plot([], [], [], color=c, lw=1.8, zorder=8)[0] for c in FRAME_COLORS]
    ax.legend(
        handles=[
            Line2D([], [], color="tab:blue", lw=1.2, label="desired path"),
            Line2D([], [], color="tab:red", ls="--", lw=1.1, label="end effector"),
            *(
                Line2D([], [], color=c, lw=1.8, label=n)
                for c, n in zip(FRAME_COLORS, frame_axis_names(frame), strict=True)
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
        pose = poses[k]
        polys.set_verts(pose.polygons)
        skeleton.set_data_3d(*pose.skeleton.T)
        for role, line in lines.items():
            line.set_data_3d(*pose.lines[role].T)
        for role, marker in markers.items():
            marker.set_data_3d(*pose.markers[role].T)
        tip.set_data_3d(*pose.tip[:, None])
        shown = trace_idx[trace_idx <= k]
        pts = np.concatenate([p[shown], p[k : k + 1]])
        trace.set_data_3d(*pts.T)
        for j, line in enumerate(axes_lines):
            seg = np.array([r[k], r[k] + frame_len * S[k, :, j]])
            line.set_data_3d(*seg.T)
        title.set_text(run_title(scenario_name, f"t = {t[k]:6.2f} s"))

    # In the order of drawing: blitting draws them one by one, zorder does not sort them.
    moving = [
        trace,
        polys,
        skeleton,
        *lines.values(),
        *markers.values(),
        tip,
        *axes_lines,
        title,
    ]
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
