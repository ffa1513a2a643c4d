"""Shared fixtures for the robot tests: the two model variants, random states, and the
model functions jitted and vmapped once per session (compilation dominates test time)."""

from __future__ import annotations

from types import SimpleNamespace

import jax
import numpy as np
import pytest

import pathfollow  # noqa: F401  (tests/conftest.py calls configure())
from pathfollow.robot import (
    G_f,
    end_effector,
    forward_dynamics,
    full_dynamics,
    jacobian_star,
    reduced_dynamics,
    reduced_mass_matrix,
    unicycle_rpr,
)

N_STATES = 100


def random_states(seed: int, n: int = N_STATES) -> tuple[np.ndarray, np.ndarray]:
    """``n`` configurations spread over the whole workspace and auxiliary velocities."""
    rng = np.random.default_rng(seed)
    q = np.column_stack(
        [
            rng.uniform(-5, 5, n),
            rng.uniform(-5, 5, n),
            rng.uniform(-np.pi, np.pi, n),
            rng.uniform(-np.pi, np.pi, n),
            rng.uniform(-1, 2, n),
            rng.uniform(-np.pi, np.pi, n),
        ]
    )
    z = rng.normal(0.0, 2.0, (n, 5))
    return q, z


@pytest.fixture(scope="session")
def states() -> tuple[np.ndarray, np.ndarray]:
    return random_states(20240913)


@pytest.fixture(scope="session")
def models() -> dict[str, object]:
    """``closed``: the default (closed-form energies); ``bodies``: energies from body poses."""
    return {"closed": unicycle_rpr(), "bodies": unicycle_rpr(closed_form=False)}


@pytest.fixture(scope="session", params=["closed", "bodies"])
def model(request: pytest.FixtureRequest, models: dict[str, object]) -> object:
    return models[request.param]


@pytest.fixture(scope="session")
def fns() -> SimpleNamespace:
    """Batched, jitted model functions; the model is a (static-only) pytree argument."""
    batched = dict(in_axes=(None, 0))
    return SimpleNamespace(
        reduced=jax.jit(jax.vmap(reduced_dynamics, in_axes=(None, 0, 0))),
        forward=jax.jit(jax.vmap(forward_dynamics, in_axes=(None, 0, 0, 0))),
        full=jax.jit(jax.vmap(full_dynamics, in_axes=(None, 0, 0))),
        G_f=jax.jit(jax.vmap(G_f, **batched)),
        p=jax.jit(jax.vmap(end_effector, **batched)),
        J=jax.jit(jax.vmap(jacobian_star, **batched)),
        Qstar=jax.jit(jax.vmap(reduced_mass_matrix, **batched)),
    )
