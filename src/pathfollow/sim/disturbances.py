"""What a robustness study perturbs besides the plant's parameters.

* :class:`ForceSchedule`: external generalized forces on the plant, each constant over a
  time window (a long window is a constant load, a short one an impulse);
* :class:`SensorNoise`: seeded Gaussian noise on the ``q`` and ``z`` that a digital
  controller measures (per-coordinate standard deviations);
* the digital controller's computation delay is an option
  (:attr:`pathfollow.sim.options.DigitalOptions.delay_samples`).

Same seed, same noise, bit for bit: the noise of controller sample ``k`` is drawn from
``fold_in(key, k)``, so it does not depend on how the run is cut into chunks.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np


class ForceSchedule(eqx.Module):
    """Generalized forces ``f_k`` (in the coordinates ``q``) acting on ``[start_k, stop_k)``.

    The reduced force on the plant is ``G_f(q)^T sum_k f_k`` over the active windows
    (eq. 14: the constraint forces drop out as for the inputs).

    Attributes
    ----------
    values : numpy.ndarray, shape (K, n_q)
        Force/torque per coordinate (N for x, y and prismatic joints, N m for angles).
    start, stop : numpy.ndarray, shape (K,)
        Window of each force (s).
    """

    values: np.ndarray
    start: np.ndarray
    stop: np.ndarray

    @staticmethod
    def none(n_q: int) -> ForceSchedule:
        """No external force."""
        return ForceSchedule(np.zeros((0, n_q)), np.zeros(0), np.zeros(0))

    @property
    def count(self) -> int:
        """Number of force windows ``K``."""
        return int(np.shape(self.values)[0])

    def edges(self) -> tuple[float, ...]:
        """Every time a force starts or stops (the continuous run is cut there)."""
        return tuple(sorted({*map(float, self.start), *map(float, self.stop)}))

    def active(self, t: float) -> np.ndarray:
        """Sum of the forces active at ``t`` (host side), shape (n_q,)."""
        on = (self.start <= t) & (t < self.stop)
        return np.asarray(self.values)[on].sum(axis=0)

    def active_jax(self, t: jax.Array) -> jax.Array:
        """Sum of the forces active at ``t`` (traced), shape (n_q,)."""
        on = (self.start <= t) & (t < self.stop)
        return jnp.sum(jnp.where(on[:, None], self.values, 0.0), axis=0)


class SensorNoise(eqx.Module):
    """Seeded Gaussian measurement noise of a digital controller.

    Attributes
    ----------
    sigma_q : numpy.ndarray, shape (n_q,)
        Standard deviation per coordinate of ``q`` (m or rad).
    sigma_z : numpy.ndarray, shape (n_z,)
        Standard deviation per auxiliary velocity (rad/s, m/s).
    key : jax.Array
        PRNG key data (``jax.random.key_data`` of ``PRNGKey(seed)``), shape (2,).
    """

    sigma_q: np.ndarray
    sigma_z: np.ndarray
    key: np.ndarray

    @staticmethod
    def make(sigma_q: Sequence[float], sigma_z: Sequence[float], seed: int) -> SensorNoise:
        """Noise with the given deviations drawn from ``seed``."""
        key = np.asarray(jax.random.key_data(jax.random.PRNGKey(int(seed))))
        return SensorNoise(np.asarray(sigma_q, dtype=float), np.asarray(sigma_z, dtype=float), key)

    @property
    def active(self) -> bool:
        """True when any deviation is > 0 (host side)."""
        return bool(np.any(np.asarray(self.sigma_q) > 0) or np.any(np.asarray(self.sigma_z) > 0))

    def sample(self, k: jax.Array) -> tuple[jax.Array, jax.Array]:
        """The noise of controller sample ``k``: ``(n_q,)`` and ``(n_z,)`` arrays."""
        key = jax.random.fold_in(jax.random.wrap_key_data(self.key), k)
        kq, kz = jax.random.split(key)
        n_q, n_z = self.sigma_q.shape[0], self.sigma_z.shape[0]
        dq = self.sigma_q * jax.random.normal(kq, (n_q,), dtype=self.sigma_q.dtype)
        dz = self.sigma_z * jax.random.normal(kz, (n_z,), dtype=self.sigma_z.dtype)
        return dq, dz


class Disturbances(NamedTuple):
    """Everything that perturbs a run besides the plant's own parameters.

    Attributes
    ----------
    forces : ForceSchedule
        External generalized forces on the plant.
    noise : SensorNoise or None
        Measurement noise of a digital controller (None: exact measurements).
    """

    forces: ForceSchedule
    noise: SensorNoise | None = None
