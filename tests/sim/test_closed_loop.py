"""The closed loop: the paper's C3 case end to end, determinism, the digital controller."""

from __future__ import annotations

import numpy as np
import pytest

from pathfollow.runner import run_setup

pytestmark = pytest.mark.slow


def test_paper_k4_follows_the_path(paper_k4_run):
    s = paper_k4_run.summary
    assert s["completed"], s.get("failure")
    assert s["t_end"] == pytest.approx(40.0)
    # An independent implementation reaches ~5e-11; the issue asks for <= 1e-6 m.
    assert s["max_path_error_after_approach"] <= 1e-6
    assert s["final_path_error"] <= 1e-6
    assert s["max_velocity_error_after_1s"] <= 1e-4


def test_paper_k4_lyapunov_identity(paper_k4_run):
    """Vdot = -e_z^T K_d e_z along the closed loop (eq. 31), where float64 resolves it."""
    res = paper_k4_run.summary["lyapunov_residual"]
    # Integrated in error coordinates, e_z decays to truly tiny values within ~0.15 s, so
    # only the start of the run is resolvable (133 samples at 1 kHz).
    assert res["samples"] >= 100, res
    assert res["max"] <= 1e-6, res
    assert res["median"] <= 1e-8, res


def test_paper_k4_velocity_error_decays_like_the_lyapunov_function(paper_k4_run):
    """V(t) = 1/2 e_z^T Q* e_z must not grow while e_z is resolvable (Vdot <= 0, eq. 32)."""
    tr = paper_k4_run.trajectory
    sel = (tr["t"] > 0.01) & (tr["t"] < 0.05)
    assert np.all(tr["lyapunov_vdot"][sel] < 0)


def test_rolling_constraint_holds_along_the_run(paper_k4_run):
    """A(q_p) qdot_p = 0 (eq. 9), with qdot_p from finite differences of the saved q."""
    tr = paper_k4_run.trajectory
    t, q = tr["t"], tr["q"]
    xd = np.gradient(q[:, 0], t)
    yd = np.gradient(q[:, 1], t)
    th = q[:, 2]
    residual = -np.sin(th) * xd + np.cos(th) * yd
    speed = np.hypot(xd, yd)
    interior = slice(50, -50)
    assert np.max(np.abs(residual[interior])) <= 1e-4 * max(1.0, np.max(speed))


def test_paper_k4_controls_continuous_at_knots(paper_k4_run):
    s = paper_k4_run.summary
    assert len(s["knot_control_jump"]) == 3
    assert max(s["knot_control_jump"]) < 0.05


def test_digital_1ms_diverges_with_a_clear_message(digital_1ms_run):
    s = digital_1ms_run.summary
    assert not s["completed"]
    assert s["status"] == "diverged"
    bound = s["controller"]["sample_time_bound"]
    assert 1e-4 < bound < 1e-3  # about 2 lambda_min(Q*)/k_d = 0.34 ms on this robot
    msg = s["failure"]
    assert "Ts" in msg and "ms" in msg and "t = " in msg and "K" in msg
    assert digital_1ms_run.raw.t_fail is not None and digital_1ms_run.raw.t_fail < 0.5
    # The partial trajectory is kept and is finite up to the failure.
    assert len(digital_1ms_run.trajectory["t"]) >= 2
    assert np.all(np.isfinite(digital_1ms_run.trajectory["q"]))


def test_same_input_same_output_bit_for_bit(short_setup):
    a = run_setup(short_setup).trajectory
    b = run_setup(short_setup).trajectory
    for key in a:
        assert a[key].tobytes() == b[key].tobytes(), key
