"""A MuJoCo run drawn by MuJoCo's own renderer, headless: an animated GIF.

:func:`render_mujoco_animation` replays the ``qpos`` a
:class:`~pathfollow.sim.mujoco_plant.MujocoPlant` kept
(:meth:`~pathfollow.sim.mujoco_plant.MujocoPlant.qpos_history`) through MuJoCo's OpenGL
renderer, off screen: the robot as MuJoCo simulates it (wheels, casters, the floor), a
camera that follows the base, the desired path and the end effector's trace. Without a
working OpenGL backend it returns ``None`` and the caller draws the run with the
matplotlib animation instead (:func:`pathfollow.viz.animation.write_animation`).

*Which backend.* MuJoCo fixes its OpenGL backend when it is first imported (the
``MUJOCO_GL`` environment variable; unset on Linux it is GLFW, which needs a display), and
PyOpenGL fixes its platform on its own first import, so neither can be switched later in a
process, and the plant has long imported MuJoCo by the time a run is drawn. So
:func:`mujoco_gl_backend` tries each headless backend (EGL, then OSMesa) in a child
process first (a broken driver can crash the process that tries it) and uses the first
that renders a test scene, creating its context directly (``mujoco.egl`` /
``mujoco.osmesa``) rather than through :class:`mujoco.Renderer`, which would take the
import-time choice. ``MUJOCO_GL`` set by the user is the only backend tried.
"""

from __future__ import annotations

import functools
import importlib
import itertools
import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from PIL import Image

from pathfollow.sim.io import atomic_path

if TYPE_CHECKING:
    import mujoco

    from pathfollow.sim.mujoco_model import MujocoBuild
    from pathfollow.sim.mujoco_plant import MujocoPlant

__all__ = ["mujoco_gl_backend", "mujoco_gl_reason", "render_mujoco_animation"]

#: Headless backends, in the order they are tried.
HEADLESS_BACKENDS: tuple[str, ...] = ("egl", "osmesa")
#: Values of ``MUJOCO_GL`` that switch rendering off (MuJoCo's own list).
_DISABLED = ("disable", "disabled", "off", "false", "0")
# A child process that renders a red sphere with the backend named in MUJOCO_GL and exits
# 0 only if the picture is not blank; MUJOCO_GL is read at its `import mujoco`.
_PROBE = """
import sys
import mujoco
xml = ('<mujoco><worldbody><light pos="0 0 3"/>'
       '<geom type="sphere" size=".2" rgba="1 0 0 1"/></worldbody></mujoco>')
model = mujoco.MjModel.from_xml_string(xml)
data = mujoco.MjData(model)
mujoco.mj_forward(model, data)
with mujoco.Renderer(model, 48, 64) as renderer:
    renderer.update_scene(data)
    image = renderer.render()
sys.exit(0 if image.std() > 1.0 else 3)
"""
_PROBE_TIMEOUT = 60.0
# Colours (RGBA) of what is drawn over MuJoCo's own geoms; as in the matplotlib figures:
# the desired path blue, the end effector's trace red.
_PATH_RGBA = (0.12, 0.47, 0.71, 1.0)
_TRACE_RGBA = (0.84, 0.15, 0.16, 1.0)
# At most this many capsules draw the path and the trace: more are invisible in a GIF and
# each costs a draw call per frame.
_MAX_PATH_SEGMENTS = 400
_LINK_RGBA = (0.96, 0.55, 0.12, 1.0)
_JOINT_RGBA = (0.25, 0.25, 0.25, 1.0)
_RAIL_RGBA = (0.55, 0.55, 0.6, 1.0)
_MAX_TRACE_SEGMENTS = 600


def _probe_in_child(backend: str) -> str | None:
    """None if ``backend`` renders in a child process, else why not (one line)."""
    env = dict(os.environ, MUJOCO_GL=backend)
    env.pop("PYOPENGL_PLATFORM", None)  # mujoco.egl / mujoco.osmesa set it themselves
    try:
        done = subprocess.run(
            [sys.executable, "-c", _PROBE],
            env=env,
            capture_output=True,
            text=True,
            timeout=_PROBE_TIMEOUT,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"probe failed: {exc}"
    if done.returncode == 0:
        return None
    if done.returncode == 3:
        return "renders a blank image"
    lines = [ln for ln in done.stderr.strip().splitlines() if ln.strip()]
    return lines[-1][:200] if lines else f"exit status {done.returncode}"


def _context_class(backend: str) -> Any:
    """The GLContext class of ``backend`` usable in this process.

    Raises
    ------
    RuntimeError
        PyOpenGL is already set up for another platform here, or the backend's module
        does not import.
    """
    import mujoco

    current = getattr(mujoco, "GLContext", None)
    if isinstance(current, type) and current.__module__ == f"mujoco.{backend}":
        return current
    platform = os.environ.get("PYOPENGL_PLATFORM", "")
    if backend in HEADLESS_BACKENDS and platform and platform.lower() != backend:
        raise RuntimeError(f"PyOpenGL is already set up for {platform!r} in this process")
    try:
        return importlib.import_module(f"mujoco.{backend}").GLContext
    except (ImportError, AttributeError, OSError) as exc:
        raise RuntimeError(f"mujoco.{backend} does not import: {exc}") from exc


@functools.cache
def _probe() -> tuple[str | None, str]:
    """The backend that works here and why (or why none does); probed once per process."""
    chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
    if chosen in _DISABLED:
        return None, f"MUJOCO_GL={chosen} switches MuJoCo's rendering off"
    candidates: Sequence[str] = (chosen,) if chosen else HEADLESS_BACKENDS
    failures = []
    for backend in candidates:
        why = _probe_in_child(backend)
        if why is None:
            try:
                _context_class(backend)
                _Offscreen.test(backend)
            except Exception as exc:  # anything the driver raises means: not here
                why = f"works in a fresh process but not in this one: {exc}"
        if why is None:
            return backend, f"{backend}: renders headless"
        failures.append(f"{backend}: {why}")
    return None, "no OpenGL backend renders here (" + "; ".join(failures) + ")"


def mujoco_gl_backend() -> str | None:
    """The OpenGL backend MuJoCo renders with in this process (``"egl"``, ``"osmesa"``, or
    the user's ``MUJOCO_GL``), or None when none works (see :func:`mujoco_gl_reason`).

    Probed once per process (a child process per backend, then a test scene here; about
    a second), then cached.
    """
    return _probe()[0]


def mujoco_gl_reason() -> str:
    """Why :func:`mujoco_gl_backend` gave what it gave (each backend's failure, if any)."""
    return _probe()[1]


class _Offscreen:
    """MuJoCo's offscreen rendering on a context of a given backend (what
    :class:`mujoco.Renderer` does, with the backend chosen here, not at import)."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int, backend: str) -> None:
        import mujoco

        self._gl = _context_class(backend)(width, height)
        self._gl.make_current()
        # The text a constant fraction of the frame: MuJoCo's font sizes are in pixels.
        font = (
            mujoco.mjtFontScale.mjFONTSCALE_150
            if height >= 400
            else mujoco.mjtFontScale.mjFONTSCALE_100
        )
        self.context = mujoco.MjrContext(model, font.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self.context)
        self.rect = mujoco.MjrRect(0, 0, width, height)
        self._rgb = np.zeros((height, width, 3), dtype=np.uint8)

    def render(self, scene: mujoco.MjvScene, text: tuple[str, str] | None = None) -> np.ndarray:
        """The scene as an image (height, width, 3) uint8, top row first."""
        import mujoco

        self._gl.make_current()
        mujoco.mjr_render(self.rect, scene, self.context)
        if text is not None:
            mujoco.mjr_overlay(
                mujoco.mjtFont.mjFONT_NORMAL,
                mujoco.mjtGridPos.mjGRID_TOPLEFT,
                self.rect,
                text[0],
                text[1],
                self.context,
            )
        mujoco.mjr_readPixels(self._rgb, None, self.rect, self.context)
        return np.flipud(self._rgb).copy()  # OpenGL's first row is the bottom one

    def close(self) -> None:
        self._gl.make_current()
        self.context.free()
        self._gl.free()

    @staticmethod
    def test(backend: str) -> None:
        """Render a test scene here; raise if it is blank."""
        import mujoco

        xml = (
            '<mujoco><worldbody><light pos="0 0 3"/>'
            '<geom type="sphere" size=".2" rgba="1 0 0 1"/></worldbody></mujoco>'
        )
        model = mujoco.MjModel.from_xml_string(xml)
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        scene = mujoco.MjvScene(model, maxgeom=100)
        camera = mujoco.MjvCamera()
        mujoco.mjv_defaultFreeCamera(model, camera)
        mujoco.mjv_updateScene(
            model, data, mujoco.MjvOption(), None, camera, mujoco.mjtCatBit.mjCAT_ALL, scene
        )
        off = _Offscreen(model, 64, 48, backend)
        try:
            image = off.render(scene)
        finally:
            off.close()
        if not image.std() > 1.0:
            raise RuntimeError("the test scene renders blank")


def _render_spec(build: MujocoBuild, width: int, height: int, qpos: np.ndarray) -> mujoco.MjSpec:
    """The plant's model, for pictures only: a chequered floor, brighter light, an offscreen
    buffer of the frame's size, coloured arm links, and a rail for each prismatic joint
    over the stroke it makes in ``qpos`` (K, nq). Only geoms without mass or contact are
    added, nothing that moves, so the plant's ``qpos`` fits the compiled result."""
    import mujoco

    from pathfollow.sim.mujoco_model import BASE_BODY, FLOOR_GEOM

    spec = build.spec.copy()
    spec.visual.global_.offwidth = max(int(width), 640)
    spec.visual.global_.offheight = max(int(height), 480)
    # The headlight alone, a little stronger than MuJoCo's default: no light to place,
    # and the robot is lit from the camera wherever the camera follows it.
    spec.visual.headlight.ambient = np.array([0.35, 0.35, 0.35])
    spec.visual.headlight.diffuse = np.array([0.65, 0.65, 0.65])
    spec.visual.headlight.specular = np.array([0.1, 0.1, 0.1])
    tex = spec.add_texture()
    tex.name = "floor_grid"
    tex.type = mujoco.mjtTexture.mjTEXTURE_2D
    tex.builtin = mujoco.mjtBuiltin.mjBUILTIN_CHECKER
    tex.rgb1 = np.array([0.95, 0.95, 0.95])
    tex.rgb2 = np.array([0.86, 0.86, 0.86])
    tex.width = tex.height = 256
    mat = spec.add_material()
    mat.name = "floor_grid"
    textures = list(mat.textures)
    textures[int(mujoco.mjtTextureRole.mjTEXROLE_RGB)] = "floor_grid"
    mat.textures = textures
    # Two repeats a metre of a 2 x 2 checker: 0.25 m checks, against which motion reads.
    mat.texrepeat = np.array([2.0, 2.0])
    mat.texuniform = True
    floor = spec.geom(FLOOR_GEOM)
    floor.material = "floor_grid"
    floor.rgba = np.array([1.0, 1.0, 1.0, 1.0])
    # The arm's drawing geoms (a ball per joint, a rod to twice the centre of mass) are
    # MuJoCo's default grey and 15 mm thin: coloured and thickened here to read at GIF
    # size, joints dark and links orange as in the matplotlib drawings.
    for name in build.body_names[1:]:
        for geom in spec.body(name).geoms:
            if geom.type == mujoco.mjtGeom.mjGEOM_CAPSULE:
                geom.size = np.array([max(float(geom.size[0]), 0.025), 0.0, 0.0])
                geom.rgba = np.array(_LINK_RGBA)
            else:
                geom.rgba = np.array(_JOINT_RGBA)
    # Bones: the model's geoms sit at each joint and along each body's centre of mass,
    # nothing joins a joint to the next (a URDF arm's links are offsets between joints),
    # so each body's origin is joined to its parent's; from the platform's top for the
    # first joint. Drawing only: no mass, no contact.
    tree = build.tree
    for k, arm in enumerate(tree.arm):
        parent = spec.body(BASE_BODY if arm.parent < 0 else tree.arm[arm.parent].name)
        start = np.zeros(3)
        if arm.parent < 0:
            start = np.array([arm.pos[0], arm.pos[1], min(float(arm.pos[2]), tree.wheel_radius)])
        if np.linalg.norm(np.asarray(arm.pos) - start) < 1e-6:
            continue
        bone = parent.add_geom()
        bone.name = f"bone_{k}"
        bone.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        bone.fromto = np.concatenate([start, np.asarray(arm.pos, dtype=float)])
        bone.size = np.array([0.02, 0.0, 0.0])
        bone.contype = bone.conaffinity = 0
        bone.mass = 0.0
        bone.rgba = np.array(_RAIL_RGBA)
    # A slide joint moves its body along a rail that MuJoCo's model does not draw (the
    # body's own geoms ride on it): without one the reference robot's carriage and link 3
    # float above the platform. Drawn on the parent, over the stroke of this run.
    m = build.model
    for name in build.arm_joints:
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        if m.jnt_type[jid] != mujoco.mjtJoint.mjJNT_SLIDE:
            continue
        child = m.jnt_bodyid[jid]
        stroke = qpos[:, m.jnt_qposadr[jid]]
        lo, hi = min(0.0, float(stroke.min())), max(0.0, float(stroke.max()))
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, m.body_quat[child])
        axis = rot.reshape(3, 3) @ m.jnt_axis[jid]
        origin = m.body_pos[child] + rot.reshape(3, 3) @ m.jnt_pos[jid]
        rail = spec.body(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.body_parentid[child]))
        rail = rail if rail is not None else spec.worldbody
        geom = rail.add_geom()
        geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        geom.fromto = np.concatenate([origin + lo * axis, origin + hi * axis])
        geom.size = np.array([0.02, 0.0, 0.0])
        geom.contype = geom.conaffinity = 0
        geom.mass = 0.0
        geom.rgba = np.array(_RAIL_RGBA)
    return spec


def _polyline(points: np.ndarray, max_segments: int) -> np.ndarray:
    """``points`` (M, 3) thinned to at most ``max_segments + 1``, the last one kept."""
    if points.shape[0] <= max_segments + 1:
        return points
    idx = np.unique(np.linspace(0, points.shape[0] - 1, max_segments + 1).round().astype(int))
    return points[idx]


def _add_capsules(
    scene: mujoco.MjvScene, points: np.ndarray, radius: float, rgba: Sequence[float]
) -> None:
    """Capsules from each point of ``points`` (M, 3) to the next, as user geoms of
    ``scene``, as many as it has room for."""
    import mujoco

    rgba_arr = np.asarray(rgba, dtype=np.float32)
    eye = np.eye(3).ravel()
    for a, b in itertools.pairwise(points):
        if scene.ngeom >= scene.maxgeom:
            return
        if not np.any(b - a):
            continue
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(
            geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), eye, rgba_arr
        )
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, radius, a, b)
        scene.ngeom += 1


def _reach(
    model: mujoco.MjModel, data: mujoco.MjData, qpos: np.ndarray, base: int, site: int
) -> float:
    """Radius (m) of the robot about the camera's target (halfway from the platform to the
    end effector): the largest distance of a body origin or the end effector from it over
    the configurations ``qpos`` (F, nq)."""
    import mujoco

    reach = 0.0
    for row in qpos:
        data.qpos[:] = row
        mujoco.mj_kinematics(model, data)
        target = 0.5 * (data.xpos[base] + data.site_xpos[site])
        points = np.vstack([data.xpos[1:], data.site_xpos[site][None]])
        reach = max(reach, float(np.linalg.norm(points - target, axis=1).max()))
    return reach


def _frame_indices(times: np.ndarray, fps: float) -> np.ndarray:
    """Indices of the samples nearest to instants ``1 / fps`` apart (the last included)."""
    n = int(np.floor((times[-1] - times[0]) * fps + 1e-9)) + 1
    instants = times[0] + np.arange(n) / fps
    if times[-1] - instants[-1] > 0.5 / fps:
        instants = np.append(instants, times[-1])
    idx = np.clip(np.searchsorted(times, instants), 0, times.size - 1)
    prev = np.clip(idx - 1, 0, times.size - 1)
    nearer = np.abs(times[prev] - instants) < np.abs(times[idx] - instants)
    return np.unique(np.where(nearer, prev, idx))


def _gif(frames: list[np.ndarray], out: Path, fps: float) -> None:
    """Frames (height, width, 3) uint8 as a looping GIF at ``out``, written atomically.

    One palette for all, taken from the first, middle and last frames together: per-frame
    palettes would make the floor and the robot flicker from frame to frame.
    """
    picks = [frames[0], frames[len(frames) // 2], frames[-1]]
    palette = Image.fromarray(np.concatenate(picks, axis=0)).quantize(
        colors=256, method=Image.Quantize.MEDIANCUT
    )
    images = [
        Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames
    ]
    with atomic_path(out, suffix=".gif") as tmp:
        images[0].save(
            tmp,
            format="GIF",  # the temporary name ends in .tmp
            save_all=True,
            append_images=images[1:],
            duration=max(20, round(1000 / fps)),
            loop=0,
        )


def render_mujoco_animation(
    plant_or_build: MujocoPlant | MujocoBuild,
    times: np.ndarray,
    qpos: np.ndarray,
    out: str | os.PathLike[str],
    *,
    fps: float = 25,
    width: int = 640,
    height: int = 480,
    path_xyz: np.ndarray | None = None,
    title: str = "",
    distance: float | None = None,
    azimuth: float = 150.0,
    elevation: float = -25.0,
) -> Path | None:
    """Render a MuJoCo run to an animated GIF with MuJoCo's renderer, off screen.

    Frames are the recorded samples nearest to instants ``1 / fps`` apart (and the last
    one), played in real time. The camera tracks the platform (MuJoCo's tracking camera:
    it keeps its distance and angles while looking at the platform's subtree centre of
    mass). The desired path (blue) and the end effector's trace up to the frame (red) are
    drawn as thin capsules; the time is written in the top-left corner.

    Parameters
    ----------
    plant_or_build : MujocoPlant or MujocoBuild
        The plant that ran (its :attr:`~pathfollow.sim.mujoco_plant.MujocoPlant.build`)
        or the build itself.
    times : numpy.ndarray, shape (K,)
        Sample times (s), increasing (:meth:`MujocoPlant.qpos_history`).
    qpos : numpy.ndarray, shape (K, nq)
        MuJoCo's ``qpos`` at those times.
    out : path-like
        Destination ``.gif``; written to a temporary file beside it, then renamed.
    fps : float
        Frames per second (of the run's time, so the GIF plays in real time).
    width, height : int
        Frame size in pixels.
    path_xyz : numpy.ndarray, shape (M, 3), optional
        The desired path (e.g. ``d_des`` of the trajectory); none drawn without it.
    title : str
        Written above the time in the corner (e.g. the scenario's name).
    distance : float, optional
        Camera distance from the tracked point (m); default from the robot's size.
    azimuth, elevation : float
        Camera angles (degrees), held while it follows the base.

    Returns
    -------
    pathlib.Path or None
        ``out``, or None when no OpenGL backend renders in this process
        (:func:`mujoco_gl_reason` says why): nothing is written, and the caller falls back
        to :func:`pathfollow.viz.animation.write_animation`.

    Raises
    ------
    ValueError
        ``times`` and ``qpos`` of the wrong shapes, empty, or not increasing.
    """
    import mujoco

    from pathfollow.sim.mujoco_model import BASE_BODY

    build = getattr(plant_or_build, "build", plant_or_build)
    times = np.asarray(times, dtype=float)
    qpos = np.asarray(qpos, dtype=float)
    nq = int(build.model.nq)
    if times.ndim != 1 or times.size == 0 or qpos.shape != (times.size, nq):
        raise ValueError(
            f"times (K,) and qpos (K, {nq}) expected, got {times.shape} and {qpos.shape}"
        )
    if np.any(np.diff(times) < 0) or not np.all(np.isfinite(times)):
        raise ValueError("times must be finite and increasing")
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps!r}")
    backend = mujoco_gl_backend()
    if backend is None:
        return None

    model = _render_spec(build, width, height, qpos[np.all(np.isfinite(qpos), axis=1)]).compile()
    data = mujoco.MjData(model)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "end_effector")
    # Drop samples MuJoCo lost (a plant reset after an instability leaves none, but a
    # caller's array may carry NaN rows): a picture of a non-finite state is nothing.
    keep = np.all(np.isfinite(qpos), axis=1)
    times, qpos = times[keep], qpos[keep]
    if times.size == 0:
        raise ValueError("qpos has no finite row")

    # The end effector at a bounded subsample of the run plus every frame's sample.
    frames = _frame_indices(times, float(fps))
    trace_idx = np.union1d(
        np.unique(np.linspace(0, times.size - 1, min(times.size, 4 * _MAX_TRACE_SEGMENTS)))
        .round()
        .astype(int),
        frames,
    )
    ee = np.zeros((trace_idx.size, 3))
    for i, k in enumerate(trace_idx):
        data.qpos[:] = qpos[k]
        mujoco.mj_kinematics(model, data)
        ee[i] = data.site_xpos[site]

    path = None if path_xyz is None else np.asarray(path_xyz, dtype=float).reshape(-1, 3)
    if path is not None:
        path = _polyline(path[np.all(np.isfinite(path), axis=1)], _MAX_PATH_SEGMENTS)
    base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, BASE_BODY)
    reach = _reach(model, data, qpos[frames], base, site)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    # Far enough to hold the robot, with the platform's half-length (~the half-track)
    # beyond the body origins: the 45 degree field of view holds a radius R at 2.4 R.
    size = reach + build.tree.half_track
    camera.distance = float(distance) if distance is not None else 2.8 * max(size, 0.5)
    camera.azimuth, camera.elevation = float(azimuth), float(elevation)
    option = mujoco.MjvOption()
    scene = mujoco.MjvScene(
        model, maxgeom=model.ngeom + _MAX_PATH_SEGMENTS + _MAX_TRACE_SEGMENTS + 16
    )
    # Shadows and reflections double the (software) rendering time and add nothing here.
    scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
    scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
    # Lines about 2 px wide at 480 px whatever the distance (MuJoCo's fovy is 45 degrees).
    radius = 0.002 * camera.distance * 480.0 / max(int(height), 1)

    images = []
    off = _Offscreen(model, int(width), int(height), backend)
    try:
        for k in frames:
            data.qpos[:] = qpos[k]
            data.time = times[k]
            mujoco.mj_kinematics(model, data)
            # The camera follows the base: it looks halfway from the platform to the end
            # effector, so that both stay in the frame.
            camera.lookat[:] = 0.5 * (data.xpos[base] + data.site_xpos[site])
            mujoco.mjv_updateScene(
                model, data, option, None, camera, mujoco.mjtCatBit.mjCAT_ALL, scene
            )
            if path is not None:
                _add_capsules(scene, path, radius, _PATH_RGBA)
            shown = ee[trace_idx <= k]
            _add_capsules(scene, _polyline(shown, _MAX_TRACE_SEGMENTS), radius, _TRACE_RGBA)
            clock = f"t = {times[k]:5.2f} s"
            images.append(off.render(scene, (f"{title}\n{clock}" if title else clock, "")))
    finally:
        off.close()
    out = Path(out)
    _gif(images, out, float(fps))
    return out
