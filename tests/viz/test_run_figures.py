"""The run figures: every file written, valid PNGs, atomic replacement, robust inputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image
from viz_synthetic import SyntheticRun, truncate

from pathfollow.viz.error_plots import plot_reference
from pathfollow.viz.figure_common import save_figure
from pathfollow.viz.input_plots import plot_controls, plot_controls_knots
from pathfollow.viz.path_plots import plot_curvature_torsion
from pathfollow.viz.run_figures import RUN_FIGURE_NAMES, write_run_figures
from pathfollow.viz.style import load_trajectory

EXPECTED = [*RUN_FIGURE_NAMES, "robot-snapshots.png"]


def _write(run: SyntheticRun, out: Path, **overrides: object) -> list[Path]:
    meta = {**run.meta, **overrides}
    return write_run_figures(
        run.traj,
        out,
        knot_times=meta["knot_times"],
        knot_params=meta["knot_params"],
        approach_duration=meta["approach_duration"],
        scenario_name=meta["scenario_name"],
        frame=meta["frame"],
        path_xyz=meta["path_xyz"],
        path_u=meta.get("path_u"),
        model=meta["model"],
        snapshots=bool(meta.get("snapshots", True)),
    )


def _assert_valid_png(path: Path) -> None:
    assert path.stat().st_size > 20_000, f"{path.name} is suspiciously small"
    assert path.stat().st_size < 3_000_000, f"{path.name} is suspiciously large"
    with Image.open(path) as im:
        assert im.format == "PNG"
        im.verify()
    with Image.open(path) as im:
        w, h = im.size
        assert 500 <= w <= 3000 and 300 <= h <= 3000, (path.name, im.size)


def _no_temp_files(directory: Path) -> None:
    leftovers = [p.name for p in directory.iterdir() if p.name.startswith(".")]
    assert leftovers == []


@pytest.mark.slow
def test_writes_every_figure_as_a_valid_png(tmp_path: Path, synthetic_run: SyntheticRun) -> None:
    written = _write(synthetic_run, tmp_path / "figures")
    assert [p.name for p in written] == EXPECTED
    for path in written:
        assert path.parent == tmp_path / "figures"
        _assert_valid_png(path)
    _no_temp_files(tmp_path / "figures")


@pytest.mark.slow
def test_partial_run_with_knots_beyond_its_end(tmp_path: Path, synthetic_run: SyntheticRun) -> None:
    # Cut just after the first knot: its zoom is clipped, the other three lie outside.
    run = truncate(synthetic_run, 8.1)
    u_dense = np.linspace(0.0, 20.0, len(run.meta["path_xyz"]))
    written = _write(run, tmp_path, path_u=u_dense)
    assert [p.name for p in written] == EXPECTED
    for path in written:
        _assert_valid_png(path)


@pytest.mark.slow
@pytest.mark.parametrize("t_stop", [0.0, 0.01])
def test_one_or_two_samples_still_draw(
    tmp_path: Path, synthetic_run: SyntheticRun, t_stop: float
) -> None:
    run = truncate(synthetic_run, t_stop)
    assert len(run.traj["t"]) in (1, 2)
    written = _write(run, tmp_path, snapshots=False)
    assert [p.name for p in written] == list(RUN_FIGURE_NAMES)
    for path in written:
        assert path.stat().st_size > 10_000


def test_no_knots_and_bishop_labels(synthetic_run: SyntheticRun) -> None:
    tr = synthetic_run.traj
    fig = plot_curvature_torsion(tr, knot_times=[], frame="bishop")
    labels = " ".join(ax.get_ylabel() for ax in fig.axes)
    assert "k_1" in labels and "k_2" in labels
    fig = plot_controls_knots(tr, knot_times=[])
    assert any("no interior knots" in t.get_text() for ax in fig.axes for t in ax.texts)


def test_controls_scale_ignores_the_initial_burst(synthetic_run: SyntheticRun) -> None:
    # The synthetic torques start at ~40 N·m and stay within ~±3 N·m afterwards: the
    # axes must show the latter (knot jumps readable) and say what was cut off.
    fig = plot_controls(synthetic_run.traj, knot_times=synthetic_run.meta["knot_times"])
    ax_t = fig.axes[0]
    lo, hi = ax_t.get_ylim()
    assert hi < 10.0 and lo > -10.0
    assert any("off scale" in t.get_text() for t in ax_t.texts)


def test_knot_zoom_has_a_cell_per_knot(synthetic_run: SyntheticRun) -> None:
    knots = synthetic_run.meta["knot_times"]
    fig = plot_controls_knots(synthetic_run.traj, knot_times=knots)
    # Two axes (torques, force) per knot.
    assert len(fig.axes) == 2 * len(knots)
    for k, tk in enumerate(knots):
        lo, hi = fig.axes[2 * k].get_xlim()
        assert lo == pytest.approx(tk - 0.3) and hi == pytest.approx(tk + 0.3)


def test_failed_save_leaves_the_old_file_intact(
    tmp_path: Path, synthetic_run: SyntheticRun, monkeypatch: pytest.MonkeyPatch
) -> None:
    target = tmp_path / "errors.png"
    target.write_bytes(b"previous complete file")

    def broken_savefig(self: Figure, fname: object, **kwargs: object) -> None:
        # Write part of a file first, as an interrupted save would.
        Path(fname).write_bytes(b"\x89PNG partial")  # type: ignore[arg-type]
        raise RuntimeError("disk full")

    monkeypatch.setattr(Figure, "savefig", broken_savefig)
    with pytest.raises(RuntimeError, match="disk full"):
        write_run_figures(synthetic_run.traj, tmp_path, knot_times=synthetic_run.meta["knot_times"])
    assert target.read_bytes() == b"previous complete file"
    _no_temp_files(tmp_path)


def test_successful_save_replaces_the_file(tmp_path: Path, synthetic_run: SyntheticRun) -> None:
    target = tmp_path / "reference.png"
    target.write_bytes(b"old")
    fig = plot_reference(synthetic_run.traj, approach_duration=5.0)
    assert save_figure(fig, target) == target
    _assert_valid_png(target)
    _no_temp_files(tmp_path)


def test_rejects_missing_or_misshapen_arrays(synthetic_run: SyntheticRun) -> None:
    tr = dict(synthetic_run.traj)
    del tr["z_ref"]
    with pytest.raises(ValueError, match="z_ref"):
        load_trajectory(tr)
    tr = dict(synthetic_run.traj)
    tr["q"] = tr["q"][:, :5]
    with pytest.raises(ValueError, match="'q'"):
        load_trajectory(tr, sizes=(6, 5))
    # Without the model's sizes the robot's arrays must still agree with each other.
    tr = dict(synthetic_run.traj)
    tr["controls"] = tr["controls"][:, :4]
    with pytest.raises(ValueError, match="'controls'"):
        load_trajectory(tr)


def test_accepts_an_npz_file(tmp_path: Path, synthetic_run: SyntheticRun) -> None:
    np.savez(tmp_path / "trajectory.npz", **synthetic_run.traj)
    with np.load(tmp_path / "trajectory.npz") as npz:
        tr = load_trajectory(npz)
    assert tr["S"].shape == (len(tr["t"]), 3, 3)
