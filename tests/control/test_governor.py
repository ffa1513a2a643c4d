"""The speed governor and actuator limits against independent routes.

The governor's rate is checked against a linear program (scipy's ``linprog``) over the
same constraints; the governed law's exact ``zdot_ref`` against central differences along
the governed motion (``sdot`` included); its torque against eq. 27 with that
``zdot_ref``; the Lyapunov identity with the governor acting; and a saturating plant's
saved motion against the forward dynamics under the saturated torques.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog
from tests.control.test_laws import _d_along, _jit

import pathfollow  # noqa: F401  (tests/conftest.py calls configure())
from pathfollow.control.governor import SpeedGovernor
from pathfollow.control.laws import dynamic_torques
from pathfollow.errors import InputError
from pathfollow.robot import G_f
from pathfollow.robot.reduction import forward_dynamics
from pathfollow.runner import path_length, prepare, run_setup
from pathfollow.scenario import load_scenario, scenario_from_mapping
from pathfollow.sim.outputs import lyapunov_terms


def _scenario(name: str, **sections):
    data = load_scenario(name).model_dump(exclude_none=True)
    for key, value in sections.items():
        data[key] = data.get(key, {}) | value
    return scenario_from_mapping(data)


# -- the rate law ------------------------------------------------------------------------------

GOV = SpeedGovernor(
    jnp.array([20.0, 20.0, 20.0, 200.0, math.inf]), jnp.asarray(0.9), jnp.asarray(1.0),
    jnp.asarray(20.0),
)  # fmt: skip


def _lp_interval(tau0, tau_s, bound):
    """min and max sdot with |tau0 + sdot tau_s| <= bound, by linear programming."""
    finite = np.isfinite(bound)
    a = np.concatenate([tau_s[finite], -tau_s[finite]])[:, None]
    b = np.concatenate([bound[finite] - tau0[finite], bound[finite] + tau0[finite]])
    ends = []
    for c in (1.0, -1.0):
        res = linprog([c], A_ub=a, b_ub=b, bounds=[(None, None)], method="highs")
        if res.status == 2:
            return None
        ends.append(res.x[0] if res.status == 0 else -c * math.inf)
    return ends[0], ends[1]


@settings(max_examples=150, deadline=None)
@given(
    tau0=st.lists(st.floats(-40, 40), min_size=5, max_size=5),
    tau_s=st.lists(st.floats(-30, 30), min_size=5, max_size=5),
    s=st.floats(0.0, 1.0),
)
def test_rate_is_the_recovery_clipped_into_the_admissible_interval(tau0, tau_s, s):
    tau0, tau_s = np.array(tau0), np.array(tau_s)
    tau0[3] *= 10.0  # the prismatic joint's limit is 200 N
    tau_s[np.abs(tau_s) < 1e-6] = 0.0
    sdot = float(GOV.rate(jnp.asarray(s), jnp.asarray(tau0), jnp.asarray(tau_s)))
    brake = 20.0
    assert -brake * s - 1e-12 <= sdot <= brake * (1.0 - s) + 1e-12
    interval = _lp_interval(tau0, tau_s, 0.9 * np.asarray(GOV.limits))
    if interval is None:
        assert sdot == pytest.approx(-brake * s)
        return
    lo, hi = interval
    expected = float(np.clip(np.clip(1.0 - s, lo, hi), -brake * s, brake * (1.0 - s)))
    assert sdot == pytest.approx(expected, rel=1e-9, abs=1e-9)
    if lo <= sdot <= hi:
        bound = 0.9 * np.asarray(GOV.limits)
        assert np.all(np.abs(tau0 + sdot * tau_s) <= bound + 1e-9 * (1 + np.abs(tau0)))


# -- the governed law --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def limited_run():
    """paper-k4-limits over its first 4 s: the governor slows the path near t = 2.4 s."""
    return run_setup(prepare(_scenario("paper-k4-limits", simulation={"t_end": 4.0})))


@pytest.fixture(scope="module")
def governed(limited_run):
    return limited_run.setup.controller


def _governed_states(run, n: int, seed: int, scale: float = 1e-4):
    """States along the governed run (half of them where the governor holds a torque at
    its margin), with a small velocity error added."""
    traj = run.trajectory
    ratio = np.max(np.abs(traj["controls_demanded"]) / np.asarray(run.setup.plant.limits), axis=1)
    held = np.flatnonzero(np.abs(ratio - 0.9) < 1e-6)
    rng = np.random.default_rng(seed)
    picks = np.concatenate([rng.choice(held, n // 2), rng.integers(0, len(ratio), n - n // 2)])
    n_q = traj["q"].shape[1]
    for i in picks:
        e_z = jnp.asarray(rng.normal(scale=scale, size=traj["z"].shape[1]))
        yield (jnp.asarray(traj["q"][i]), jnp.asarray(traj["path_param"][i]),
               jnp.asarray(traj["t"][i]), jnp.asarray(traj["speed_factor"][i]), e_z)  # fmt: skip
    assert n_q == 6


@_jit
def _governed_out(ctrl, q, u, t, s, e_z):
    out, z = ctrl.governed(t, q, u, s, lambda zr: zr + e_z)
    return out, z


@pytest.mark.slow
def test_governed_torque_is_eq_27_with_its_own_zdot_ref(governed, limited_run):
    model = governed.model
    for q, u, t, s, e_z in _governed_states(limited_run, 6, seed=1):
        out, z = _governed_out(governed, q, u, t, s, e_z)
        full = dynamic_torques(model, q, z, out.z_ref, out.zdot_ref, governed.gains.Kd)
        np.testing.assert_allclose(out.u, full, rtol=1e-10, atol=1e-9)


@pytest.mark.slow
def test_governed_exact_zdot_ref_matches_central_differences(governed, limited_run):
    h = 1e-6

    @_jit
    def check(ctrl, q, u, t, s, e_z):
        out, z = ctrl.governed(t, q, u, s, lambda zr: zr + e_z)
        sdot = out.speed_rate
        qd = G_f(ctrl.model, q) @ z

        # The path advances by the integral of s(t) udot_nom(t): trapezoid, second order.
        def rate(dt):
            return ctrl.reference.udot(t + dt) * (s + sdot * dt)

        plus = ctrl.z_ref(q + h * qd, u + 0.5 * h * (rate(0.0) + rate(h)), t + h,
                          speed=s + h * sdot)[0]  # fmt: skip
        minus = ctrl.z_ref(q - h * qd, u - 0.5 * h * (rate(0.0) + rate(-h)), t - h,
                           speed=s - h * sdot)[0]  # fmt: skip
        ratio = jnp.max(jnp.abs(out.u) / ctrl.governor.limits)
        return out.zdot_ref, (plus - minus) / (2 * h), sdot, ratio

    regimes = set()
    for q, u, t, s, e_z in _governed_states(limited_run, 12, seed=2):
        zrd, fd, sdot, ratio = check(governed, q, u, t, s, e_z)
        np.testing.assert_allclose(zrd, fd, rtol=1e-5, atol=1e-5 * float(jnp.max(jnp.abs(zrd))))
        if abs(float(ratio) - 0.9) < 1e-6:
            regimes.add("held at the margin")
        elif float(sdot) < 0:
            regimes.add("braking")
        else:
            regimes.add("recovering")
    # Not a vacuous check: the governor acted (its constraint was active) at some states.
    assert "held at the margin" in regimes, regimes


@pytest.mark.slow
def test_lyapunov_identity_holds_with_the_governor_acting(governed, limited_run):
    """Vdot = -e_z^T K_d e_z (eq. 31) when nothing saturates, sdot != 0 included."""
    rates = []
    for q, u, t, s, e_z in _governed_states(limited_run, 6, seed=3, scale=1e-2):
        out, z = _governed_out(governed, q, u, t, s, e_z)
        rates.append(float(out.speed_rate))
        vdot, target, floor = lyapunov_terms(governed, q, z, out.u, out.z_ref, out.zdot_ref)
        assert abs(float(vdot - target)) <= 1e-8 * abs(float(target)) + 1e3 * float(floor)
    assert any(abs(r) > 1e-3 for r in rates), rates


@pytest.mark.slow
def test_error_dynamics_still_exponential_when_governed(governed, limited_run):
    """With z = z_ref imposed and u advancing at s udot_nom, edot_d = -K_k e_d (eq. 28)."""

    @_jit
    def check(ctrl, q, u, t, s):
        z_ref, (_, d_des) = ctrl.z_ref(q, u, t, speed=s)
        d, d_dot = jax.jvp(
            lambda qq, uu: _d_along(ctrl, qq, uu),
            (q, u),
            (G_f(ctrl.model, q) @ z_ref, ctrl.path_rate(t, s)),
        )
        return ctrl.reference.d_des_dot(t) - d_dot, -ctrl.gains.Kk * (d_des - d)

    for q, u, t, s, _ in _governed_states(limited_run, 6, seed=4):
        e_d_dot, expected = check(governed, q, u, t, 0.5 * s)
        np.testing.assert_allclose(e_d_dot, expected, rtol=1e-9, atol=1e-9)


# -- runs ----------------------------------------------------------------------------------------


@pytest.mark.slow
def test_governed_run_stays_within_the_limits_and_slows_down(limited_run):
    traj, summary = limited_run.trajectory, limited_run.summary
    limits = np.array([20.0, 20.0, 20.0, 200.0, 20.0])
    assert summary["completed"]
    assert np.all(np.abs(traj["controls"]) <= limits)
    # The governor kept the demand itself within 90 % of the limits: nothing saturated.
    assert np.all(np.abs(traj["controls_demanded"]) <= 0.9 * limits * (1 + 1e-9))
    assert summary["actuators"]["saturated_s"] == [0.0] * 5
    assert summary["actuators"]["max_demand_ratio"] == pytest.approx(0.9, abs=1e-6)
    s = traj["speed_factor"]
    assert s.min() < 0.99 and summary["governor"]["min_speed_factor"] == pytest.approx(s.min())
    # The path parameter advances at s udot_nom(t): the trapezoid integral of the saved
    # speed factor gives it back, and it lags the nominal advance.
    ref = limited_run.setup.controller.reference
    t = traj["t"]
    rate = s * np.asarray([float(ref.udot(jnp.asarray(x))) for x in t])
    u_int = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))])
    np.testing.assert_allclose(traj["path_param"], u_int, atol=1e-6)
    assert traj["path_param"][-1] < ref.time_to_advance(0.0) + 4.0 - 1.0 - 1e-3


def test_a_governed_run_cut_short_by_t_end_says_when_the_unslowed_path_ends(limited_run):
    # t_end = 4 s of a path that takes ~21 s even unslowed: the summary's nominal arrival
    # is the unslowed traverse (not t_end), and the warning blames t_end, not the governor.
    summary, setup = limited_run.summary, limited_run.setup
    scenario = setup.scenario
    unslowed = scenario.traverse_duration(path_length(scenario, setup.path))
    assert scenario.run_duration() == 4.0 and unslowed > 20.0
    assert not summary["governor"]["arrived"]
    assert summary["governor"]["nominal_arrival_time"] == pytest.approx(unslowed, rel=1e-12)
    cut = [w for w in summary["warnings"] if "not reached within t_end = 4 s" in w]
    assert len(cut) == 1
    assert f"even unslowed the path ends at {unslowed:.4g} s" in cut[0]
    assert "governor slowed" not in cut[0]


@pytest.mark.slow
def test_saturating_plant_moves_under_the_saturated_torques():
    """Limits without a governor: the inputs saturate, and the saved motion is the forward
    dynamics under the delivered (clipped) torques, not the demanded ones."""
    # The paper's step start asks 3 195 N m at t = 0: saturated from the first sample.
    limits = np.array([50.0, 50.0, 50.0, 300.0, 50.0])
    sc = _scenario(
        "paper-k4",
        robot={"effort_limits": limits.tolist()},
        # Saved at 20 kHz: the accelerations are hundreds of rad/s^2, and the check takes
        # central differences of the saved z.
        simulation={"t_end": 0.3, "output_rate": 20000.0},
    )
    run = run_setup(prepare(sc))
    traj, summary = run.trajectory, run.summary
    assert np.all(np.abs(traj["controls"]) <= limits)
    over = np.abs(traj["controls_demanded"]) > limits
    assert over.any(), "the test needs saturation to mean anything"
    assert sum(summary["actuators"]["saturated_s"]) > 0.0
    model = run.setup.controller.model
    dt = traj["t"][1] - traj["t"][0]
    # Samples inside saturated stretches (and their neighbours saturated too).
    idx = [i for i in range(1, len(traj["t"]) - 1) if over[i - 1 : i + 2].all(axis=0).any()]
    idx = idx[:: max(1, len(idx) // 10)][:10]
    assert idx
    for i in idx:
        q, z = traj["q"][i], traj["z"][i]
        zdot_fd = (traj["z"][i + 1] - traj["z"][i - 1]) / (2 * dt)
        _, zdot_sat = forward_dynamics(model, jnp.asarray(q), jnp.asarray(z),
                                       jnp.asarray(traj["controls"][i]))  # fmt: skip
        _, zdot_dem = forward_dynamics(model, jnp.asarray(q), jnp.asarray(z),
                                       jnp.asarray(traj["controls_demanded"][i]))  # fmt: skip
        err_sat = np.abs(zdot_fd - np.asarray(zdot_sat)).max()
        err_dem = np.abs(zdot_fd - np.asarray(zdot_dem)).max()
        assert err_sat < 0.05 * max(1.0, np.abs(zdot_fd).max())
        assert err_sat < err_dem


# -- scenario keys -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("sections", "field", "words"),
    [
        ({"controller": {"governor": {}}, "robot": {"effort_limits": [1.0, 2.0]}},
         "robot.effort_limits", "needs 5 values"),
        ({"robot": {"effort_limits": "urdf"}}, "robot.effort_limits", "has none"),
        ({"controller": {"governor": {}, "sample_time": 1e-4, "zdot_ref": "backward-difference"}},
         "controller.governor", "exact zdot_ref"),
    ],
)  # fmt: skip
def test_invalid_limit_keys_name_the_field(sections, field, words):
    data = load_scenario("paper-k4-limits").model_dump(exclude_none=True)
    for key, value in sections.items():
        data[key] = data[key] | value
    with pytest.raises(InputError) as exc:
        prepare(scenario_from_mapping(data))
    assert exc.value.field == field and words in str(exc.value)


def test_governor_needs_limits_and_smooth_frame_rates():
    data = load_scenario("paper-k3").model_dump(exclude_none=True)
    data["controller"]["governor"] = {}
    with pytest.raises(InputError, match=r"robot\.effort_limits"):
        scenario_from_mapping(data)
    data["robot"]["effort_limits"] = [20.0] * 5
    with pytest.raises(InputError) as exc:
        prepare(scenario_from_mapping(data))
    assert exc.value.field == "controller.governor" and "C3" in str(exc.value)


def test_urdf_limits_come_from_the_urdf():
    setup = prepare(load_scenario("tiago-paper-path-limits"))
    np.testing.assert_array_equal(
        np.asarray(setup.plant.limits), np.asarray(setup.controller.model.effort_limits)
    )
    np.testing.assert_array_equal(
        np.asarray(setup.controller.governor.limits), np.asarray(setup.plant.limits)
    )


@pytest.mark.slow
def test_digital_loop_applies_the_saturated_torque():
    """The compiled digital loop clips what it holds: the paper's 3 195 N m start is cut to
    the limit."""
    limits = [50.0, 50.0, 50.0, 300.0, 50.0]
    sc = _scenario(
        "paper-k4",
        robot={"effort_limits": limits},
        controller={"sample_time": 1e-4},
        simulation={"t_end": 0.05},
    )
    run = run_setup(prepare(sc))
    traj = run.trajectory
    u = traj["controls"]
    assert np.all(np.abs(u) <= np.asarray(limits))
    assert np.any(np.isclose(np.abs(u), np.asarray(limits), rtol=0, atol=0))
    assert np.max(np.abs(traj["controls_demanded"][0])) > 1000.0
