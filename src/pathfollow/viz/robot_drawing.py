"""Any mobile manipulator drawn from its model, and the static snapshot figure.

A model describes its own picture (:class:`pathfollow.robot.description.MobileManipulator`):
the world poses of its skeleton's frames (``frame_transforms(q)``, ``frame_parents``),
simple shapes fixed to those frames (``visuals``) and its end effector
(``guidance_point(q)``). :class:`RobotDrawer` evaluates the frames of many configurations
in one compiled, vmapped call per model and turns them into what matplotlib draws:

* the skeleton, a thick line from each frame's origin to its parent's. Where the platform
  has shapes, its body stands for the segments that leave the platform frame (which lies
  on the floor, below or inside that body); a platform without shapes shows them;
* boxes as their six faces; cylinders of the body and the wheels, and stout ones of the
  arm, as discs (zero length) or tubes of polygons; slender link and tool cylinders as
  lines along their axes; spheres as markers (small ones) or three crossed discs;
* the end effector as a red dot.

Colours follow each shape's role (:data:`ROLE_STYLES`). For the reference robot this is the
paper's Fig. 12: the platform box, the two wheel discs, the column of links 1-2 from the
box's lid up to the carriage, and link 3 to the end effector.

Both the run figures (``robot-snapshots.png``) and the animation draw the robot from here.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from pathfollow.viz.style import (
    DPI,
    FRAME_COLORS,
    frame_axis_names,
    label_3d,
    load_trajectory,
    run_title,
    save_figure,
    set_3d_box,
)

if TYPE_CHECKING:
    from pathfollow.robot.description import MobileManipulator

__all__ = [
    "ROBOT_COLORS",
    "ROLE_STYLES",
    "RobotDrawer",
    "RobotPose",
    "RoleStyle",
    "default_model",
    "write_snapshot",
]

_BODY_FACE = "#9fb3c8"
_BODY_EDGE = "#3b4a5a"
_WHEEL_FACE = "#222222"
COLUMN_COLOR = "#4d4d4d"
LINK3_COLOR = "#e08a1e"
#: The skeleton's colour (the reference robot's column of links 1-2).
SKELETON_COLOR = COLUMN_COLOR
#: Polygons per circle (wheel discs, tube sections).
_CIRCLE_SEGMENTS = 20
# A cylinder at least this many diameters long is drawn as a line along its axis (a link
# rod); a stouter one as a tube, which a line of fixed width would misrepresent.
_SLENDER = 4.0
# Margin (m) the scene keeps around the platform's footprint, so that no pose touches the
# panes of the 3D box.
_SCENE_CLEARANCE = 0.1
# Spheres up to this radius (m) are joint-sized: a marker reads better than polygons.
_MARKER_RADIUS = 0.03
# Where the skeleton and the shapes sit in the drawing order (computed_zorder=False).
ZORDER: dict[str, float] = {
    "polygons": 3.0,
    "skeleton": 4.0,
    "lines": 5.0,
    "markers": 6.0,
    "tip": 7.0,
}
ROLES: tuple[str, ...] = ("body", "wheel", "link", "tool")


class RoleStyle(NamedTuple):
    """The colours of the shapes of one role.

    Attributes
    ----------
    face, edge : str
        Polygons' fill and outline.
    line : str
        Slender cylinders drawn as lines.
    marker_face, marker_edge : str
        Small spheres drawn as markers.
    """

    face: str
    edge: str
    line: str
    marker_face: str
    marker_edge: str


#: Colours by :attr:`Visual.role` (an unknown role is drawn as ``"link"``).
ROLE_STYLES: dict[str, RoleStyle] = {
    "body": RoleStyle(_BODY_FACE, _BODY_EDGE, _BODY_EDGE, _BODY_FACE, _BODY_EDGE),
    "wheel": RoleStyle(_WHEEL_FACE, "#000000", _WHEEL_FACE, _WHEEL_FACE, "#000000"),
    "link": RoleStyle(COLUMN_COLOR, "#000000", COLUMN_COLOR, "white", "k"),
    "tool": RoleStyle(LINK3_COLOR, "#000000", LINK3_COLOR, LINK3_COLOR, "k"),
}
#: Colours of the robot's parts (the GIF's palette keeps them exact; black and white are
#: reserved there anyway).
ROBOT_COLORS: tuple[str, ...] = (_BODY_FACE, _BODY_EDGE, _WHEEL_FACE, COLUMN_COLOR, LINK3_COLOR)


def default_model() -> MobileManipulator:
    """The reference robot with the parameters of docs/robots.md (what ``model=None`` draws)."""
    from pathfollow.robot.reference_robot import unicycle_rpr

    return unicycle_rpr()


class RobotPose(NamedTuple):
    """The robot's drawable pieces at one configuration (world coordinates, metres).

    Polylines are ``(K, 3)`` arrays whose separate pieces are divided by a row of NaN
    (matplotlib breaks a line there), so each kind of piece is one artist.

    Attributes
    ----------
    polygons : list of numpy.ndarray
        Faces of the boxes, discs and tubes, each ``(k, 3)``.
    face_colors, edge_colors : list of str
        One per polygon.
    skeleton : numpy.ndarray, shape (K, 3)
        The skeleton as polylines: each frame's origin joined to its parent's (without
        the platform frame's segments when the platform has shapes).
    lines : dict of str to numpy.ndarray
        Role -> the slender cylinders' axes, ``(K, 3)``.
    markers : dict of str to numpy.ndarray
        Role -> the small spheres' centres, ``(k, 3)``.
    tip : numpy.ndarray, shape (3,)
        The end effector ``guidance_point(q)``.
    top : numpy.ndarray, shape (3,)
        The origin of the last frame (the end of the chain), where labels go.
    """

    polygons: list[np.ndarray]
    face_colors: list[str]
    edge_colors: list[str]
    skeleton: np.ndarray
    lines: dict[str, np.ndarray]
    markers: dict[str, np.ndarray]
    tip: np.ndarray
    top: np.ndarray


class _Shape(NamedTuple):
    """One visual as points in its frame and what to make of them."""

    frame: int
    kind: str  # "polygons", "line" or "marker"
    role: str
    points: np.ndarray  # (k, 4) homogeneous, in the frame's coordinates
    faces: tuple[tuple[int, ...], ...]  # polygons: indices into points


_BOX_FACES = ((0, 1, 2, 3), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7))


def _circle(radius: float, axes: tuple[int, int], offset: float = 0.0) -> np.ndarray:
    """A polygon of the circle of ``radius`` in the plane of two local axes, shape (k, 3)."""
    ang = np.linspace(0.0, 2.0 * np.pi, _CIRCLE_SEGMENTS, endpoint=False)
    out = np.zeros((ang.size, 3))
    out[:, axes[0]] = radius * np.cos(ang)
    out[:, axes[1]] = radius * np.sin(ang)
    normal = 3 - axes[0] - axes[1]
    out[:, normal] = offset
    return out


def _local_shape(shape: str, size: Sequence[float], role: str) -> tuple[str, np.ndarray, tuple]:
    """Kind, points (k, 3) in the visual's own coordinates and polygon indices of a visual."""
    size = tuple(float(s) for s in size)
    if shape == "box":
        hx, hy, hz = (0.5 * s for s in size)
        corners = np.array(
            [
                (a * hx, c * hy, z * hz)
                for z in (-1, 1)
                for a, c in ((-1, -1), (1, -1), (1, 1), (-1, 1))
            ],
            dtype=float,
        )
        return "polygons", corners, _BOX_FACES
    if shape == "cylinder":
        radius, length = size[0], size[1]
        if role in ("link", "tool") and length >= _SLENDER * 2.0 * radius:
            return "line", np.array([[0.0, 0.0, -0.5 * length], [0.0, 0.0, 0.5 * length]]), ()
        k = _CIRCLE_SEGMENTS
        if length <= 0.0:
            return "polygons", _circle(radius, (0, 1)), (tuple(range(k)),)
        ends = np.concatenate(
            [_circle(radius, (0, 1), -0.5 * length), _circle(radius, (0, 1), 0.5 * length)]
        )
        sides = tuple((i, (i + 1) % k, k + (i + 1) % k, k + i) for i in range(k))
        return "polygons", ends, (tuple(range(k)), tuple(range(k, 2 * k)), *sides)
    if shape == "sphere":
        radius = size[0]
        if radius <= _MARKER_RADIUS:
            return "marker", np.zeros((1, 3)), ()
        k = _CIRCLE_SEGMENTS
        discs = np.concatenate([_circle(radius, axes) for axes in ((0, 1), (1, 2), (2, 0))])
        return "polygons", discs, tuple(tuple(range(j * k, (j + 1) * k)) for j in range(3))
    raise ValueError(f"unknown visual shape {shape!r} (box, cylinder or sphere)")


def _polylines(segments: Sequence[tuple[int, int]]) -> list[list[int]]:
    """Join parent -> child segments into chains where one ends where the next starts."""
    chains: list[list[int]] = []
    for parent, child in segments:
        if chains and chains[-1][-1] == parent:
            chains[-1].append(child)
        else:
            chains.append([parent, child])
    return chains


def _join(pieces: Sequence[np.ndarray]) -> np.ndarray:
    """Pieces (k_i, 3) joined into one polyline with NaN rows between them, shape (K, 3)."""
    if not pieces:
        return np.zeros((0, 3))
    gap = np.full((1, 3), np.nan)
    out = [pieces[0]]
    for piece in pieces[1:]:
        out += [gap, piece]
    return np.concatenate(out)


_EVALUATE: Any = None
#: Rows per call of the compiled frames (a figure draws from a few to a few thousand).
_BLOCK = 256


def _evaluate(model: MobileManipulator, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``frame_transforms`` (n, n_f, 4, 4) and ``guidance_point`` (n, 3) of ``q`` (n, n_q).

    One compiled, vmapped function serves every model (equinox compiles it once per model
    structure); the rows go through it in blocks of one width, the last block padded, so
    that every sample count a figure asks for shares one compilation.
    """
    global _EVALUATE
    if _EVALUATE is None:
        # Imported here: equinox must come after pathfollow.configure(), and plotting a
        # saved trajectory should not need it until a robot is drawn.
        import equinox as eqx
        import jax

        def frames(model: MobileManipulator, q: Any) -> tuple[Any, Any]:
            return jax.vmap(model.frame_transforms)(q), jax.vmap(model.guidance_point)(q)

        _EVALUATE = eqx.filter_jit(frames)
    q = np.asarray(q, dtype=float).reshape(-1, model.n_q)
    n = q.shape[0]
    transforms, tips = [], []
    for start in range(0, max(n, 1), _BLOCK):
        block = q[start : start + _BLOCK] if n else np.zeros((1, model.n_q))
        padded = np.concatenate([block, np.repeat(block[-1:], _BLOCK - len(block), axis=0)])
        t_block, tip_block = _EVALUATE(model, padded)
        transforms.append(np.asarray(t_block))
        tips.append(np.asarray(tip_block))
    return np.concatenate(transforms)[:n], np.concatenate(tips)[:n]


class RobotDrawer:
    """Draws one model: its skeleton, its visuals and its end effector.

    Parameters
    ----------
    model : MobileManipulator
        Anything with ``frame_transforms``, ``frame_parents``, ``visuals``,
        ``guidance_point`` and ``n_q`` (see :mod:`pathfollow.robot.description`).

    Raises
    ------
    ValueError
        A visual names a frame the model does not have, or an unknown shape.
    """

    def __init__(self, model: MobileManipulator) -> None:
        self.model = model
        self.parents = tuple(int(p) for p in model.frame_parents)
        n_f = len(self.parents)
        shapes = []
        for v in model.visuals:
            if not 0 <= int(v.frame) < n_f:
                raise ValueError(f"a visual is on frame {v.frame}; the model has {n_f} frames")
            role = v.role if v.role in ROLE_STYLES else "link"
            kind, local, faces = _local_shape(v.shape, v.size, role)
            placed = (
                np.asarray(v.placement, dtype=float)
                @ np.column_stack([local, np.ones(len(local))]).T
            )
            shapes.append(_Shape(int(v.frame), kind, role, placed.T, faces))
        self._shapes = tuple(shapes)
        # A platform body hides where its floor-level frame joins the arm: drawn, that
        # segment would stand out below or through the body.
        drawn = any(s.frame == 0 for s in shapes)
        self._chains = _polylines(
            [(p, c) for c, p in enumerate(self.parents) if p >= 0 and not (p == 0 and drawn)]
        )
        # The platform's footprint radius: turning on the spot it sweeps this disc.
        on_platform = [s.points[:, :2] for s in shapes if s.frame == 0]
        self.footprint = float(max((np.hypot(*pts.T).max() for pts in on_platform), default=0.0))

    def _world(self, transforms: np.ndarray) -> list[np.ndarray]:
        """Every shape's points in the world, each (n, k, 3)."""
        return [
            np.einsum("nij,kj->nki", transforms[:, s.frame], s.points)[..., :3]
            for s in self._shapes
        ]

    def points(self, q: np.ndarray) -> np.ndarray:
        """Every point of the drawings of the configurations ``q`` (n, n_q), shape (K, 3).

        For the limits of a scene: frame origins, shapes and end effectors, and around
        each platform position the disc its footprint sweeps when it turns, with a
        clearance (so the scene does not depend on the headings sampled).
        """
        transforms, tips = _evaluate(self.model, q)
        base = transforms[:, 0, :3, 3] * np.array([1.0, 1.0, 0.0])
        reach = (self.footprint + _SCENE_CLEARANCE) * np.array([1.0, 1.0, 0.0])
        pts = [transforms[:, :, :3, 3].reshape(-1, 3), tips, base + reach, base - reach]
        pts += [world.reshape(-1, 3) for world in self._world(transforms)]
        return np.concatenate(pts)

    def poses(self, q: np.ndarray) -> list[RobotPose]:
        """The drawable pieces of the robot at some configurations, all evaluated at once.

        Parameters
        ----------
        q : numpy.ndarray, shape (n, n_q) or (n_q,)
            The configurations to draw (only these: a figure's instants, not a whole run).

        Returns
        -------
        list of RobotPose
            One per row of ``q``.
        """
        transforms, tips = _evaluate(self.model, q)
        worlds = self._world(transforms)
        origins = transforms[:, :, :3, 3]
        out = []
        for i in range(transforms.shape[0]):
            polygons: list[np.ndarray] = []
            faces: list[str] = []
            edges: list[str] = []
            lines: dict[str, list[np.ndarray]] = {}
            markers: dict[str, list[np.ndarray]] = {}
            for s, world in zip(self._shapes, worlds, strict=True):
                style = ROLE_STYLES[s.role]
                pts = world[i]
                if s.kind == "polygons":
                    polygons += [pts[list(f)] for f in s.faces]
                    faces += [style.face] * len(s.faces)
                    edges += [style.edge] * len(s.faces)
                elif s.kind == "line":
                    lines.setdefault(s.role, []).append(pts)
                else:
                    markers.setdefault(s.role, []).append(pts)
            o = origins[i]
            out.append(
                RobotPose(
                    polygons=polygons,
                    face_colors=faces,
                    edge_colors=edges,
                    skeleton=_join([o[c] for c in self._chains]),
                    lines={r: _join(v) for r, v in lines.items()},
                    markers={r: np.concatenate(v) for r, v in markers.items()},
                    tip=tips[i],
                    top=o[-1],
                )
            )
        return out

    def roles(self, kind: str) -> tuple[str, ...]:
        """The roles that have shapes drawn as ``kind`` (``"line"`` or ``"marker"``), in
        :data:`ROLES` order: one artist each."""
        present = {s.role for s in self._shapes if s.kind == kind}
        return tuple(r for r in ROLES if r in present)


def scene_points(tr: Mapping[str, np.ndarray], path: np.ndarray, robot: np.ndarray) -> np.ndarray:
    """Every point the scene must contain over the run: path, end effector, robot extent.

    Parameters
    ----------
    tr
        Trajectory arrays (uses ``p``).
    path
        The desired path, shape (M, 3).
    robot
        Points of the robot's drawings along the run (:meth:`RobotDrawer.points`).

    Returns
    -------
    numpy.ndarray, shape (K, 3)
    """
    return np.concatenate([path, tr["p"], robot])


def extent_samples(t: np.ndarray, shown: np.ndarray, n: int = 500) -> np.ndarray:
    """Sample indices whose drawings bound the scene: ``n`` evenly spaced plus ``shown``.

    The robot's extent over the run is what fixes the scene's limits; a few hundred
    configurations bound it to within the robot's motion between two of them, at a
    fraction of the cost of the tens of thousands of samples of a run.
    """
    even = np.unique(np.linspace(0, t.size - 1, min(t.size, n)).astype(int))
    return np.unique(np.concatenate([even, np.asarray(shown, dtype=int)]))


def write_snapshot(
    traj: Mapping[str, Any],
    out_path: str | os.PathLike[str],
    *,
    model: MobileManipulator | None = None,
    path_xyz: np.ndarray | None = None,
    times: Sequence[float] | None = None,
    scenario_name: str = "",
    frame: str = "frenet",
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
    model : MobileManipulator, optional
        The robot that ran (its frames, shapes and sizes); the reference robot by default.
    path_xyz : numpy.ndarray, shape (M, 3), optional
        The dense desired path; defaults to the frame origins ``r``.
    times : sequence of float, optional
        Instants to draw (clipped to the run); five evenly spaced ones by default.
    scenario_name : str
        Shown in the title.
    frame : str
        The moving frame drawn at each instant (``"frenet"`` or ``"bishop"``), for the
        legend's names of its axes.
    dpi : float
        Resolution.
    elev, azim : float
        The camera.

    Returns
    -------
    pathlib.Path
        The destination.
    """
    model = model if model is not None else default_model()
    tr = load_trajectory(traj, sizes=(model.n_q, model.n_z))
    drawer = RobotDrawer(model)
    t, q, p, r, S = tr["t"], tr["q"], tr["p"], tr["r"], tr["S"]
    path = r if path_xyz is None else np.asarray(path_xyz, dtype=float)
    if times is None:
        times = np.linspace(t[0], t[-1], 5)
    times_arr = np.clip(np.asarray(times, dtype=float), t[0], t[-1])
    idx = np.unique(np.clip(np.searchsorted(t, times_arr), 0, t.size - 1))
    frame_len = 0.07 * float(np.ptp(path, axis=0).max() or 1.0)
    poses = drawer.poses(q[idx])

    fig = Figure(figsize=(9.0, 7.5), layout="constrained")
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    ax.plot(*path.T, color="tab:blue", lw=1.5, zorder=1, label="desired path")
    ax.plot(*p.T, color="tab:red", ls="--", lw=1.1, zorder=2, label="performed path")
    ax.plot(
        q[:, 0], q[:, 1], np.zeros(len(q)), color="0.6", lw=0.8, zorder=1, label="platform (x, y)"
    )
    all_polys, faces, edges = [], [], []
    for pose in poses:
        all_polys += pose.polygons
        faces += pose.face_colors
        edges += pose.edge_colors
    # The limits are set from the whole scene below; autoscaling here is wasted work.
    ax.add_collection3d(
        Poly3DCollection(
            all_polys, facecolors=faces, edgecolors=edges, linewidths=0.6, zorder=ZORDER["polygons"]
        ),
        autolim=False,
    )

    lw = {"skeleton": 4.0, "line": 3.0}
    for k, pose in zip(idx, poses, strict=True):
        _draw_pose(ax, pose, skeleton_lw=lw["skeleton"], line_lw=lw["line"], marker_size=3.5)
        for j, c in enumerate(FRAME_COLORS):
            seg = np.array([r[k], r[k] + frame_len * S[k, :, j]])
            ax.plot(*seg.T, color=c, lw=1.8, zorder=8)
        label_at = pose.top + np.array([0.0, 0.0, 0.12])
        ax.text(*label_at, f"t = {t[k]:.1f} s", fontsize=8, ha="center", zorder=9)
    robot = drawer.points(q[extent_samples(t, idx)])
    set_3d_box(ax, scene_points(tr, path, robot), pad=0.02, min_frac=0.25, zoom=1.2)
    label_3d(ax)
    ax.view_init(elev=elev, azim=azim)
    handles = [
        *ax.get_lines()[:3],
        *(
            Line2D([], [], color=c, lw=1.8, label=n)
            for c, n in zip(FRAME_COLORS, frame_axis_names(frame), strict=True)
        ),
    ]
    ax.legend(handles=handles, loc="upper left", fontsize=8)
    ax.set_title(run_title(scenario_name, "the mobile manipulator along the path"))
    return save_figure(fig, out_path, dpi=dpi, tight=True)


def line_style(role: str, width: float) -> dict[str, Any]:
    """Keyword arguments of the line drawing the slender cylinders of ``role``."""
    return {
        "color": ROLE_STYLES[role].line,
        "lw": width,
        "solid_capstyle": "round",
        "zorder": ZORDER["lines"],
    }


def marker_style(role: str, size: float) -> dict[str, Any]:
    """Keyword arguments of the markers of the small spheres of ``role``."""
    style = ROLE_STYLES[role]
    return {
        "ls": "none",
        "marker": "o",
        "ms": size,
        "mfc": style.marker_face,
        "mec": style.marker_edge,
        "zorder": ZORDER["markers"],
    }


def skeleton_style(width: float) -> dict[str, Any]:
    """Keyword arguments of the skeleton's line."""
    return {
        "color": SKELETON_COLOR,
        "lw": width,
        "solid_capstyle": "round",
        "zorder": ZORDER["skeleton"],
    }


#: The end effector's dot.
TIP_STYLE: dict[str, Any] = {
    "ls": "none",
    "marker": "o",
    "ms": 5,
    "color": "tab:red",
    "zorder": ZORDER["tip"],
}


def _draw_pose(
    ax: Any, pose: RobotPose, *, skeleton_lw: float, line_lw: float, marker_size: float
) -> None:
    """Add one pose's lines and markers to a 3D axes (its polygons go in one collection)."""
    if len(pose.skeleton):
        ax.plot(*pose.skeleton.T, **skeleton_style(skeleton_lw))
    for role in ROLES:
        if role in pose.lines:
            width = skeleton_lw if role == "link" else line_lw
            ax.plot(*pose.lines[role].T, **line_style(role, width))
    for role in ROLES:
        if role in pose.markers:
            ax.plot(*pose.markers[role].T, **marker_style(role, marker_size))
    ax.plot(*pose.tip[:, None], **TIP_STYLE)
