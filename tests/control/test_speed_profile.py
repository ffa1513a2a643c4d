"""The planned speed profile (TOPP-RA) against a brute-force check of the limits.

The profile is planned from tabulated ``a(u), b(u), c(u)``; the check does not use them: it
integrates the kinematic motion in time with the controller's own law (``z = z_ref``,
``u̇ = P(u)``, RK4 at 1 ms) and evaluates eq. 27 with the exact ``zdot_ref`` of
:meth:`PathFollowingController.control` (which differentiates through the profile) at
every sample. The scenario starts on its desired offset and at full profile speed (no
approach, no soft start), so that motion is exactly the plan's.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pathfollow  # noqa: F401  (tests/conftest.py calls configure())
from pathfollow.errors import InputError
from pathfollow.robot import G_f
from pathfollow.runner import prepare
from pathfollow.scenario import load_scenario, scenario_from_mapping
from pathfollow.small_linalg import mv

LIMITS = [20.0, 20.0, 20.0, 200.0, 20.0]


def _profiled(margin: float = 0.8, points: int = 400, **robot):
    """paper-k4 at udot = 1 with limits, a governor and a profile; no approach, no ramp."""
    data = load_scenario("paper-k4-limits").model_dump(exclude_none=True)
    data["controller"].pop("nullspace")
    data["controller"]["speed_profile"] = {"margin": margin, "points": points}
    data["reference"]["udot_ramp"] = 0.0
    data["robot"] |= {"effort_limits": LIMITS} | robot
    first = prepare(scenario_from_mapping(data))
    # Desire the start's own offset: the reference then never moves the robot off the plan.
    data["reference"]["offset"] = np.asarray(first.controller.reference.d0).tolist()
    return prepare(scenario_from_mapping(data))


def _brute_force_ratios(setup, dt: float = 1e-3) -> tuple[np.ndarray, float]:
    """``max_i |tau_i| / limit_i`` along the motion at ``u̇ = P(u)``, and the arrival time."""
    # Without the governor control() takes the ungoverned exact route: z = z_ref, s = 1.
    ctrl = eqx.tree_at(lambda c: c.governor, setup.controller, None)
    limits = jnp.asarray(LIMITS)
    end = setup.path.domain[1]

    def rhs(state, t):
        q, u = state
        zr, _ = ctrl.z_ref(q, u, t)
        return mv(G_f(ctrl.model, q), zr), ctrl.nominal_rate(t, u)

    def step(state, t):
        def add(s, k, h):
            return jax.tree.map(lambda a, b: a + h * b, s, k)

        k1 = rhs(state, t)
        k2 = rhs(add(state, k1, dt / 2), t + dt / 2)
        k3 = rhs(add(state, k2, dt / 2), t + dt / 2)
        k4 = rhs(add(state, k3, dt), t + dt)
        new = jax.tree.map(lambda s, a, b, c, d: s + dt / 6 * (a + 2 * b + 2 * c + d),
                           state, k1, k2, k3, k4)  # fmt: skip
        q, u = state
        zr, _ = ctrl.z_ref(q, u, t)
        tau = ctrl.control(t, q, zr, u).u
        return new, (u, jnp.max(jnp.abs(tau) / limits))

    times = jnp.arange(int(30.0 / dt)) * dt
    _, (us, ratios) = jax.jit(lambda s: jax.lax.scan(step, s, times))(
        (jnp.asarray(setup.q0), jnp.asarray(setup.u0))
    )
    us, ratios = np.asarray(us), np.asarray(ratios)
    on_path = us < end
    arrival = float(np.interp(end, us, np.asarray(times)))
    return ratios[on_path], arrival


@pytest.mark.slow
def test_profile_keeps_the_planned_motion_within_the_margin_brute_force() -> None:
    setup = _profiled(margin=0.8)
    ratios, arrival = _brute_force_ratios(setup)
    res = setup.profile
    # Within the margin along the whole path, up to the PCHIP's and the grid's error.
    assert ratios.max() <= 0.8 * 1.03, ratios.max()
    # ... and time-optimal: it uses the limits (a profile far below them would pass too).
    assert ratios.max() >= 0.8 * 0.97, ratios.max()
    # The plan's duration is the brute-force motion's.
    assert arrival == pytest.approx(res.duration, rel=2e-3)
    # The profile slows the path where the nominal rate would ask more than the margin.
    motion = res.motion
    nominal = np.max(np.abs(motion.b + motion.c) / np.asarray(LIMITS), axis=1)
    assert nominal.max() > 1.0
    assert res.udot.min() < 0.95 and res.udot.max() <= 1.0 + 1e-9


def test_profile_needs_the_governor_and_a_valid_margin() -> None:
    data = load_scenario("paper-k4-limits").model_dump(exclude_none=True)
    data["controller"]["speed_profile"] = {"margin": 0.8}
    del data["controller"]["governor"]
    with pytest.raises(InputError) as err:
        scenario_from_mapping(data)
    assert err.value.field == "controller.speed_profile"
    assert "controller.governor" in str(err.value)
    for bad in (0.0, 1.5, float("nan"), "0.8"):
        data = load_scenario("paper-k4-limits").model_dump(exclude_none=True)
        data["controller"]["speed_profile"] = {"margin": bad}
        with pytest.raises(InputError) as err:
            scenario_from_mapping(data)
        assert err.value.field == "controller.speed_profile.margin", bad
    data = load_scenario("paper-k4-limits").model_dump(exclude_none=True)
    data["controller"]["speed_profile"] = {"points": 5}
    with pytest.raises(InputError) as err:
        scenario_from_mapping(data)
    assert err.value.field == "controller.speed_profile.points"


def test_profile_that_gravity_alone_defeats_is_an_input_error() -> None:
    # The prismatic joint 2 holds link 2's and 3's weight (tens of N): 1 N cannot.
    with pytest.raises(InputError) as err:
        _profiled(points=50, effort_limits=[20.0, 20.0, 20.0, 1.0, 20.0])
    assert err.value.field == "controller.speed_profile"
    assert "at rest" in str(err.value)


def test_profile_rate_and_its_derivative_follow_the_pchip_of_udot_squared() -> None:
    from scipy.interpolate import PchipInterpolator

    from pathfollow.control.speed_profile import SpeedProfile

    rng = np.random.default_rng(3)
    grid = np.linspace(0.0, 5.0, 41)
    x = rng.uniform(0.2, 1.0, grid.size)  # a bang-bang-like rough udot^2
    pp = PchipInterpolator(grid, x)
    prof = SpeedProfile(jnp.asarray(grid), jnp.asarray(pp.c), jnp.asarray(1e-12))
    us = rng.uniform(0.0, 5.0, 200)
    rate = jax.vmap(prof.rate)(jnp.asarray(us))
    np.testing.assert_allclose(rate, np.sqrt(pp(us)), rtol=1e-12)
    # udot' = x' / (2 udot): what the exact zdot_ref differentiates through.
    slope = jax.vmap(jax.grad(prof.rate))(jnp.asarray(us))
    np.testing.assert_allclose(slope, pp(us, 1) / (2.0 * np.sqrt(pp(us))), rtol=1e-9)
    # Held before the grid, brought to rest over `stop` past it; shape-preserving: never
    # outside the data's range.
    assert float(prof.rate(jnp.asarray(-1.0))) == pytest.approx(np.sqrt(x[0]))
    assert float(prof.squared(jnp.asarray(5.5))) == pytest.approx(0.5 * x[-1])
    assert float(prof.rate(jnp.asarray(9.0))) == pytest.approx(1e-6)
    fine = jax.vmap(prof.squared)(jnp.linspace(0.0, 5.0, 4001))
    assert float(fine.min()) >= x.min() - 1e-12 and float(fine.max()) <= x.max() + 1e-12


def test_profile_study_variants_drop_what_they_compare() -> None:
    from pathfollow.studies.speed_profile import DEFAULT_SCENARIO, variant_scenario

    full = variant_scenario(DEFAULT_SCENARIO, "profile")
    gov = variant_scenario(DEFAULT_SCENARIO, "governor")
    free = variant_scenario(DEFAULT_SCENARIO, "unlimited")
    assert full.controller.speed_profile is not None and full.controller.governor is not None
    assert gov.controller.speed_profile is None and gov.controller.governor is not None
    assert gov.robot.effort_limits == full.robot.effort_limits
    assert free.controller.governor is None and free.robot.effort_limits is None
    # Everything else is the same scenario.
    assert free.path == full.path and free.reference == full.reference
    with pytest.raises(InputError) as err:
        variant_scenario("paper-k4-limits", "governor")
    assert err.value.field == "scenario"


def test_profile_row_in_the_run_table() -> None:
    from tests.test_cli_summary_table import _render, _summary

    summary = _summary([0.1]) | {
        "speed_profile": {
            "margin": 0.8,
            "points": 2000,
            "planned_duration_s": 21.086,
            "min_planned_rate": 0.4911,
            "planned_max_demand_ratio": 0.79999,
            "computation_s": 3.5,
        }
    }
    # The cell wraps: read it without the table's borders and line breaks.
    text = " ".join(_render(summary).replace("│", " ").split())
    assert "speed profile planned arrival 21.1 s, slowest rate 0.491 1/s" in text
    assert "planned peak demand / limit 0.8; planned in 3.5 s" in text
    assert "speed profile" not in _render(_summary([0.1]))


@pytest.mark.slow
def test_profile_in_the_governed_digital_loop() -> None:
    """The digital controller carries the profile as its nominal rate: u advances at
    s sigma(t) P(u) from sample to sample, and every held torque stays within the
    governor's margin (paper-k4-limits, Ts = 0.2 ms, past t = 2.41 s where the nominal
    speed asks 1.9x the left wheel's limit)."""
    from pathfollow.runner import run_setup

    ts = 2e-4
    data = load_scenario("paper-k4-limits").model_dump(exclude_none=True)
    data["controller"] |= {"sample_time": ts, "speed_profile": {"margin": 0.8, "points": 400}}
    data["simulation"] |= {"t_end": 2.6, "output_rate": 1.0 / ts}
    run = run_setup(prepare(scenario_from_mapping(data)))
    assert run.summary["completed"]
    traj, ctrl = run.trajectory, run.setup.controller
    assert run.summary["actuators"]["max_demand_ratio"] <= 0.9 + 1e-9
    t, u, s = traj["t"], traj["path_param"], traj["speed_factor"]
    mid_t, mid_u = 0.5 * (t[1:] + t[:-1]), 0.5 * (u[1:] + u[:-1])
    rate = np.asarray(jax.vmap(ctrl.nominal_rate)(jnp.asarray(mid_t), jnp.asarray(mid_u)))
    after = mid_t > 0.1  # the soft start's first samples: rates near 0
    ds = 0.5 * (s[1:] + s[:-1])
    np.testing.assert_allclose((np.diff(u) / np.diff(t))[after], (ds * rate)[after], rtol=2e-3)
