"""The host side of the continuous loop: where the run is cut, and driving it segment by segment.

A segment is one call of a compiled solve (:mod:`pathfollow.sim.continuous`). The run is
cut at the knot times (where ``z_ref`` or its derivative is not smooth), at the edges of
external forces (constant over a segment) and at even progress cuts; progress is reported
and signals are handled between segments.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from pathfollow.errors import Interrupted
from pathfollow.sim.disturbances import ForceSchedule
from pathfollow.sim.interruptible import call
from pathfollow.sim.options import ContinuousOptions
from pathfollow.sim.progress import report
from pathfollow.sim.solution import RawSolution

#: Segments the run is cut into besides the knots: each ends with a progress report.
PROGRESS_SEGMENTS = 20


def segment_plan(
    options: ContinuousOptions, extra_cuts: Sequence[float] = ()
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Where the run restarts the solver, and which samples each segment saves.

    Boundaries are the knot times (where ``z_ref`` may jump and the vector field is not
    smooth), ``extra_cuts`` (the edges of external forces) and :data:`PROGRESS_SEGMENTS`
    even cuts; even cuts within 1 ms of another boundary are dropped.

    Returns
    -------
    bounds : numpy.ndarray, shape (K + 1,)
        ``0 = b_0 < ... < b_K = t_end``.
    index : list of numpy.ndarray
        Indices into :meth:`ContinuousOptions.output_times` saved by segment k: those with
        ``b_k <= t < b_{k+1}`` (the last segment also saves ``t_end``).
    """
    ts = options.output_times()
    t_end = float(ts[-1])
    fixed = sorted({float(k) for k in (*options.knot_times, *extra_cuts) if 0.0 < float(k) < t_end})
    cuts = [t_end * i / PROGRESS_SEGMENTS for i in range(1, PROGRESS_SEGMENTS)]
    cuts = [c for c in cuts if all(abs(c - k) > 1e-3 for k in fixed)]
    bounds = np.array(sorted({0.0, t_end, *fixed, *cuts}))
    seg = np.clip(np.searchsorted(bounds, ts, side="right") - 1, 0, len(bounds) - 2)
    return bounds, [np.flatnonzero(seg == k) for k in range(len(bounds) - 1)]


def save_width(n: int) -> int:
    """Saved samples per segment call: the next power of 4 from 16 (padded with ``t1``).

    The width is a shape of the compiled solve: rounding it up lets runs of other lengths
    and output rates reuse one compilation (what is saved does not change the steps taken).
    """
    width = 16
    while width < n:
        width *= 4
    return width


def run_segments(
    solve: Callable,
    x0: jax.Array,
    options: ContinuousOptions,
    forces: Sequence[ForceSchedule],
    batch: int | None,
    arrived: Callable[[np.ndarray], bool] | None = None,
):
    """Drive ``solve`` over :func:`segment_plan` from the host; returns stacked results.

    ``arrived`` (optional) is asked after each segment with the state it ended at: True
    ends the run there (a governed run, whose end of path has no fixed time).

    Shapes carry a leading batch axis when ``batch`` is not None. Members that stop (an
    event, a solver failure) keep their code; later segments start from their last state.
    Each compiled call can be interrupted (:func:`pathfollow.sim.interruptible.call`): an
    :class:`~pathfollow.errors.Interrupted` leaves with ``t`` (the start of the segment
    under way) and ``partial = (ys, code, stats)`` of the segments done.
    """
    ts = options.output_times()
    edges = sorted({e for f in forces for e in f.edges()})
    bounds, index = segment_plan(options, edges)
    width = save_width(max(len(i) for i in index))
    lead = () if batch is None else (batch,)
    n_y = x0.shape[-1]
    ys = np.full((*lead, ts.size, n_y), np.nan)
    code = np.zeros(lead, dtype=int)
    totals: dict[str, np.ndarray] = {}
    x = x0
    report(0.0)
    t_now = 0.0
    # The whole loop, not only the compiled call: a signal can also land in the host's
    # copying or progress report between two calls, and the segments done are kept then.
    try:
        for k, idx in enumerate(index):
            t0, t1 = bounds[k], bounds[k + 1]
            t_now = float(t0)
            # Fixed width (padded with t1) so every segment reuses one compilation.
            seg_ts = np.full(width, t1)
            seg_ts[: idx.size] = ts[idx]
            # Forces are constant over a segment (cut at their edges): its midpoint decides.
            mid = 0.5 * (t0 + t1)
            f = np.stack([fs.active(mid) for fs in forces])
            f = f[0] if batch is None else f
            out, x, c, stats = call(
                solve, x, jnp.asarray(t0), jnp.asarray(t1), jnp.asarray(seg_ts), jnp.asarray(f)
            )
            out, c = np.asarray(out), np.asarray(c)
            running = code == 0
            ys[..., idx, :] = np.where(running[..., None, None], out[..., : idx.size, :], np.nan)
            code = np.where(running, c, code)
            for key, v in stats.items():
                v = np.asarray(v)
                if v.shape == lead and key.startswith("num_"):
                    totals[key] = totals.get(key, 0) + np.where(running, v, 0)
            t_now = float(t1)
            report(t1 / bounds[-1])
            if not np.any(code == 0) or (arrived is not None and arrived(np.asarray(x))):
                break
    except Interrupted as exc:
        # Keep what the finished segments saved; the caller writes it.
        exc.t = t_now
        exc.partial = (ys, code, totals)
        raise
    return ys, code, totals


def continuous_solution(ts: np.ndarray, ys: np.ndarray, code: int, stats: dict) -> RawSolution:
    finite = np.all(np.isfinite(ys), axis=1)
    status = ("completed", "diverged", "solver-failed")[int(code)]
    t_fail = None
    if status != "completed" or not finite.all():
        status = "diverged" if status == "completed" else status
        bad = np.flatnonzero(~finite)
        t_fail = float(ts[bad[0]]) if bad.size else float(ts[-1])
    st = {k: int(np.asarray(v)) for k, v in stats.items()}
    st["result"] = {
        "completed": "",
        "diverged": "divergence event",
        "solver-failed": "step size collapse or step budget exhausted",
    }[status]
    return RawSolution(ts, ys, None, None, status, t_fail, st)
