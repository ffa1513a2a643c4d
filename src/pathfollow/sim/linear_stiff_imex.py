"""An IMEX Runge-Kutta stepper for a loop whose stiff part is linear: one direct solve a stage.

The closed loop in error coordinates is ``x' = f_E(t, x) + f_I(t, x)`` with a stiff part
``f_I = (0, -A(q)^-1 K(q) e_z, 0)`` that is linear in ``e_z`` and leaves ``q`` and ``u``
alone (:mod:`pathfollow.sim.fields`). An ESDIRK stage ``X = R + h gamma f_I(t, X)`` then has
``q`` known before it is solved (``X_q = R_q``), and its ``e_z`` is the solution of one
``n_z x n_z`` linear system, ``(A + h gamma K) e_z = A R_e`` (a Cholesky when ``K`` is
symmetric, as under the controller's own model): no chord or Newton iteration, no Jacobian
of the whole field. The stepper is Kennedy & Carpenter's ARK5(4)8L[2]SA (Appl. Numer. Math.
44, 2003), the tableau, embedded error estimate and dense output of diffrax's ``KenCarp5``,
so that it agrees with it to the chord iteration's tolerance; written as a diffrax solver,
it keeps diffrax's step-size controller, ``SaveAt`` and events.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import diffrax
import jax
import jax.numpy as jnp
import numpy as np

# The tableau and the interpolant of KenCarp5, not copied: this stepper is that method with
# the implicit stages solved exactly (tests/test_linear_stiff_imex.py pins the agreement).
from diffrax._solver.kencarp5 import _KenCarp5Interpolation


def _padded(rows: tuple[np.ndarray, ...], n: int) -> np.ndarray:
    """Strictly lower stage rows as an (n - 1, n) matrix, zeros past each row's end."""
    out = np.zeros((len(rows), n))
    for i, row in enumerate(rows):
        out[i, : row.size] = row
    return out


_EXPLICIT, _IMPLICIT = diffrax.KenCarp5.tableau.tableaus
_STAGES = _EXPLICIT.b_sol.size
_A_E = _padded(_EXPLICIT.a_lower, _STAGES)
_A_I = _padded(_IMPLICIT.a_lower, _STAGES)
_C = np.asarray(_EXPLICIT.c, dtype=np.float64)
_GAMMA = float(_IMPLICIT.a_diagonal[1])
_B = np.asarray(_EXPLICIT.b_sol, dtype=np.float64)
_B_ERROR = np.asarray(_EXPLICIT.b_error, dtype=np.float64)
assert np.array_equal(_IMPLICIT.b_sol, _EXPLICIT.b_sol)
assert np.allclose(_IMPLICIT.a_diagonal[1:], _GAMMA) and _IMPLICIT.a_diagonal[0] == 0.0


class LinearStiffTerm(diffrax.AbstractTerm):
    """An ODE term ``x' = f_I(t, x)`` that also knows how to solve its implicit stage.

    Attributes
    ----------
    field : callable
        ``field(t, x, args) -> f_I``, shape of ``x``.
    resolvent : callable
        ``resolvent(t, r, c, args) -> x`` with ``x = r + c f_I(t, x)``, for ``c > 0``.
    """

    field: Callable
    resolvent: Callable

    def vf(self, t, y, args):
        return self.field(t, y, args)

    def contr(self, t0, t1, **kwargs):
        return t1 - t0

    def prod(self, vf, control):
        return jax.tree.map(lambda v: control * v, vf)


def _unwrap(term) -> tuple[LinearStiffTerm, object]:
    """The user's term and the time direction from diffrax's ``WrapTerm`` around it."""
    if isinstance(term, LinearStiffTerm):
        return term, 1
    return term.term, term.direction


def _combine(row: jax.Array, stages: jax.Array) -> jax.Array:
    # Broadcast-multiply-sum rather than a dot: it fuses with its neighbours on XLA:CPU.
    return (row[:, None] * stages).sum(axis=0)


class LinearStiffKenCarp5(diffrax.AbstractAdaptiveSolver):
    """KenCarp5 with each implicit stage one direct solve (module docstring).

    Called with ``terms=MultiTerm(ODETerm(f_E), LinearStiffTerm(f_I, resolvent))``. 8 stages,
    order 5 with an embedded order-4 estimate, third-order dense output.

    Attributes
    ----------
    unroll : int
        Stages traced per iteration of the loop over stages 2..8: 1 traces the vector field
        once (a small program), 7 inlines every stage.
    """

    term_structure: ClassVar = diffrax.MultiTerm[tuple[diffrax.ODETerm, LinearStiffTerm]]
    interpolation_cls: ClassVar = _KenCarp5Interpolation
    unroll: int = 1

    def order(self, terms):
        return 5

    def error_order(self, terms):
        # As diffrax's KenCarp5: the step-size controller's exponent is 1 / 5.
        return 5

    def init(self, terms, t0, t1, y0, args):
        return None

    def func(self, terms, t0, y0, args):
        explicit, stiff = terms.terms
        return explicit.vf(t0, y0, args) + stiff.vf(t0, y0, args)

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        explicit, wrapped = terms.terms
        # diffeqsolve wraps each term to integrate in the direction of t1 - t0.
        stiff, direction = _unwrap(wrapped)
        h = t1 - t0
        dtype = y0.dtype
        a_e, a_i = jnp.asarray(_A_E, dtype), jnp.asarray(_A_I, dtype)
        c = jnp.asarray(_C, dtype)
        control_e = explicit.contr(t0, t1)
        control_i = stiff.contr(direction * t0, direction * t1)
        # Stage increments h f(X_j), shape (8, n): explicit and implicit parts apart, as
        # the tableau and the interpolant take them.
        k_e = jnp.zeros((_STAGES, *y0.shape), dtype)
        k_e = k_e.at[0].set(explicit.vf_prod(t0, y0, args, control_e))
        k_i = jnp.zeros((_STAGES, *y0.shape), dtype)
        k_i = k_i.at[0].set(stiff.vf_prod(direction * t0, y0, args, control_i))

        def stage(carry, s):
            k_e, k_i = carry
            r = y0 + _combine(a_e[s - 1], k_e) + _combine(a_i[s - 1], k_i)
            t = t0 + c[s - 1] * h
            x = stiff.resolvent(direction * t, r, _GAMMA * control_i, args)
            # X = R + gamma h f_I(X), so h f_I(X) = (X - R) / gamma without another solve.
            k_i = k_i.at[s].set((x - r) / _GAMMA)
            k_e = k_e.at[s].set(explicit.vf_prod(t, x, args, control_e))
            return (k_e, k_i), None

        (k_e, k_i), _ = jax.lax.scan(stage, (k_e, k_i), jnp.arange(1, _STAGES), unroll=self.unroll)
        k = k_e + k_i
        y1 = y0 + _combine(jnp.asarray(_B, dtype), k)
        y_error = _combine(jnp.asarray(_B_ERROR, dtype), k)
        # A singular stage matrix (NaN from the solve) rejects the step, as a failed root
        # find does in diffrax's implicit solvers: an infinite error shrinks the step.
        finite = jnp.all(jnp.isfinite(y1)) & jnp.all(jnp.isfinite(y_error))
        y_error = jnp.where(finite, y_error, jnp.inf)
        dense_info = dict(y0=y0, y1=y1, k=(k_e, k_i))
        return y1, y_error, dense_info, None, diffrax.RESULTS.successful
