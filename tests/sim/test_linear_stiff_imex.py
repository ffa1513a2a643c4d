"""The direct-solve KenCarp5 (pathfollow.sim.linear_stiff_imex) against diffrax's KenCarp5,
an exact solution, and the closed loop's stage equation."""

from __future__ import annotations

import dataclasses

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
import pytest
from tests.sim.conftest import short_scenario

from pathfollow.runner import prepare
from pathfollow.scenario import load_scenario, scenario_from_mapping
from pathfollow.sim.continuous import make_loop, simulate_continuous
from pathfollow.sim.fields import implicit_part, implicit_resolvent
from pathfollow.sim.linear_stiff_imex import LinearStiffKenCarp5, LinearStiffTerm

# Prothero-Robinson: y' = -L (y - phi(t)) + phi'(t), exact y = phi, stiff and linear in y.
_L = jnp.array([1e4, 1e2, 1.0])


def _phi(t):
    return jnp.array([jnp.sin(t), jnp.cos(2.0 * t), jnp.exp(-t)])


def _explicit(t, y, args):
    return jax.jvp(_phi, (t,), (jnp.ones_like(t),))[1]


def _stiff(t, y, args):
    return -_L * (y - _phi(t))


def _resolvent(t, r, c, args):
    return (r + c * _L * _phi(t)) / (1.0 + c * _L)


# A stiff transient onto a slow motion, as in the closed loop: q' = 1 + e (explicit),
# e' = -L e (implicit, homogeneous); exact e = exp(-L t), q = t + (1 - exp(-L t)) / L.
_LAMBDA = 1e6


def _drift(t, y, args):
    return jnp.array([1.0 + y[1], 0.0])


def _decay(t, y, args):
    return jnp.array([0.0, -_LAMBDA * y[1]])


def _decay_resolvent(t, r, c, args):
    return jnp.array([r[0], r[1] / (1.0 + c * _LAMBDA)])


def _transient(t):
    return jnp.array([t + (1.0 - jnp.exp(-_LAMBDA * t)) / _LAMBDA, jnp.exp(-_LAMBDA * t)])


def _solve(solver, terms, ts, y0, rtol=1e-9, atol=1e-11):
    return diffrax.diffeqsolve(
        terms,
        solver,
        t0=0.0,
        t1=float(ts[-1]),
        dt0=None,
        y0=y0,
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        max_steps=100_000,
    )


@pytest.mark.parametrize("h", [1e-4, 1e-2, 0.3])
def test_one_step_is_diffrax_kencarp5s_step(h):
    """Same tableau, error estimate and interpolant as diffrax's KenCarp5: with its stages
    solved by Newton's method to convergence, one step gives the same value, error estimate
    and dense output, at h L from 1 to 3000."""
    t0, y0 = jnp.asarray(0.2), _phi(jnp.asarray(0.2)) + jnp.array([1e-3, -2e-3, 5e-4])
    t1 = t0 + h
    direct = LinearStiffKenCarp5()
    terms_d = diffrax.MultiTerm(diffrax.ODETerm(_explicit), LinearStiffTerm(_stiff, _resolvent))
    chord = diffrax.KenCarp5(root_finder=optx.Newton(rtol=1e-10, atol=1e-12))
    terms_c = diffrax.MultiTerm(diffrax.ODETerm(_explicit), diffrax.ODETerm(_stiff))
    out = {}
    for name, solver, terms in (("direct", direct, terms_d), ("chord", chord, terms_c)):
        state = solver.init(terms, t0, t1, y0, None)
        y1, err, dense, _, result = solver.step(terms, t0, t1, y0, None, state, False)
        assert result == diffrax.RESULTS.successful
        interp = solver.interpolation_cls(t0=t0, t1=t1, **dense)
        out[name] = (y1, err, interp.evaluate(t0 + 0.37 * h))
    for a, b in zip(out["direct"], out["chord"], strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=1e-14)


def test_prothero_robinson_to_tolerance():
    """An adaptive run onto the exact solution of a stiff, forced problem."""
    ts = jnp.linspace(0.0, 3.0, 61)
    terms = diffrax.MultiTerm(diffrax.ODETerm(_explicit), LinearStiffTerm(_stiff, _resolvent))
    sol = _solve(LinearStiffKenCarp5(), terms, ts, _phi(jnp.asarray(0.0)))
    assert sol.result == diffrax.RESULTS.successful
    assert float(jnp.abs(sol.ys - jax.vmap(_phi)(ts)).max()) < 1e-6


def test_a_stiff_transient_costs_no_stability_limit():
    """Rate 10^6: the transient is resolved and then the step grows with the slow motion
    (an explicit method would need ~10^6 steps: |h lambda| < ~3.3 for Tsit5)."""
    ts = jnp.linspace(0.0, 3.0, 31)
    terms = diffrax.MultiTerm(diffrax.ODETerm(_drift), LinearStiffTerm(_decay, _decay_resolvent))
    sol = _solve(LinearStiffKenCarp5(), terms, ts, jnp.array([0.0, 1.0]))
    assert sol.result == diffrax.RESULTS.successful
    assert int(sol.stats["num_steps"]) < 300
    np.testing.assert_allclose(
        np.asarray(sol.ys), np.asarray(jax.vmap(_transient)(ts)), rtol=1e-8, atol=1e-10
    )


def test_a_failed_stage_solve_shrinks_the_step():
    """NaN from a stage solve (a singular matrix) rejects the step instead of poisoning it."""

    def fragile(t, r, c, args):
        return jnp.where(c > 1e-2, jnp.nan, 1.0) * _decay_resolvent(t, r, c, args)

    ts = jnp.linspace(0.0, 1.0, 11)
    terms = diffrax.MultiTerm(diffrax.ODETerm(_drift), LinearStiffTerm(_decay, fragile))
    sol = _solve(LinearStiffKenCarp5(), terms, ts, jnp.array([0.0, 1.0]))
    assert sol.result == diffrax.RESULTS.successful
    assert int(sol.stats["num_rejected_steps"]) > 0
    np.testing.assert_allclose(
        np.asarray(sol.ys), np.asarray(jax.vmap(_transient)(ts)), rtol=1e-8, atol=1e-10
    )


@pytest.mark.parametrize("name", ["paper-k3-offset", "paper-k4-mismatch", "paper-k4-limits"])
def test_resolvent_solves_the_stage_equation(name):
    """x = r + c f_I(x) for the closed loop's stiff part: own model (a Cholesky), another
    plant (an LU with M = B_p B_m^-1), saturating actuators with a governor's state."""
    setup = prepare(load_scenario(name))
    loop = make_loop(setup.plant, setup.controller, setup.q0)
    n_q, n_z = setup.controller.model.n_q, setup.controller.model.n_z
    rng = np.random.default_rng(3)
    n_tail = 2 if loop.governed else 1
    for c in (1e-6, 1e-3, 0.1):
        q = np.asarray(setup.q0) + rng.normal(scale=0.2, size=n_q)
        r = jnp.asarray(np.concatenate([q, rng.normal(scale=0.5, size=n_z), [1.0] * n_tail]))
        t, c = jnp.asarray(0.7), jnp.asarray(c)
        x = implicit_resolvent(loop, t, r, c)
        residual = x - c * implicit_part(loop, t, x) - r
        assert float(jnp.abs(residual).max()) < 1e-12 * (1.0 + float(jnp.abs(r).max()))
        assert np.array_equal(np.asarray(x[:n_q]), np.asarray(r[:n_q]))
        assert np.array_equal(np.asarray(x[n_q + n_z :]), np.asarray(r[n_q + n_z :]))


@pytest.mark.slow
def test_closed_loop_agrees_with_diffrax_kencarp5():
    """paper-k4's stiff start (0.3 s): the default solver and `kencarp5` agree to the chord
    iteration's tolerance, with the same steps."""
    setup = prepare(scenario_from_mapping(short_scenario(t_end=0.3)))
    runs = {}
    for solver in ("kencarp5-linear", "kencarp5"):
        opts = dataclasses.replace(
            setup.options, solver=dataclasses.replace(setup.options.solver, solver=solver)
        )
        runs[solver] = simulate_continuous(
            setup.plant, setup.controller, setup.q0, setup.z0, setup.u0, opts
        )
    direct, chord = runs["kencarp5-linear"], runs["kencarp5"]
    assert direct.status == chord.status == "completed"
    assert abs(direct.stats["num_steps"] - chord.stats["num_steps"]) <= 2
    n_q = setup.controller.model.n_q
    np.testing.assert_allclose(direct.ys[:, :n_q], chord.ys[:, :n_q], rtol=0, atol=1e-10)
    z_scale = np.abs(chord.ys[:, n_q:-1]).max()
    np.testing.assert_allclose(direct.ys[:, n_q:-1], chord.ys[:, n_q:-1], atol=1e-8 * z_scale)
