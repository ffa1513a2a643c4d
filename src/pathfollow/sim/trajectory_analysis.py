"""What the figures and the runner compute from a run's trajectory, in numpy alone.

The arrays are those of docs/results.md's ``trajectory.npz`` (N samples: ``t`` (N),
``path_param`` (N), ``controls`` (N, n_z), ``controls_demanded`` (N, n_z) for a run with
limits, ``speed_factor`` (N) for a governed one, ``p`` (N, 3), ...). Nothing here draws:

- the actuator limits and how close the law's demand came to them
  (:func:`check_effort_limits`, :func:`demanded_controls`, :func:`demand_ratios`);
- the speed governor: whether a run was governed, the path parameter of the same run
  without it, when the path's end was reached (:func:`is_governed`,
  :func:`nominal_path_param`, :func:`arrival_time`, :func:`speed_factor`);
- the knots: when a run crossed them (:func:`knot_crossings`, the numbers of
  ``summary.json``; :func:`governed_knot_times`, the marks of the figures) and where the
  controls jump most (:func:`largest_jumps`);
- comparisons of runs: the maximum over windows (:func:`window_maxima`), the distance
  between two runs' end effectors (:func:`end_effector_distance`), the arm's
  manipulability (:func:`arm_manipulability_series`), the MuJoCo contact records checked
  (:func:`check_contact_records`);
- the y-range of a signal that leaves out an initial transient (:func:`robust_range`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from pathfollow.robot.description import MobileManipulator

__all__ = [
    "arm_manipulability_series",
    "arrival_time",
    "check_contact_records",
    "check_effort_limits",
    "demand_ratios",
    "demanded_controls",
    "end_effector_distance",
    "governed_knot_times",
    "is_governed",
    "knot_crossings",
    "largest_jumps",
    "nominal_path_param",
    "robust_range",
    "speed_factor",
    "window_maxima",
]


#: What :func:`check_contact_records` reads of the contact records, and their shapes after N.
_CONTACT_SHAPES: dict[str, tuple[int, ...]] = {
    "t": (),
    "slip_lateral": (2,),
    "normal_force": (2,),
    "roll": (),
    "pitch": (),
}


def _model(model: MobileManipulator | None) -> MobileManipulator:
    """The robot, or the reference robot (docs/robots.md) for None."""
    if model is not None:
        return model
    # Imported here: the robot's modules bring JAX, which a caller with a model never needs.
    from pathfollow.robot.reference_robot import unicycle_rpr

    return unicycle_rpr()


def check_effort_limits(
    effort_limits: Sequence[float] | np.ndarray,
    model: MobileManipulator | None = None,
    *,
    name: str = "effort_limits",
) -> np.ndarray:
    """The effort limits as a float array, checked against the robot's inputs.

    Parameters
    ----------
    effort_limits : sequence of float, length n_z
        One limit per input (N m or N), in the order of ``model.labels.u``; ``inf`` for an
        unlimited input.
    model : MobileManipulator, optional
        The robot; the reference robot by default.
    name : str
        The argument's name, for the error message.

    Returns
    -------
    numpy.ndarray, shape (n_z,)

    Raises
    ------
    ValueError
        When there is not one limit per input, or one is not positive (or is NaN).
    """
    m = _model(model)
    n_z = int(m.n_z)
    try:
        lim = np.asarray(effort_limits, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be {n_z} numbers, got {effort_limits!r}") from exc
    if lim.shape != (n_z,):
        raise ValueError(
            f"{name} needs one limit per input ({n_z}: {', '.join(m.labels.u)}), "
            f"got shape {lim.shape}"
        )
    if np.any(np.isnan(lim)) or np.any(lim <= 0):
        raise ValueError(f"{name} must be positive (inf for an unlimited input), got {lim}")
    return lim


def demanded_controls(tr: Mapping[str, np.ndarray]) -> np.ndarray:
    """The law's torques before the plant saturated them; ``controls`` for a run without limits.

    Parameters
    ----------
    tr : Mapping[str, numpy.ndarray]
        Uses ``controls`` (N, n_z) and ``controls_demanded`` (N, n_z) if present.

    Returns
    -------
    numpy.ndarray, shape (N, n_z)

    Raises
    ------
    ValueError
        When ``controls_demanded`` has not the shape of ``controls``.
    """
    u = np.asarray(tr["controls"], dtype=float)
    if "controls_demanded" not in tr:
        return u
    dem = np.asarray(tr["controls_demanded"], dtype=float)
    if dem.shape != u.shape:
        raise ValueError(
            f"trajectory 'controls_demanded' has shape {dem.shape}, expected {u.shape} "
            "(that of 'controls')"
        )
    return dem


def demand_ratios(traj: Mapping[str, Any], effort_limits: np.ndarray) -> np.ndarray:
    """``|u_i| / limit_i`` of the demanded inputs: 1 at the limit, 0 for unlimited ones.

    Parameters
    ----------
    traj : Mapping[str, array_like]
        Uses ``controls_demanded`` (N, n_z), or ``controls`` for a run without it.
    effort_limits : numpy.ndarray, shape (n_z,)
        As returned by :func:`check_effort_limits`.

    Returns
    -------
    numpy.ndarray, shape (N, n_z)
    """
    return np.abs(demanded_controls(traj)) / np.asarray(effort_limits, dtype=float)[None, :]


def is_governed(traj: Mapping[str, Any]) -> bool:
    """Whether a trajectory is that of a governed run: a ``speed_factor`` not all 1."""
    return "speed_factor" in traj and bool(np.any(np.asarray(traj["speed_factor"]) != 1.0))


def nominal_path_param(
    t: np.ndarray,
    nominal_rate: float,
    ramp: float = 0.0,
    *,
    u0: float = 0.0,
    path_end: float | None = None,
) -> np.ndarray:
    """The path parameter of the same run without a governor, ``u_nom(t)``.

    ``u0 + rate (t - ramp/2)`` after the soft start; inside it the quintic blend's integral
    ``rate ramp x^4 (5/2 - 3x + x^2)``, ``x = t / ramp`` (as in
    :meth:`pathfollow.control.references.Reference.time_to_advance`); ``rate t`` for
    ``ramp = 0``.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Times (s), from the start of the run at t = 0.
    nominal_rate : float
        The path speed ``udot`` after the soft start (1/s).
    ramp : float
        Length of the soft start (s); 0 for the paper's step.
    u0 : float
        Path parameter at t = 0.
    path_end : float, optional
        Where the path ends: ``u_nom`` stays there once it arrives.

    Returns
    -------
    numpy.ndarray, shape (N,)
    """
    t = np.maximum(np.asarray(t, dtype=float), 0.0)
    rate, ramp = float(nominal_rate), float(ramp)
    if ramp > 0.0:
        x = np.minimum(t / ramp, 1.0)
        inside = rate * ramp * x**4 * (2.5 - 3.0 * x + x * x)
        advance = np.where(t < ramp, inside, rate * (t - 0.5 * ramp))
    else:
        advance = rate * t
    u = u0 + advance
    return u if path_end is None else np.minimum(u, path_end)


def arrival_time(t: np.ndarray, u: np.ndarray, path_end: float) -> float | None:
    """When the path parameter first reaches ``path_end``, interpolated; None if never.

    Parameters
    ----------
    t, u : numpy.ndarray, shape (N,)
        Times and path parameter of a run.
    path_end : float
        The path's last parameter value.

    Returns
    -------
    float or None
    """
    reached = np.flatnonzero(u >= path_end - 1e-9)
    if reached.size == 0:
        return None
    i = int(reached[0])
    if i == 0 or u[i] == u[i - 1]:
        return float(t[i])
    return float(np.interp(path_end, u[i - 1 : i + 1], t[i - 1 : i + 1]))


def knot_crossings(t: np.ndarray, u: np.ndarray, knot_params: Sequence[float]) -> np.ndarray:
    """When a run's path parameter crossed each knot it reached (``summary.json``'s
    ``knot_times`` of a governed run).

    ``np.interp`` of each knot in ``u`` over the whole run; knots beyond the last sample's
    ``u`` are left out. (The figures mark a governed run's knots with
    :func:`governed_knot_times`, which keeps the unreached ones.)

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Times of the run (s).
    u : numpy.ndarray, shape (N,)
        Its path parameter, non-decreasing.
    knot_params : sequence of float, length K
        The knots' parameter values.

    Returns
    -------
    numpy.ndarray, shape (K',)
        The crossing times of the K' <= K knots with ``u[-1] >= knot``, in the order of
        ``knot_params``.
    """
    reached = [k for k in np.asarray(knot_params, float) if len(u) and u[-1] >= k]
    return np.array([np.interp(k, u, t) for k in reached])


def governed_knot_times(
    t: np.ndarray,
    u: np.ndarray,
    knot_params: Sequence[float],
    fallback: Sequence[float],
    nominal_rate: float | None,
) -> list[float]:
    """When a governed run crossed each knot, for the figures' knot marks.

    The governor delays the crossings past the nominal times. Each knot is interpolated
    between the two samples of the running maximum of ``u`` either side of it; a knot the
    run never reached keeps a time after its end (extrapolated at the nominal rate, else
    its ``fallback`` time pushed past the end), so the figures still list it as outside.
    ``summary.json``'s crossings are :func:`knot_crossings` (the same times for the knots
    reached by a run whose ``u`` increases).

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Times of the run (s).
    u : numpy.ndarray, shape (N,)
        Its path parameter.
    knot_params : sequence of float, length K
        The knots' parameter values.
    fallback : sequence of float, length K
        The knots' nominal crossing times, for the unreached ones without a rate.
    nominal_rate : float or None
        The path speed ``udot`` after the soft start (1/s), to extrapolate with.

    Returns
    -------
    list of float, length K
    """
    u_mono = np.maximum.accumulate(u)
    out = []
    for k, (kp, tk) in enumerate(zip(knot_params, fallback, strict=False)):
        i = int(np.searchsorted(u_mono, kp, side="left"))
        if i < len(u_mono):
            lo = max(i - 1, 0)
            xp, fp = u_mono[lo : i + 1], t[lo : i + 1]
            out.append(float(fp[-1] if xp[0] == xp[-1] else np.interp(kp, xp, fp)))
        elif nominal_rate:
            out.append(float(t[-1] + (kp - u_mono[-1]) / nominal_rate))
        else:
            out.append(float(max(tk, t[-1] + 1e-3 * (k + 1))))
    return out


def largest_jumps(t: np.ndarray, u: np.ndarray, knots: list[float], count: int) -> list[int]:
    """Indices of the ``count`` knots where the controls change most between the samples
    either side (all knots, in order, when there are at most ``count``).

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Times of the run (s).
    u : numpy.ndarray, shape (N, n_z)
        Its controls.
    knots : list of float, length K
        The knots' crossing times.
    count : int
        How many to choose.

    Returns
    -------
    list of int
        At most ``count`` indexes into ``knots``, ascending.
    """
    if len(knots) <= count:
        return list(range(len(knots)))
    if t.size < 2:
        return list(range(count))
    # A sample may fall on the knot itself, on either side of the jump: one more each way.
    i = np.clip(np.searchsorted(t, knots), 1, t.size - 2)
    jumps = np.linalg.norm(u[i + 1] - u[i - 1], axis=-1)
    return sorted(int(j) for j in np.argsort(-jumps, kind="stable")[:count])


def window_maxima(t: np.ndarray, y: np.ndarray, window: float) -> tuple[np.ndarray, np.ndarray]:
    """The maximum of ``y`` over consecutive windows of ``window`` seconds, as a staircase.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Times (s), increasing.
    y : numpy.ndarray, shape (N,)
        The samples.
    window : float
        Length of a window (s); ``t`` and ``y`` themselves for ``window <= 0`` or N < 2.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray), shape (M,) each
        Times and maxima, at each window's first and last sample (M = 2 x windows).
    """
    if window <= 0 or t.size < 2:
        return t, y
    idx = np.floor((t - t[0]) / window).astype(int)
    starts = np.flatnonzero(np.diff(idx, prepend=-1))
    peaks = np.maximum.reduceat(y, starts)
    ends = np.append(starts[1:] - 1, t.size - 1)
    return np.column_stack([t[starts], t[ends]]).ravel(), np.repeat(peaks, 2)


def speed_factor(tr: Mapping[str, np.ndarray]) -> np.ndarray:
    """The governor's speed factor ``s`` of a run; 1 throughout for a run without one.

    Parameters
    ----------
    tr : Mapping[str, numpy.ndarray]
        Uses ``t`` (N,) and ``speed_factor`` (N,) if present.

    Returns
    -------
    numpy.ndarray, shape (N,)

    Raises
    ------
    ValueError
        When ``speed_factor`` has not the shape of ``t``.
    """
    s = np.asarray(tr.get("speed_factor", np.ones_like(tr["t"])), dtype=float)
    if s.shape != tr["t"].shape:
        raise ValueError(f"trajectory 'speed_factor' has shape {s.shape}, expected {tr['t'].shape}")
    return s


def end_effector_distance(
    a: Mapping[str, np.ndarray], b: Mapping[str, np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """How far two runs' end effectors are apart, ``|p_a - p_b|``.

    At ``a``'s times that lie within ``b``'s, ``b`` linearly interpolated (both runs are
    sampled on the same grid in a runner's output, so this is exact there).

    Parameters
    ----------
    a, b : Mapping[str, numpy.ndarray]
        Trajectories; use ``t`` (N,) and ``p`` (N, 3) each.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray), shape (M,) each
        The times and the distances (m).
    """
    t = a["t"][(a["t"] >= b["t"][0]) & (a["t"] <= b["t"][-1])]
    pa = np.stack([np.interp(t, a["t"], a["p"][:, j]) for j in range(3)], axis=1)
    pb = np.stack([np.interp(t, b["t"], b["p"][:, j]) for j in range(3)], axis=1)
    return t, np.linalg.norm(pa - pb, axis=1)


def arm_manipulability_series(model: MobileManipulator, q: np.ndarray) -> np.ndarray:
    """Yoshikawa's manipulability of the arm alone, ``w = sqrt(det(J_m J_m^T))``, per sample.

    ``J_m = dp/dq_m`` (3, n_m) at each configuration
    (:func:`pathfollow.control.redundancy.arm_manipulability` gives ``w^2``); ``w = 0`` at
    the arm's singular poses. The square root makes ``w`` scale like the Jacobian (a length
    for each revolute joint) rather than like its square.

    Parameters
    ----------
    model : MobileManipulator
        The robot.
    q : numpy.ndarray, shape (N, n_q)
        Configurations.

    Returns
    -------
    numpy.ndarray, shape (N,)

    Raises
    ------
    pathfollow.errors.PathfollowError
        When JAX's float64 is off (call :func:`pathfollow.configure` first): near a
        singular pose ``det`` is ~1e-8, float32 rounding there.
    """
    # Imported here: equinox and JAX must come after pathfollow.configure(), and nothing
    # else in this module needs them.
    import equinox as eqx
    import jax

    from pathfollow._jax import require_x64
    from pathfollow.control.redundancy import arm_manipulability

    require_x64()
    q = np.asarray(q, dtype=float).reshape(-1, int(model.n_q))
    if q.shape[0] == 0:
        return np.zeros(0)
    # filter_jit with the model as an argument: one compilation per model structure.
    batched = eqx.filter_jit(lambda m, qs: jax.vmap(lambda qi: arm_manipulability(m, qi))(qs))
    det = np.asarray(batched(model, q), dtype=float)
    # det(J J^T) >= 0; rounding can leave it at -1e-17 at an exactly singular pose.
    return np.sqrt(np.maximum(det, 0.0))


def check_contact_records(contacts: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """MuJoCo contact records as float arrays of one length N, checked.

    Parameters
    ----------
    contacts : Mapping[str, array_like]
        :meth:`pathfollow.sim.mujoco_plant.MujocoPlant.records`: ``t`` (N,),
        ``slip_lateral`` (N, 2), ``normal_force`` (N, 2), ``roll``, ``pitch`` (N,), and
        ``slip_longitudinal`` (N, 2) if present.

    Returns
    -------
    dict of str to numpy.ndarray
        Those arrays (other keys left out).

    Raises
    ------
    ValueError
        When an array is missing or of the wrong shape.
    """
    missing = [k for k in _CONTACT_SHAPES if k not in contacts]
    if missing:
        raise ValueError(f"contacts is missing arrays: {', '.join(missing)}")
    n = int(np.shape(contacts["t"])[0]) if np.ndim(contacts["t"]) == 1 else -1
    out = {}
    for key, tail in {**_CONTACT_SHAPES, "slip_longitudinal": (2,)}.items():
        if key not in contacts:
            continue
        arr = np.asarray(contacts[key], dtype=float)
        if n < 0 or arr.shape != (n, *tail):
            raise ValueError(f"contacts '{key}' has shape {arr.shape}, expected {(n, *tail)}")
        out[key] = arr
    return out


def robust_range(
    t: np.ndarray, y: np.ndarray, start: float, *, margin: float, spread: float = 3.0
) -> tuple[float, float] | None:
    """y-limits that leave out an initial transient much larger than the rest of the run.

    The start of a run (a step of the reference, the approach) can demand ten times what
    the rest does; a panel scaled to it shows the knot spikes as a flat line. The limits
    are the range of the samples from ``start`` on, padded by ``margin`` of it, when the
    whole range is more than ``spread`` times that; otherwise None (scale to everything).

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Times (s).
    y : numpy.ndarray, shape (N,) or (N, M)
        The samples of one or M curves drawn in one panel.
    start : float
        The samples at ``t >= start`` set the limits (e.g. ``t[0] + 1.0``).
    margin : float
        Padding either side, as a fraction of the late samples' range.
    spread : float
        How many times the late range the whole one must exceed to be cut.

    Returns
    -------
    (float, float) or None
        (bottom, top); None when fewer than two samples, or all of them, are late, or the
        early ones stay within ``spread`` times the late range.
    """
    late = t >= start
    if late.sum() < 2 or late.all():
        return None
    lo, hi = float(np.min(y[late])), float(np.max(y[late]))
    full_lo, full_hi = float(np.min(y)), float(np.max(y))
    span = max(hi - lo, 1e-9)
    if (full_hi - full_lo) <= spread * span:
        return None
    return lo - margin * span, hi + margin * span
