"""Inertias MuJoCo accepts: realizable tensors and explicit inertials of MuJoCo bodies.

A description may give a body only the inertia its motion needs (the reference robot's
platform and links 1-2 only yaw); MuJoCo needs physically realizable inertias on every
moving body. :func:`realizable` and :func:`realizable_keeping_yaw` add the least that
makes one so and say what they added; :func:`set_inertial` writes a body's inertial as
principal moments and axes.
"""

from __future__ import annotations

import mujoco
import numpy as np

#: MuJoCo rejects a moving body with a principal moment below mjMINVAL (a thin rod's axial
#: moment is 0): such moments are raised to this fraction of the body's largest (1e-9 of a
#: link's inertia changes nothing measurable, and keeps the tensor well within float64).
MIN_MOMENT_RATIO = 1e-9


def realizable(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``inertia`` made acceptable to MuJoCo with the least addition, and the addition.

    A rigid body's principal moments satisfy ``I_a <= I_b + I_c``. Where the largest
    exceeds the sum of the others (a body given only its yaw inertia), the two smaller are
    raised equally until it does not (for ``diag(0, 0, c)``: ``diag(c/2, c/2, c)``, a flat
    lamina). Then every moment is raised to at least :data:`MIN_MOMENT_RATIO` times the
    largest (a thin rod's zero axial moment). The largest moment and the principal axes
    are kept.

    Parameters
    ----------
    inertia : numpy.ndarray, shape (3, 3)
        Symmetric positive semi-definite, not zero.

    Returns
    -------
    inertia : numpy.ndarray, shape (3, 3)
    added : numpy.ndarray, shape (3, 3)
        What was added (zero when nothing was needed).
    """
    sym = 0.5 * (inertia + inertia.T)
    moments, axes = np.linalg.eigh(sym)  # ascending
    new = moments.copy()
    deficit = new[2] - new[0] - new[1]
    if deficit > 0:
        # A relative margin so that rounding in MuJoCo's own eigen-decomposition does not
        # make the lamina fail its check.
        new[:2] += 0.5 * deficit * (1.0 + 1e-9)
    new = np.maximum(new, MIN_MOMENT_RATIO * new[2])
    if np.array_equal(new, moments):
        return sym, np.zeros((3, 3))
    added = axes @ np.diag(new - moments) @ axes.T
    return sym + added, added


def realizable_keeping_yaw(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``inertia`` made acceptable to MuJoCo by adding to its roll and pitch moments only.

    For a body that only ever yaws (the platform): :func:`realizable` fills along the
    principal axes, which for a tensor with an ``xz`` product (a centre of mass off the
    yaw axis, e.g. a UR5's base merged into the platform) tilts away from ``z`` and so
    changes the yaw inertia the model does have. Here ``a (e_x e_x^T + e_y e_y^T)`` is
    added, the smallest ``a >= 0`` (bisection) that makes it realizable, so the third row
    and column, all the model's yaw dynamics sees, are kept exactly; then
    :func:`realizable` for what rounding leaves.

    Parameters
    ----------
    inertia : numpy.ndarray, shape (3, 3)
        Symmetric, about the centre of mass, in axes whose ``z`` is the yaw axis.

    Returns
    -------
    inertia : numpy.ndarray, shape (3, 3)
    added : numpy.ndarray, shape (3, 3)
    """
    sym = 0.5 * (inertia + inertia.T)
    plane = np.diag([1.0, 1.0, 0.0])

    def ok(a: float) -> bool:
        m = np.linalg.eigvalsh(sym + a * plane)
        return bool(m[0] > 0 and m[2] <= (m[0] + m[1]) * (1.0 - 1e-9))

    if ok(0.0):
        return realizable(sym)
    low, high = 0.0, max(float(np.abs(sym).max()), 1e-12)
    while not ok(high):
        high *= 2.0
    for _ in range(80):
        mid = 0.5 * (low + high)
        low, high = (low, mid) if ok(mid) else (mid, high)
    filled, rest = realizable(sym + high * plane)
    return filled, high * plane + rest


def about_com(mass: float, com: np.ndarray, inertia: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Inertia (3, 3) about ``point`` of a body with ``inertia`` about its ``com``."""
    d = np.asarray(com, dtype=float) - np.asarray(point, dtype=float)
    return np.asarray(inertia, dtype=float) + mass * (d @ d * np.eye(3) - np.outer(d, d))


def quat(rot: np.ndarray) -> np.ndarray:
    """MuJoCo's quaternion (4,) of a rotation matrix (3, 3)."""
    out = np.zeros(4)
    mujoco.mju_mat2Quat(out, np.ascontiguousarray(rot, dtype=float).ravel())
    return out


def set_inertial(body: mujoco.MjsBody, mass: float, com: np.ndarray, inertia: np.ndarray) -> None:
    """Explicit inertial: principal moments and axes (MuJoCo's ``fullinertia`` rejects
    semi-definite tensors such as a thin rod's or a massless body's)."""
    body.explicitinertial = True
    body.mass = float(mass)
    body.ipos = np.asarray(com, dtype=float)
    i = 0.5 * (np.asarray(inertia, dtype=float) + np.asarray(inertia, dtype=float).T)
    if np.count_nonzero(i - np.diag(np.diag(i))) == 0:
        # Already principal in the body axes: keep them (no eigen-solver reordering).
        moments, axes = np.diag(i).copy(), np.eye(3)
    else:
        moments, axes = np.linalg.eigh(i)
        if np.linalg.det(axes) < 0:
            axes[:, 2] = -axes[:, 2]
    body.inertia = np.maximum(moments, 0.0)
    body.iquat = quat(axes)
