"""Moving frames along a path: one interface, S (3x3, first column T) and W.

See docs/method.md, "Frames".

``W = S^T S' / upsilon`` is the skew body rate per unit arc length, so ``S' = upsilon S W``
(eq. 5-6) and ``Sdot = sdot S W`` (eq. 7). The controller only ever sees ``S`` and ``W``.
All functions here are pure JAX and can be jitted, vmapped and differentiated.

Each frame kind is a :class:`~pathfollow.geometry.frame_types.FrameEvaluator`: Frenet and
planar are here, Bishop in :mod:`pathfollow.geometry.bishop`; :class:`FramedPath` picks
one by name.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from pathfollow.errors import InputError
from pathfollow.geometry.bishop import bishop_frame, bishop_setup
from pathfollow.geometry.bspline import BSplinePath, PathData, Side, path_derivatives
from pathfollow.geometry.frame_types import FrameEvaluator, FrameValue, frenet_w

__all__ = [
    "FRAME_KINDS",
    "FrameEvaluator",
    "FrameKind",
    "FrameValue",
    "FramedPath",
    "frenet_frame",
    "frenet_w",
    "make_framed_path",
    "planar_frame",
    "sample_frames",
]

FrameKind = Literal["frenet", "planar", "bishop"]


def frenet_frame(r1: jax.Array, r2: jax.Array, r3: jax.Array) -> FrameValue:
    """Serret-Frenet frame from r', r'', r''' (eq. 2-3), each shape (3,).

    Undefined (NaN) where ``r' x r'' = 0``; :func:`pathfollow.geometry.frenet_defects`
    finds such places at set-up so the loop never meets them silently.
    """
    speed = jnp.linalg.norm(r1)
    t = r1 / speed
    b_vec = jnp.cross(r1, r2)
    b_norm = jnp.linalg.norm(b_vec)
    b = b_vec / b_norm
    n = jnp.cross(b, t)
    kappa = b_norm / speed**3
    tau = jnp.dot(b_vec, r3) / b_norm**2
    s = jnp.stack([t, n, b], axis=1)
    return FrameValue(s, frenet_w(kappa, tau), jnp.stack([kappa, tau]), speed)


def planar_frame(r1: jax.Array, r2: jax.Array) -> FrameValue:
    """Frame of a planar path: T, N = e_z x T, B = e_z, signed curvature, tau = 0.

    Defined wherever r' != 0, including inflections (no flip).
    """
    speed = jnp.hypot(r1[0], r1[1])
    t = jnp.array([r1[0], r1[1], 0.0]) / speed
    n = jnp.array([-t[1], t[0], 0.0])
    b = jnp.array([0.0, 0.0, 1.0])
    kappa = (r1[0] * r2[1] - r1[1] * r2[0]) / speed**3
    tau = jnp.zeros_like(kappa)
    s = jnp.stack([t, n, b], axis=1)
    return FrameValue(s, frenet_w(kappa, tau), jnp.stack([kappa, tau]), speed)


def _frenet_at(data: PathData, extra: jax.Array, u: jax.Array, side: Side = "right") -> FrameValue:
    d = path_derivatives(data, u, 3, side)
    return frenet_frame(d[1], d[2], d[3])


def _planar_at(data: PathData, extra: jax.Array, u: jax.Array, side: Side = "right") -> FrameValue:
    d = path_derivatives(data, u, 2, side)
    return planar_frame(d[1], d[2])


#: Every frame kind behind the one interface, :meth:`FramedPath.frame`.
_EVALUATORS: dict[str, FrameEvaluator] = {
    "frenet": _frenet_at,
    "planar": _planar_at,
    "bishop": bishop_frame,
}
FRAME_KINDS: tuple[str, ...] = tuple(_EVALUATORS)


class FramedPath(eqx.Module):
    """A path with its moving frame: everything the controller needs about the path.

    Attributes
    ----------
    data : PathData
        The curve, evaluated inside JAX.
    kind : str
        ``"frenet"``, ``"planar"`` or ``"bishop"`` (static).
    extra : jax.Array
        Frame-specific set-up data (Bishop: the transported normal as Chebyshev series on
        pieces of the knot spans, see :func:`pathfollow.geometry.bishop.bishop_setup`);
        empty otherwise.
    """

    data: PathData
    kind: str = eqx.field(static=True)
    extra: jax.Array

    def position(self, u: jax.Array, side: Side = "right") -> jax.Array:
        """Frame origin r(u), shape (3,)."""
        return path_derivatives(self.data, u, 0, side)[0]

    def frame(self, u: jax.Array, side: Side = "right") -> FrameValue:
        """The frame at u (see :class:`FrameValue`)."""
        try:
            evaluate = _EVALUATORS[self.kind]
        except KeyError:
            raise ValueError(f"unknown frame kind {self.kind!r}") from None
        return evaluate(self.data, self.extra, u, side)


def make_framed_path(
    path: BSplinePath, kind: str = "frenet", normal: Sequence[float] | None = None
) -> FramedPath:
    """Attach a frame to a path.

    Parameters
    ----------
    path
        The B-spline path.
    kind
        ``"frenet"`` (3D, needs nonzero curvature and C3 for continuous torsion),
        ``"planar"`` (2D paths only) or ``"bishop"`` (any path, C2 is enough).
    normal
        Bishop only: the initial normal N1 at the path's start (projected onto the plane
        normal to T); by default ``unit(e_z x T(a))`` (``e_x`` instead of ``e_z`` if T(a)
        is vertical), see :func:`pathfollow.geometry.bishop.initial_normal`.
    """
    if kind not in FRAME_KINDS:
        raise InputError("path.frame", f"must be one of {', '.join(FRAME_KINDS)}; got {kind!r}")
    if kind == "planar" and path.dim != 2:
        raise InputError(
            "path.frame", "'planar' needs 2D control points; use 'frenet' or 'bishop' in 3D"
        )
    extra = bishop_setup(path, normal) if kind == "bishop" else jnp.zeros((0,))
    return FramedPath(path.jax_data(), kind, extra)


@eqx.filter_jit
def _frames_at(framed: FramedPath, u: jax.Array, side: Side) -> tuple[jax.Array, FrameValue]:
    """Position (N, 3) and frame of ``framed`` at each of ``u`` (N,), one compiled call."""
    return jax.vmap(lambda v: (framed.position(v, side), framed.frame(v, side)))(u)


def sample_frames(framed: FramedPath, u: np.ndarray, side: Side = "right") -> dict[str, np.ndarray]:
    """Evaluate position, frame, rates and speed at many parameter values (numpy out).

    Returns
    -------
    dict
        ``r (N,3)``, ``S (N,3,3)``, ``W (N,3,3)``, ``rates (N,2)``, ``speed (N,)``.
    """
    u = np.asarray(u, dtype=float).reshape(-1)
    # Padded to a power of two (at least 64): a path's frames at the few sample counts of
    # a command or a test share compilations, and the framed path is an argument, not a
    # closure, so another path of the same structure reuses the program.
    rows = max(64, 1 << max(u.size - 1, 0).bit_length())
    padded = np.concatenate([u, np.full(rows - u.size, u[-1] if u.size else 0.0)])
    r, fv = _frames_at(framed, jnp.asarray(padded), side)
    n = u.size
    return {
        "r": np.asarray(r)[:n],
        "S": np.asarray(fv.S)[:n],
        "W": np.asarray(fv.W)[:n],
        "rates": np.asarray(fv.rates)[:n],
        "speed": np.asarray(fv.speed)[:n],
    }
