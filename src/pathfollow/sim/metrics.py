"""Headline numbers of a run (``summary.json``, docs/results.md)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def _max_norm(x: np.ndarray) -> float:
    return float(np.max(np.linalg.norm(x, axis=-1))) if len(x) else float("nan")


def knot_control_jump(
    t: np.ndarray, controls: np.ndarray, knot_times: Sequence[float], delta_samples: int = 2
) -> list[float]:
    """Per knot: the largest change of any control across the knot.

    ``max_i max_{|t - t_k| <= delta} |u_i(t) - u_i(t_k - delta)|`` with delta =
    ``delta_samples`` output samples. The maximum over the window (not only its end) is
    what catches a spike: with K_d = 500 a velocity-error jump decays in a fraction of a
    millisecond.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
    controls : numpy.ndarray, shape (N, n_z)
    knot_times
        Knot crossing times; knots outside the saved range give NaN.
    """
    jumps = []
    for tk in knot_times:
        i = int(np.searchsorted(t, tk - 1e-12))
        lo, hi = i - delta_samples, i + delta_samples
        if lo < 0 or hi >= len(t):
            jumps.append(float("nan"))
            continue
        window = controls[lo : hi + 1]
        jumps.append(float(np.max(np.abs(window - controls[lo]))))
    return jumps


def lyapunov_residual(
    t: np.ndarray,
    vdot: np.ndarray,
    target: np.ndarray,
    floor: np.ndarray | None = None,
    t_min: float = 0.01,
    resolution: float = 1e7,
) -> dict[str, float]:
    """Relative residual ``|Vdot + e_z^T K_d e_z| / (e_z^T K_d e_z)`` for ``t >= t_min`` (eq. 31).

    Parameters
    ----------
    t, vdot, target : numpy.ndarray, shape (N,)
    floor : numpy.ndarray, shape (N,), optional
        Rounding bound of ``vdot`` (see :func:`pathfollow.sim.outputs.lyapunov_terms`).
        ``median``/``max`` use the samples where ``|target| > resolution * floor``: there
        float64 resolves the identity to ``1 / resolution`` (1e-7), an order below the
        1e-6 it is held to; ``max_all`` uses every sample. The rounding error relative to
        ``|target|`` is about ``eps |B* u| / (k_d |e_z|)``, so with gravity loads of tens of
        newtons only ``|e_z| >~ 1e-9`` can be checked.

    Returns
    -------
    dict
        ``median``, ``max``, ``samples`` (resolvable), ``max_all``, ``samples_all``.
    """
    sel_all = (t >= t_min) & (np.abs(target) > 0)
    nan = float("nan")
    if not sel_all.any():
        return {"median": nan, "max": nan, "samples": 0, "max_all": nan, "samples_all": 0}
    rel = np.abs(vdot - target) / np.where(target != 0, np.abs(target), 1.0)
    sel = sel_all if floor is None else sel_all & (np.abs(target) > resolution * floor)
    return {
        "median": float(np.median(rel[sel])) if sel.any() else nan,
        "max": float(np.max(rel[sel])) if sel.any() else nan,
        "samples": int(sel.sum()),
        "max_all": float(np.max(rel[sel_all])),
        "samples_all": int(sel_all.sum()),
    }


def run_metrics(
    traj: dict[str, np.ndarray], knot_times: Sequence[float], approach_time: float
) -> dict[str, object]:
    """The metrics of ``summary.json`` (docs/results.md) from a trajectory.

    Parameters
    ----------
    traj
        Arrays from :func:`pathfollow.sim.outputs.evaluate_outputs`.
    knot_times
        Knot crossing times.
    approach_time
        Duration of the approach; "after the approach" means ``t >= approach_time + 1``.
    """
    t = traj["t"]
    err = traj["d"] - traj["d_des"]
    after = t >= approach_time + 1.0
    late = t >= 1.0
    u = traj["controls"]
    return {
        "max_path_error": _max_norm(err),
        "max_path_error_after_approach": _max_norm(err[after]),
        "final_path_error": float(np.linalg.norm(err[-1])) if len(t) else float("nan"),
        "max_velocity_error_after_1s": _max_norm((traj["z"] - traj["z_ref"])[late]),
        "max_abs_control": np.max(np.abs(u), axis=0).tolist() if len(t) else [],
        "max_abs_control_after_1s": np.max(np.abs(u[late]), axis=0).tolist() if late.any() else [],
        "knot_times": [float(x) for x in knot_times],
        "knot_control_jump": knot_control_jump(t, u, knot_times),
        "lyapunov_residual": lyapunov_residual(
            t, traj["lyapunov_vdot"], traj["lyapunov_target"], traj.get("lyapunov_floor")
        ),
        "min_lambda_Q": float(np.min(traj["lambda_min_Q"])) if len(t) else float("nan"),
        "min_sigma_L": float(np.min(traj["sigma_min_L"])) if len(t) else float("nan"),
    }


def actuator_metrics(traj: dict[str, np.ndarray], limits: np.ndarray) -> dict[str, object]:
    """``summary.json``'s ``actuators``: what the law demanded against what was delivered.

    Parameters
    ----------
    traj
        Arrays with ``t``, ``controls`` (delivered) and ``controls_demanded`` (N, n_z).
    limits : numpy.ndarray, shape (n_z,)
        Effort limits (``inf``: none).

    Returns
    -------
    dict
        ``effort_limits`` (None for unlimited), ``max_abs_demanded``, ``max_abs_delivered``,
        ``saturated_s`` (time each input spent with its demand beyond the limit, summed
        over output intervals), ``saturated_fraction`` and ``max_demand_ratio``
        (``max_i |demanded_i| / limit_i``).
    """
    t, demanded, delivered = traj["t"], traj["controls_demanded"], traj["controls"]
    if not len(t):
        return {"effort_limits": [float(v) if np.isfinite(v) else None for v in limits]}
    dt = np.diff(t, append=t[-1])
    over = np.abs(demanded) > limits
    span = float(t[-1] - t[0]) or 1.0
    ratio = np.abs(demanded) / limits
    return {
        "effort_limits": [float(v) if np.isfinite(v) else None for v in limits],
        "max_abs_demanded": np.max(np.abs(demanded), axis=0).tolist(),
        "max_abs_delivered": np.max(np.abs(delivered), axis=0).tolist(),
        "saturated_s": (over * dt[:, None]).sum(axis=0).tolist(),
        "saturated_fraction": ((over * dt[:, None]).sum(axis=0) / span).tolist(),
        "max_demand_ratio": float(np.max(ratio)),
        "max_demand_ratio_per_input": np.max(ratio, axis=0).tolist(),
    }


def governor_metrics(
    traj: dict[str, np.ndarray], nominal_duration: float, path_end: float
) -> dict[str, object]:
    """``summary.json``'s ``governor``: how much the path was slowed and when it arrived.

    Parameters
    ----------
    traj
        Arrays with ``t``, ``path_param`` and ``speed_factor`` (N).
    nominal_duration
        When the path's end is reached without the governor (s).
    path_end
        The last path parameter.
    """
    t, u, s = traj["t"], traj["path_param"], traj["speed_factor"]
    arrived = bool(len(u) and u[-1] >= path_end - 1e-9)
    slowed = s < 0.99
    dt = np.diff(t, append=t[-1]) if len(t) else t
    return {
        "arrived": arrived,
        "arrival_time": float(np.interp(path_end, u, t)) if arrived else None,
        "nominal_arrival_time": float(nominal_duration),
        "min_speed_factor": float(np.min(s)) if len(s) else float("nan"),
        "time_of_min_speed_factor": float(t[int(np.argmin(s))]) if len(s) else float("nan"),
        "time_slowed_s": float(np.sum(dt[slowed])),
    }
