"""Robots of other sizes than the reference one, for the size-generic file and figure tests.

(A module with a unique name rather than ``conftest``, like :mod:`viz_synthetic`.)

:class:`ChainRobot` is a differential-drive platform carrying a chain of ``n_m`` joints: a
yaw joint on the platform, a vertical prismatic lift (optional), then pitch joints with
links of equal length. Only what the writers read is meant to be realistic (sizes, names,
frames, shapes, the end effector); the masses are placeholders that make the model
complete.
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from pathfollow.robot.description import MobileManipulator, RobotLabels, Visual, joint_labels

LINK = 0.25
WHEEL_R, HALF_TRACK = 0.1, 0.3


def _rot_z(a: jax.Array) -> jax.Array:
    c, s = jnp.cos(a), jnp.sin(a)
    return jnp.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot_y(a: jax.Array) -> jax.Array:
    c, s = jnp.cos(a), jnp.sin(a)
    return jnp.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _pose(rot: jax.Array, org: jax.Array) -> jax.Array:
    top = jnp.concatenate([rot, org[:, None]], axis=1)
    return jnp.concatenate([top, jnp.array([[0.0, 0.0, 0.0, 1.0]])], axis=0)


def _placement(
    translation: tuple[float, float, float], rotation: np.ndarray | None = None
) -> np.ndarray:
    out = np.eye(4)
    if rotation is not None:
        out[:3, :3] = rotation
    out[:3, 3] = translation
    return out


class ChainRobot(MobileManipulator):
    """Platform + yaw joint + (prismatic lift) + pitch joints; ``n_m`` joints in all.

    Frames: platform, one per joint, the end effector (``n_m + 2``), in a chain.
    """

    n_m: int = eqx.field(static=True)
    lift: bool = eqx.field(static=True, default=True)

    n_p: ClassVar[int] = 3
    n_eta: ClassVar[int] = 2

    @property
    def joint_names(self) -> tuple[str, ...]:
        names = ["yaw", "lift"] if self.lift else ["yaw"]
        names += [f"pitch_{k + 1}" for k in range(self.n_m - len(names))]
        return tuple(names)

    @property
    def labels(self) -> RobotLabels:
        return joint_labels(self.joint_names, tuple(n == "lift" for n in self.joint_names))

    def platform_G(self, q_p: jax.Array) -> jax.Array:
        c, s = jnp.cos(q_p[2]), jnp.sin(q_p[2])
        half, yaw = 0.5 * WHEEL_R, WHEEL_R / (2.0 * HALF_TRACK)
        return jnp.array([[half * c, half * c], [half * s, half * s], [yaw, -yaw]])

    def platform_B(self, q_p: jax.Array) -> jax.Array:
        c, s = jnp.cos(q_p[2]), jnp.sin(q_p[2])
        return jnp.array([[c, c], [s, s], [HALF_TRACK, -HALF_TRACK]]) / WHEEL_R

    def frame_transforms(self, q: jax.Array) -> jax.Array:
        return self._chain(q)

    def _chain(self, q: jax.Array) -> jax.Array:
        frame = _pose(_rot_z(q[2]), jnp.stack([q[0], q[1], 0.0 * q[0]]))
        frames = [frame]
        frame = frame @ _pose(_rot_z(q[3]), jnp.array([0.2, 0.0, 0.3]))
        frames.append(frame)
        for k, name in enumerate(self.joint_names[1:], start=1):
            qk = q[3 + k]
            if name == "lift":
                step = _pose(jnp.eye(3), jnp.stack([0.0 * qk, 0.0 * qk, 0.2 + qk]))
            else:
                offset = 0.0 if k == 1 or self.joint_names[k - 1] == "lift" else LINK
                step = _pose(_rot_y(qk), jnp.array([0.0, 0.0, offset]))
            frame = frame @ step
            frames.append(frame)
        frames.append(frame @ _pose(jnp.eye(3), jnp.array([0.0, 0.0, LINK])))
        return jnp.stack(frames)

    @property
    def frame_parents(self) -> tuple[int, ...]:
        return tuple(range(-1, self.n_m + 1))

    @property
    def visuals(self) -> tuple[Visual, ...]:
        wheel = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
        out = [
            Visual(0, _placement((0.0, 0.0, WHEEL_R)), "box", (0.6, 0.45, 0.15), "body"),
            Visual(
                0,
                _placement((0.0, -HALF_TRACK, WHEEL_R), wheel),
                "cylinder",
                (WHEEL_R, 0.04),
                "wheel",
            ),
            Visual(
                0,
                _placement((0.0, HALF_TRACK, WHEEL_R), wheel),
                "cylinder",
                (WHEEL_R, 0.04),
                "wheel",
            ),
            # A stout shoulder: a sphere too big for a marker, drawn as polygons.
            Visual(1, np.eye(4), "sphere", (0.08,), "link"),
        ]
        # Joint k moves frame k + 1; each pitch joint's link runs up its frame's z to the next.
        for k, name in enumerate(self.joint_names):
            if name == "lift":
                place = _placement((0.0, 0.0, -0.1))
                out.append(Visual(k + 1, place, "box", (0.08, 0.08, 0.2), "link"))
            elif name.startswith("pitch"):
                role = "tool" if k == self.n_m - 1 else "link"
                place = _placement((0.0, 0.0, 0.5 * LINK))
                out.append(Visual(k + 1, np.eye(4), "sphere", (0.02,), "link"))
                out.append(Visual(k + 1, place, "cylinder", (0.02, LINK), role))
        return tuple(out)

    def body_poses(self, q: jax.Array) -> tuple[jax.Array, jax.Array]:
        frames = self._chain(q)[:-1]
        return frames[:, :3, 3], frames[:, :3, :3]

    def body_inertias(self) -> tuple[jax.Array, jax.Array]:
        n = self.n_m + 1
        return jnp.ones(n), jnp.broadcast_to(0.01 * jnp.eye(3), (n, 3, 3))

    def gravity(self) -> jax.Array:
        return jnp.array([0.0, 0.0, -9.81])

    def guidance_point(self, q: jax.Array) -> jax.Array:
        return self._chain(q)[-1, :3, 3]


class BareChainRobot(ChainRobot):
    """The chain without shapes and with the default skeleton (the bodies' frames)."""

    frame_transforms = MobileManipulator.frame_transforms
    frame_parents = MobileManipulator.frame_parents

    @property
    def visuals(self) -> tuple[Visual, ...]:
        return ()


def trajectory(model: MobileManipulator, n: int = 240, t_end: float = 12.0) -> dict:
    """Arrays shaped like ``trajectory.npz`` of a run of ``model`` (plausible, not solved)."""
    t = np.linspace(0.0, t_end, n)
    n_z, n_m = model.n_z, model.n_m
    arm = np.column_stack([0.3 * np.sin(0.4 * t + k) for k in range(n_m)])
    q = np.column_stack([0.2 * t, 0.3 * np.sin(0.3 * t), 0.2 * t, arm])
    p = np.asarray(jax.vmap(model.guidance_point)(q))
    r = p + np.array([0.0, 0.0, 0.05])
    z = np.column_stack([np.sin(0.5 * t + k) for k in range(n_z)])
    burst = 30.0 * np.exp(-t / 0.05)
    controls = np.column_stack([np.cos(0.3 * t + k) + burst for k in range(n_z)])
    d_des = np.outer(np.exp(-t), [0.0, 0.1, 0.1])
    return {
        "t": t,
        "q": q,
        "z": z,
        "controls": controls,
        "z_ref": z + 1e-3 * np.exp(-t)[:, None],
        "d": d_des + np.outer(np.exp(-3.0 * t), [1e-3, -1e-3, 2e-3]),
        "d_des": d_des,
        "path_param": 0.5 * t,
        "p": p,
        "r": r,
        "S": np.broadcast_to(np.eye(3), (n, 3, 3)).copy(),
        "curvature": 0.3 + 0.01 * t,
        "torsion": 0.05 * np.sign(t - 4.0),
    }
