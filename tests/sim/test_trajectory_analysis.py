"""What the figures and the runner compute from a trajectory: knot crossings, y-ranges, windows."""

from __future__ import annotations

import numpy as np
import pytest

from pathfollow.sim.trajectory_analysis import (
    governed_knot_times,
    knot_crossings,
    robust_range,
    window_maxima,
)


def test_knot_crossings_interpolate_the_reached_knots_and_drop_the_others() -> None:
    t = np.linspace(0.0, 10.0, 101)
    u = 0.5 * t
    got = knot_crossings(t, u, [1.02, 2.5, 6.0])
    # u ends at 5: the knot at 6 was never crossed.
    assert got.shape == (2,)
    np.testing.assert_allclose(got, [2.04, 5.0], rtol=0, atol=1e-12)
    assert knot_crossings(t[:0], u[:0], [1.0]).shape == (0,)


def test_knot_crossings_agree_with_the_figures_marks_where_u_increases() -> None:
    t = np.linspace(0.0, 4.0, 57)
    u = t + 0.3 * np.sin(t)  # strictly increasing, not uniform
    knots = [0.7, 1.9, 3.3]
    summary = knot_crossings(t, u, knots)
    marks = governed_knot_times(t, u, knots, fallback=[0.0] * 3, nominal_rate=None)
    np.testing.assert_allclose(summary, marks, rtol=0, atol=1e-14)


def test_the_figures_keep_an_unreached_knot_after_the_end() -> None:
    t = np.linspace(0.0, 2.0, 21)
    u = 0.5 * t  # ends at u = 1
    marks = governed_knot_times(t, u, [0.5, 1.5], fallback=[1.0, 3.0], nominal_rate=0.5)
    assert marks[0] == pytest.approx(1.0)
    assert marks[1] == pytest.approx(2.0 + 0.5 / 0.5)  # extrapolated at the nominal rate
    assert len(knot_crossings(t, u, [0.5, 1.5])) == 1


def test_robust_range_cuts_an_initial_transient_only() -> None:
    t = np.linspace(0.0, 10.0, 1001)
    y = np.sin(t)
    lo, hi = float(np.min(y[t >= 1.0])), float(np.max(y[t >= 1.0]))
    # No transient: the whole range is within 3x the late one.
    assert robust_range(t, y, 1.0, margin=0.08) is None
    y[:20] = 50.0
    span = hi - lo
    assert robust_range(t, y, 1.0, margin=0.08) == (lo - 0.08 * span, hi + 0.08 * span)
    # A larger spread keeps the transient in view.
    assert robust_range(t, y, 1.0, margin=0.08, spread=100.0) is None
    # Every sample late, or fewer than two: nothing to leave out.
    assert robust_range(t, y, -1.0, margin=0.08) is None
    assert robust_range(t, y, 9.995, margin=0.08) is None


def test_window_maxima_is_a_staircase_of_the_window_peaks() -> None:
    t = np.arange(6.0)
    y = np.array([1.0, 3.0, 2.0, 0.0, 5.0, 4.0])
    tt, peaks = window_maxima(t, y, 2.0)
    np.testing.assert_array_equal(tt, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    np.testing.assert_array_equal(peaks, [3.0, 3.0, 2.0, 2.0, 5.0, 5.0])
    same_t, same_y = window_maxima(t, y, 0.0)
    assert same_t is t and same_y is y
