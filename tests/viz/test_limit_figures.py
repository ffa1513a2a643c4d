"""Effort limits and the speed governor in the run figures, and the comparison figures.

Synthetic trajectories only (no simulation): the helix run of :mod:`viz_synthetic`, with
its inputs clipped at limits and, for a governed run, a speed factor that dips.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from PIL import Image
from viz_synthetic import UDOT, SyntheticRun, end_effector

from pathfollow.sim.trajectory_analysis import (
    arm_manipulability_series,
    arrival_time,
    governed_knot_times,
    nominal_path_param,
)
from pathfollow.viz.figure_common import component_colors
from pathfollow.viz.input_plots import plot_controls
from pathfollow.viz.limits_comparison import limits_comparison_figure
from pathfollow.viz.redundancy_comparison import redundancy_comparison_figure
from pathfollow.viz.run_figures import GOVERNED_FIGURE_NAMES, RUN_FIGURE_NAMES, write_run_figures
from pathfollow.viz.speed_plots import plot_speed

# tau_R, tau_L, tau_1 (N m), f_2 (N), tau_3 (N m): the synthetic run's initial burst
# (40, -30, 0, 125, 0) saturates inputs 1, 2 and 4; inputs 3 and 5 stay within.
LIMITS = [3.0, 3.0, 20.0, 60.0, 20.0]
SATURATED = {0, 1, 3}


def _limited(run: SyntheticRun, limits=LIMITS) -> dict[str, np.ndarray]:
    """The run as the plant would deliver it with ``limits``: demanded and clipped inputs."""
    tr = dict(run.traj)
    lim = np.asarray(limits, dtype=float)
    tr["controls_demanded"] = tr["controls"]
    tr["controls"] = np.clip(tr["controls"], -lim, lim)
    tr["speed_factor"] = np.ones_like(tr["t"])
    return tr


def _governed(run: SyntheticRun) -> dict[str, np.ndarray]:
    """A limited run whose governor slows the path to s = 0.7 around t = 20 s."""
    tr = _limited(run)
    t = tr["t"]
    s = 1.0 - 0.3 * np.exp(-(((t - 20.0) / 2.0) ** 2))
    tr["speed_factor"] = s
    # u = integral of udot s dt (trapezoidal), as the governed loop advances it.
    tr["path_param"] = np.concatenate(
        [[0.0], np.cumsum(0.5 * (s[1:] + s[:-1]) * np.diff(t) * UDOT)]
    )
    return tr


def _lines(ax: Axes, prefix: str) -> list:
    return [ln for ln in ax.get_lines() if ln.get_label().startswith(prefix)]


def _legend_texts(ax: Axes) -> list[str]:
    legend = ax.get_legend()
    return [] if legend is None else [t.get_text() for t in legend.get_texts()]


def _signature(fig: Figure) -> list[list[tuple]]:
    """What a figure's lines draw: data, colour, style, width, label; and its y-ranges."""
    out = []
    for ax in fig.axes:
        rows = [
            (
                tuple(np.asarray(ln.get_xdata(), dtype=float).round(12)),
                tuple(np.asarray(ln.get_ydata(), dtype=float).round(12)),
                ln.get_color(),
                ln.get_linestyle(),
                ln.get_linewidth(),
                ln.get_label() if not ln.get_label().startswith("_child") else "",
            )
            for ln in ax.get_lines()
        ]
        rows.append(("ylim", tuple(np.round(ax.get_ylim(), 9))))
        rows.append(("legend", tuple(_legend_texts(ax))))
        rows.append(("texts", tuple(t.get_text() for t in ax.texts)))
        out.append(rows)
    return out


def _assert_png(path: Path) -> None:
    assert path.is_file() and path.stat().st_size > 20_000, path
    with Image.open(path) as im:
        assert im.format == "PNG"
        im.verify()


# ------------------------------------------------------------------ plot_controls


def test_limits_are_dashed_lines_in_the_inputs_colours(synthetic_run: SyntheticRun) -> None:
    meta = synthetic_run.meta
    fig = plot_controls(
        _limited(synthetic_run),
        model=meta["model"],
        knot_times=meta["knot_times"],
        effort_limits=LIMITS,
    )
    colors = component_colors(5)
    groups = {0: [0, 1, 2, 4], 1: [3]}  # torques, then the prismatic joint's force
    for k, cols in groups.items():
        ax = fig.axes[k]
        for j in cols:
            lines = _lines(ax, f"_limit {j}")
            assert len(lines) == 2, (k, j)
            assert sorted(float(ln.get_ydata()[0]) for ln in lines) == [-LIMITS[j], LIMITS[j]]
            for ln in lines:
                assert ln.get_color() == colors[j]
                assert ln.get_linestyle() == "--"
        # The limits stay within the y-range, whatever the initial transient did to it.
        lo, hi = ax.get_ylim()
        top = max(LIMITS[j] for j in cols)
        assert lo < -top and hi > top
        assert _legend_texts(ax).count("limit") == 1


def test_saturated_inputs_show_their_demand(synthetic_run: SyntheticRun) -> None:
    meta = synthetic_run.meta
    fig = plot_controls(_limited(synthetic_run), model=meta["model"], effort_limits=LIMITS)
    colors = component_colors(5)
    drawn = {
        int(ln.get_label().split()[1]): ln for ax in fig.axes for ln in _lines(ax, "_demanded")
    }
    assert set(drawn) == SATURATED
    for j, ln in drawn.items():
        assert ln.get_color() == colors[j]
        assert ln.get_linestyle() == ":"
        assert ln.get_linewidth() < 1.0  # thinner than the delivered input
        np.testing.assert_array_equal(ln.get_ydata(), synthetic_run.traj["controls"][:, j])
    assert "demanded (saturated)" in _legend_texts(fig.axes[0])


def test_without_limits_the_figure_is_unchanged(synthetic_run: SyntheticRun) -> None:
    meta = synthetic_run.meta
    kwargs = {
        "model": meta["model"],
        "knot_times": meta["knot_times"],
        "approach_duration": meta["approach_duration"],
    }
    plain = _signature(plot_controls(synthetic_run.traj, **kwargs))
    # A limited trajectory's extra arrays are ignored without limits...
    tr = {**_limited(synthetic_run), "controls": synthetic_run.traj["controls"]}
    assert _signature(plot_controls(tr, **kwargs)) == plain
    assert _signature(plot_controls(synthetic_run.traj, effort_limits=None, **kwargs)) == plain
    # ... and so are limits that limit nothing.
    unlimited = [np.inf] * 5
    assert _signature(plot_controls(synthetic_run.traj, effort_limits=unlimited, **kwargs)) == (
        plain
    )
    # The figure of a run without limits: one line per input, the knots, the approach.
    n_lines = [len(ax.get_lines()) for ax in plot_controls(synthetic_run.traj, **kwargs).axes]
    assert n_lines == [4 + 4 + 1, 1 + 4 + 1]


# -------------------------------------------------------------------- plot_speed


def test_nominal_path_parameter_with_and_without_soft_start() -> None:
    t = np.linspace(0.0, 10.0, 10_001)
    np.testing.assert_allclose(nominal_path_param(t, 0.5, 0.0), 0.5 * t)
    u = nominal_path_param(t, 0.5, 2.0)
    after = t >= 2.0
    np.testing.assert_allclose(u[after], 0.5 * (t[after] - 1.0), atol=1e-12)
    # The quintic start: u, udot and uddot continuous at the end of the ramp, udot(0) = 0.
    udot = np.gradient(u, t)
    assert udot[0] == pytest.approx(0.0, abs=1e-6)
    i = int(np.searchsorted(t, 2.0))
    assert udot[i - 5] == pytest.approx(0.5, abs=1e-4)
    assert np.all(np.diff(u) >= 0)
    end = nominal_path_param(t, 0.5, 2.0, u0=1.0, path_end=3.0)
    assert end[0] == 1.0 and end.max() == 3.0
    assert arrival_time(t, end, 3.0) == pytest.approx(5.0, abs=1e-3)


def test_speed_figure_panels(synthetic_run: SyntheticRun) -> None:
    meta = synthetic_run.meta
    tr = _governed(synthetic_run)
    fig = plot_speed(
        tr,
        model=meta["model"],
        effort_limits=LIMITS,
        margin=0.9,
        nominal_rate=UDOT,
        ramp=0.0,
        scenario_name="synthetic",
        path_end=20.0,
    )
    ax_s, ax_u, ax_r = fig.axes[:3]
    np.testing.assert_array_equal(ax_s.get_lines()[0].get_ydata(), tr["speed_factor"])
    (nominal,) = [ln for ln in ax_u.get_lines() if ln.get_label().startswith("$u_{nom}$")]
    np.testing.assert_allclose(nominal.get_ydata(), np.minimum(UDOT * tr["t"], 20.0))
    # The nominal run arrives at 40 s; the slowed one has not arrived by then: no mark.
    arrivals = {ln.get_label(): ln for ln in ax_u.get_lines() if "arrival" in ln.get_label()}
    assert list(arrivals) == ["nominal arrival t = 40 s"]
    assert float(arrivals["nominal arrival t = 40 s"].get_xdata()[0]) == pytest.approx(40.0)
    levels = {ln.get_label(): float(ln.get_ydata()[0]) for ln in ax_r.get_lines()}
    assert levels["limit"] == 1.0 and levels["governor margin 0.9"] == 0.9
    # The demand ratio is the demanded inputs' (before the plant clipped them).
    (peak,) = [ln for ln in ax_r.get_lines() if ln.get_label() == "max over inputs"]
    expected = np.max(np.abs(tr["controls_demanded"]) / np.asarray(LIMITS), axis=1)
    np.testing.assert_allclose(peak.get_ydata(), expected)
    assert "speed governor" in fig.get_suptitle()


@pytest.mark.slow
def test_speed_png_only_for_a_governed_run(tmp_path: Path, synthetic_run: SyntheticRun) -> None:
    meta = {**synthetic_run.meta, "snapshots": False}
    context = {
        "knot_times": meta["knot_times"],
        "knot_params": meta["knot_params"],
        "model": meta["model"],
        "snapshots": False,
        "effort_limits": LIMITS,
        "governor_margin": 0.9,
        "nominal_rate": UDOT,
        "ramp": 0.0,
    }
    # Limits without a governor, and a governor that never slowed the path: no speed.png.
    written = write_run_figures(_limited(synthetic_run), tmp_path / "limited", **context)
    assert [p.name for p in written] == list(RUN_FIGURE_NAMES)
    assert not (tmp_path / "limited" / "speed.png").exists()
    written = write_run_figures(_governed(synthetic_run), tmp_path / "governed", **context)
    assert [p.name for p in written] == [*RUN_FIGURE_NAMES, *GOVERNED_FIGURE_NAMES]
    for path in written:
        _assert_png(path)


def test_a_governed_run_marks_its_own_knot_crossings() -> None:
    t = np.linspace(0.0, 10.0, 101)
    u = np.minimum(0.5 * t, 4.0)  # reaches u = 4 at t = 8, never u = 6
    got = governed_knot_times(t, u, [2.0, 6.0], [3.0, 9.0], nominal_rate=0.5)
    assert got[0] == pytest.approx(4.0)
    assert got[1] > t[-1]  # not reached: after the run, so drawn as outside it


# ------------------------------------------------------------------- bad inputs


@pytest.mark.parametrize(
    "limits", [[20.0] * 4, [20.0] * 6, [[20.0] * 5], [20.0, -1.0, 20.0, 200.0, 20.0]]
)
def test_bad_effort_limits_name_the_argument(
    tmp_path: Path, synthetic_run: SyntheticRun, limits: list
) -> None:
    meta = synthetic_run.meta
    tr = _governed(synthetic_run)
    model = meta["model"]
    with pytest.raises(ValueError, match="effort_limits"):
        plot_controls(tr, model=model, effort_limits=limits)
    with pytest.raises(ValueError, match="effort_limits"):
        plot_speed(tr, model=model, effort_limits=limits, nominal_rate=UDOT)
    with pytest.raises(ValueError, match="effort_limits"):
        write_run_figures(tr, tmp_path / "f", knot_times=[], model=model, effort_limits=limits)
    assert not (tmp_path / "f").exists()  # checked before anything is written
    with pytest.raises(ValueError, match="effort_limits"):
        limits_comparison_figure(
            tr,
            synthetic_run.traj,
            model=model,
            effort_limits=limits,
            margin=0.9,
            out=tmp_path / "c.png",
        )


def test_other_bad_arguments(tmp_path: Path, synthetic_run: SyntheticRun) -> None:
    model = synthetic_run.meta["model"]
    tr = _governed(synthetic_run)
    with pytest.raises(ValueError, match="nominal_rate"):
        plot_speed(tr, model=model, effort_limits=LIMITS, nominal_rate=0.0)
    with pytest.raises(ValueError, match="names"):
        limits_comparison_figure(
            tr,
            synthetic_run.traj,
            model=model,
            effort_limits=LIMITS,
            margin=0.9,
            out=tmp_path / "c.png",
            names=("only one",),
        )
    with pytest.raises(ValueError, match="runs"):
        redundancy_comparison_figure({}, model, tmp_path / "r.png")
    broken = dict(synthetic_run.traj)
    del broken["q"]
    with pytest.raises(ValueError, match=r"runs\['broken'\].*q"):
        redundancy_comparison_figure({"broken": broken}, model, tmp_path / "r.png")
    bad = {**tr, "controls_demanded": tr["controls_demanded"][:, :4]}
    with pytest.raises(ValueError, match="controls_demanded"):
        plot_controls(bad, model=model, effort_limits=LIMITS)


# ---------------------------------------------------------- comparison figures


@pytest.mark.slow
def test_comparison_figures_are_written(tmp_path: Path, synthetic_run: SyntheticRun) -> None:
    model = synthetic_run.meta["model"]
    other = dict(synthetic_run.traj)
    other["controls"] = 0.01 * other["controls"]
    other["q"] = other["q"] + np.array([0.0, 0.0, 0.0, 0.1, 0.05, -0.2])
    out = redundancy_comparison_figure(
        {"as published": synthetic_run.traj, "soft": other},
        model,
        tmp_path / "cmp" / "redundancy.png",
        scenario_names=["a", "b"],
    )
    assert out == tmp_path / "cmp" / "redundancy.png"
    _assert_png(out)
    out = limits_comparison_figure(
        _governed(synthetic_run),
        synthetic_run.traj,
        model=model,
        effort_limits=LIMITS,
        margin=0.9,
        out=tmp_path / "cmp" / "limits.png",
    )
    _assert_png(out)


def test_arm_manipulability_matches_finite_differences(synthetic_run: SyntheticRun) -> None:
    model = synthetic_run.meta["model"]
    q = synthetic_run.traj["q"][::500]
    w = arm_manipulability_series(model, q)
    h = 1e-6
    for qi, wi in zip(q, w, strict=True):
        jac = np.empty((3, 3))
        for k in range(3):
            dq = np.zeros(6)
            dq[3 + k] = h
            jac[:, k] = (end_effector(qi + dq) - end_effector(qi - dq)) / (2 * h)
        assert wi == pytest.approx(np.sqrt(np.linalg.det(jac @ jac.T)), rel=1e-6)
