"""The speed governor in the digital controller: its speed factor carried across samples.

The discrete step of ``s`` against the closed form of the relaxations it follows; the
governed digital loop against the ungoverned one on paper-k4-limits (which saturates
there) and where no limit is near (where they must agree); the real-time step and the
host loop against the compiled loop's samples.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pathfollow  # noqa: F401  (tests/conftest.py calls configure())
from pathfollow.control.governor import SpeedGovernor
from pathfollow.control.realtime import RealTimeController
from pathfollow.errors import InputError
from pathfollow.runner import prepare, run_setup
from pathfollow.scenario import load_scenario, scenario_from_mapping
from pathfollow.sim.host_loop import RK4HostPlant, simulate_host

#: Within the sample-time bound of paper-k4-limits (0.34 ms at K_d = 500).
TS = 2e-4
#: Past t = 2.41 s, where the ungoverned law asks 1.9x the left wheel's limit.
T_END = 2.6
LIMITS = np.array([20.0, 20.0, 20.0, 200.0, 20.0])

GOV = SpeedGovernor(jnp.asarray(LIMITS), jnp.asarray(0.9), jnp.asarray(1.0), jnp.asarray(20.0))


def _digital(governor: bool = True, limits=None, t_end: float = T_END):
    """paper-k4-limits under the digital controller, one saved row per sample."""
    data = load_scenario("paper-k4-limits").model_dump(exclude_none=True)
    if not governor:
        del data["controller"]["governor"]
    if limits is not None:
        data["robot"]["effort_limits"] = list(limits)
    data["controller"]["sample_time"] = TS
    data["simulation"] |= {"t_end": t_end, "output_rate": 1.0 / TS}
    return prepare(scenario_from_mapping(data))


# -- the discrete step of s ----------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(
    # XLA's CPU backend flushes subnormals to zero: an s of 1e-311 is 0 inside the
    # compiled step, so the Python float it came from is no reference for it.
    s=st.floats(0.0, 1.0, allow_subnormal=False),
    tau0=st.lists(st.floats(-40, 40), min_size=5, max_size=5),
    tau_s=st.lists(st.floats(-30, 30), min_size=5, max_size=5),
    dt=st.floats(0.0, 10.0),
)
def test_governor_step_keeps_s_in_its_bounds_and_starts_at_the_chosen_rate(s, tau0, tau_s, dt):
    s_j, tau0, tau_s = jnp.asarray(s), jnp.asarray(tau0), jnp.asarray(tau_s)
    sdot = GOV.rate(s_j, tau0, tau_s)
    s_next = float(GOV.speed_after(s_j, sdot, jnp.asarray(dt)))
    assert 0.0 <= s_next <= 1.0
    # Monotone towards the target the rate points at, never past it.
    if float(sdot) > 0:
        assert s - 1e-15 <= s_next <= 1.0
    elif float(sdot) < 0:
        assert 0.0 <= s_next <= s + 1e-15
    else:
        assert s_next == s
    # The step's rate at the sample is the rate the torques were computed with.
    slope = jax.jvp(lambda h: GOV.speed_after(s_j, sdot, h), (0.0,), (1.0,))[1]
    assert float(slope) == pytest.approx(float(sdot), rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("s", [0.0, 0.3, 0.999, 1.0])
def test_governor_step_is_exact_for_recovery_and_braking(s):
    """``recover (1 - s)`` and ``-brake s`` are linear relaxations: their exponentials."""
    s_j, dt = jnp.asarray(s), 0.37
    free = jnp.zeros(5)  # no input depends on sdot and none is loaded: recovery
    sdot = GOV.rate(s_j, free, free)
    assert float(sdot) == pytest.approx(1.0 * (1.0 - s))
    expected = 1.0 - (1.0 - s) * math.exp(-1.0 * dt)
    assert float(GOV.speed_after(s_j, sdot, dt)) == pytest.approx(expected, rel=1e-14)
    held = jnp.array([30.0, 0, 0, 0, 0])  # beyond its margin at any sdot: brake
    sdot = GOV.rate(s_j, held, jnp.zeros(5))
    assert float(sdot) == pytest.approx(-20.0 * s)
    expected = s * math.exp(-20.0 * dt)
    assert float(GOV.speed_after(s_j, sdot, dt)) == pytest.approx(expected, rel=1e-14)


# -- the governed digital loop ---------------------------------------------------------------


@pytest.fixture(scope="module")
def ungoverned_run():
    return run_setup(_digital(governor=False))


@pytest.fixture(scope="module")
def governed_run():
    return run_setup(_digital())


@pytest.mark.slow
def test_governed_digital_loop_never_exceeds_a_limit(ungoverned_run, governed_run):
    bare = ungoverned_run.trajectory
    # Not a vacuous check: without the governor this digital run saturates.
    assert np.max(np.abs(bare["controls_demanded"]) / LIMITS) > 1.5
    assert sum(ungoverned_run.summary["actuators"]["saturated_s"]) > 0.0

    traj, summary = governed_run.trajectory, governed_run.summary
    assert summary["completed"] and summary["controller"]["sample_time"] == TS
    # One saved row per sample: the controls are what each sample held, and the demand
    # recomputed at the sample's state is what it computed.
    applied, demanded = traj["controls"], traj["controls_demanded"]
    np.testing.assert_allclose(applied, demanded, rtol=0, atol=1e-9 * LIMITS.max())
    ratio = np.max(np.abs(demanded) / LIMITS, axis=1)
    after_start = traj["t"] >= governed_run.setup.scenario.reference.udot_ramp
    assert ratio[after_start].max() < 1.0
    assert ratio.max() <= 0.9 + 1e-9  # the margin, at every sample
    assert summary["actuators"]["saturated_s"] == [0.0] * 5
    assert summary["actuators"]["max_demand_ratio"] == pytest.approx(0.9, abs=1e-6)
    s = traj["speed_factor"]
    assert np.all((s >= 0.0) & (s <= 1.0))
    assert s.min() < 0.97  # the governor slowed the path
    assert summary["governor"]["min_speed_factor"] == pytest.approx(s.min())


@pytest.mark.slow
def test_governed_digital_path_advances_at_s_udot_nom(governed_run):
    """Over each sample u advances at s(t) udot_nom(t), both held over each plant sub-step
    (the frozen-time RK4 of the ungoverned loop's u): the sum over the sub-steps, with s
    at a sub-step's start between the saved values at the sample's ends (its curvature is
    ~1e-7 within a sample: ~1e-7 in u over the run)."""
    traj, setup = governed_run.trajectory, governed_run.setup
    ref = setup.controller.reference
    n_sub = setup.options.substeps()
    t, s = traj["t"], traj["speed_factor"]
    frac = np.arange(n_sub) / n_sub
    at = t[:-1, None] + TS * frac
    s_at = s[:-1, None] + (s[1:] - s[:-1])[:, None] * frac
    udot = np.asarray(jax.vmap(ref.udot)(jnp.asarray(at.ravel()))).reshape(at.shape)
    steps = (TS / n_sub) * np.sum(udot * s_at, axis=1)
    np.testing.assert_allclose(traj["path_param"], np.concatenate([[0.0], np.cumsum(steps)]),
                               rtol=0, atol=1e-6)  # fmt: skip
    nominal = (TS / n_sub) * np.sum(udot)
    assert traj["path_param"][-1] < nominal - 1e-3


@pytest.mark.slow
def test_real_time_step_equals_the_governed_digital_loop(governed_run):
    """The compiled step, fed the compiled loop's saved states from the start, gives its
    torques and carries the same speed factor, sample by sample.

    The two programs of the same law round apart by ~5e-12 N m. Where the governor acts,
    ``sdot = (margin limit_i - tau0_i) / tau_s,i`` passes that on to the other inputs
    times ``|tau_s,j / tau_s,i|`` (up to ~100 here): 1e-11 of the torque scale there,
    1e-12 while it is idle (s = 1).
    """
    setup, traj = governed_run.setup, governed_run.trajectory
    step = RealTimeController(setup.controller, sample_time=TS)
    assert step.speed_factor == 1.0
    scale = np.abs(traj["controls"]).max()
    n = len(traj["t"])
    tau_err, s_err = np.zeros(n), np.zeros(n)
    for i in range(n):
        s_err[i] = abs(step.speed_factor - traj["speed_factor"][i])
        tau = step.step(traj["q"][i], traj["z"][i], traj["path_param"][i], traj["t"][i])
        tau_err[i] = np.abs(tau - traj["controls"][i]).max() / scale
    idle = traj["speed_factor"] == 1.0
    assert idle.any() and traj["speed_factor"].min() < 0.97  # the recursion was exercised
    assert s_err.max() <= 1e-12, s_err.max()
    assert tau_err[idle].max() <= 1e-12, tau_err[idle].max()
    assert tau_err.max() <= 1e-11, tau_err.max()
    step.reset()
    assert step.speed_factor == 1.0


@pytest.mark.slow
def test_governor_that_never_acts_leaves_the_digital_run_unchanged():
    """Limits far beyond any demand: s stays 1 and the run is the ungoverned one."""
    wide = LIMITS * 1e3
    governed = run_setup(_digital(limits=wide, t_end=0.3))
    bare = run_setup(_digital(governor=False, limits=wide, t_end=0.3))
    assert governed.summary["completed"] and bare.summary["completed"]
    assert np.all(governed.trajectory["speed_factor"] == 1.0)
    for key in ("q", "z", "path_param"):
        np.testing.assert_allclose(governed.trajectory[key], bare.trajectory[key],
                                   rtol=0, atol=1e-12)  # fmt: skip
    scale = np.abs(bare.trajectory["controls"]).max()
    np.testing.assert_allclose(governed.trajectory["controls"], bare.trajectory["controls"],
                               rtol=0, atol=1e-11 * scale)  # fmt: skip


@pytest.mark.slow
def test_governed_host_loop_equals_the_compiled_loop():
    """The host loop (the MuJoCo plant's) runs the governed real-time law: on the reduced
    model behind the host interface it is the compiled loop's run."""
    setup = _digital(t_end=0.05)
    c, start = setup.controller, (setup.q0, setup.z0, setup.u0)
    raw = run_setup(setup).raw
    host = simulate_host(RK4HostPlant(setup.plant.model, max_step=TS), c, *start, setup.options)
    assert raw.status == host.status == "completed"
    assert host.ys.shape == raw.ys.shape == (len(raw.ts), 6 + 5 + 2)
    np.testing.assert_allclose(host.ys, raw.ys, rtol=0, atol=1e-10)
    np.testing.assert_allclose(host.controls, raw.controls, rtol=1e-9, atol=1e-9)


@pytest.mark.slow
def test_mujoco_plant_runs_governed_as_its_reduced_model_twin():
    """paper-k4-mujoco at twice the speed with 8 N m wheels: the governor slows the
    MuJoCo robot's path as it slows the reduced model's at the same sample time."""
    data = load_scenario("paper-k4-mujoco").model_dump(exclude_none=True)
    limits = [8.0, 8.0, 20.0, 200.0, 20.0]
    data["robot"]["effort_limits"] = limits
    data["reference"]["udot"] = 1.0
    data["controller"]["governor"] = {"margin": 0.9}
    data["simulation"]["t_end"] = 2.6
    run = run_setup(prepare(scenario_from_mapping(data)))
    traj, twin = run.trajectory, run.twin.trajectory
    assert run.summary["completed"] and run.summary["plant"]["kind"] == "mujoco"
    assert run.summary["plant"]["model_twin"]["max_end_effector_distance_m"] < 5e-3
    s, s_twin = traj["speed_factor"], twin["speed_factor"]
    assert np.all((s >= 0.0) & (s <= 1.0)) and s.min() < 0.5
    assert abs(s.min() - s_twin.min()) < 0.05
    assert np.all(np.abs(traj["controls"]) <= np.asarray(limits))


# -- what remains refused ----------------------------------------------------------------------


def test_governor_needs_the_exact_zdot_ref():
    data = load_scenario("paper-k4-limits").model_dump(exclude_none=True)
    data["controller"] |= {"sample_time": TS, "zdot_ref": "backward-difference"}
    with pytest.raises(InputError) as exc:
        prepare(scenario_from_mapping(data))
    assert exc.value.field == "controller.governor" and "exact" in str(exc.value)


@pytest.mark.slow
def test_governed_real_time_step_needs_a_sample_time_and_the_exact_mode():
    controller = _digital(t_end=0.05).controller
    with pytest.raises(InputError) as exc:
        RealTimeController(controller)
    assert exc.value.field == "sample_time"
    with pytest.raises(InputError) as exc:
        RealTimeController(controller, zdot_ref="backward-difference", sample_time=TS)
    assert exc.value.field == "zdot_ref" and "exact" in str(exc.value)
