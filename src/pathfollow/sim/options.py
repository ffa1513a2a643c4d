"""How a closed loop is simulated: the continuous and the digital controller's options.

Two immutable objects, each whole: :class:`ContinuousOptions` (an adaptive IMEX solve, cut
into segments by the host) and :class:`DigitalOptions` (a sampled controller with
zero-order hold driving a plant integrated between samples). The solver knobs that shape a
compiled program are grouped in :class:`SolverSettings`, a hashable value that the
compiled segment solve takes as a static argument; times and rates are not part of it, so
a longer run reuses the compilation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def output_times(t_end: float, output_rate: float) -> np.ndarray:
    """Saved instants ``0, 1/rate, ...``, ending exactly at ``t_end``, shape (N,)."""
    n = int(np.floor(t_end * output_rate + 1e-9))
    ts = np.arange(n + 1) / output_rate
    if ts[-1] < t_end - 1e-12:
        ts = np.append(ts, t_end)
    return ts


@dataclass(frozen=True)
class SolverSettings:
    """The adaptive solver of the continuous loop.

    ``solver``, ``max_steps`` and ``scan_kind`` (and whether ``velocity_error_weight`` is 1)
    shape the compiled program; the tolerances are its inputs, so runs that differ only
    in them share one compilation.

    Attributes
    ----------
    rtol, atol : float
        Step-size controller tolerances.
    solver : str
        A key of :data:`pathfollow.sim.continuous.SOLVERS`; the default ``"kencarp5-linear"``
        is KenCarp5 with each implicit stage one direct linear solve
        (:mod:`pathfollow.sim.linear_stiff_imex`), ``"kencarp5"`` diffrax's own.
    max_steps : int
        Step budget of each segment.
    newton_rtol, newton_atol : float
        Tolerances of the implicit stages' chord iteration (diffrax's implicit methods;
        ``"kencarp5-linear"`` solves its stages exactly).
    scan_kind : str or None
        How diffrax's own solvers loop over Runge-Kutta stages; ``"lax"`` traces the vector
        field once (much faster compilation), None unrolls the stages. ``"kencarp5-linear"``
        always loops (unrolled it measured 2x slower a step).
    max_path_error : float
        A run whose ``|d - d_d|`` exceeds this (m) has diverged (an event stops it).
    velocity_error_weight : float
        Weight of the ``e_z`` components in the step-size controller's error norm when the
        plant is not the controller's model (there ``e_z`` settles at a steady value of
        order model error / ``K_d`` instead of decaying to zero; see
        benchmarks/README.md). 1 weighs every component alike.
    """

    rtol: float = 1e-8
    atol: float = 1e-10
    solver: str = "kencarp5-linear"
    max_steps: int = 200_000
    newton_rtol: float = 1e-2
    newton_atol: float = 1e-5
    scan_kind: str | None = "lax"
    max_path_error: float = 10.0
    velocity_error_weight: float = 1e-3


@dataclass(frozen=True)
class ContinuousOptions:
    """The continuous controller: the law at every instant, ``zdot_ref`` exact.

    Attributes
    ----------
    t_end : float
        Final time (s).
    output_rate : float
        Samples per second of the saved trajectory.
    knot_times : tuple of float
        Times at which the vector field is not smooth (the frame origin crosses an interior
        knot, the approach ends, an external force starts or stops); the run is cut there.
    solver : SolverSettings
    """

    t_end: float
    output_rate: float = 1000.0
    knot_times: tuple[float, ...] = field(default_factory=tuple)
    solver: SolverSettings = field(default_factory=SolverSettings)

    def output_times(self) -> np.ndarray:
        """Saved instants, shape (N,)."""
        return output_times(self.t_end, self.output_rate)


@dataclass(frozen=True)
class DigitalOptions:
    """The digital controller: sampled every ``sample_time`` with zero-order hold.

    Attributes
    ----------
    t_end : float
        Final time (s).
    sample_time : float
        Controller period ``Ts`` (s), > 0.
    output_rate : float
        Samples per second of the saved trajectory (rounded to a whole number of ``Ts``).
    zdot_ref : str
        ``"exact"`` or ``"backward-difference"``.
    plant_step : float
        Largest RK4 step of the plant between controller samples (s).
    delay_samples : int
        Computation delay: the torque computed at sample ``k`` is applied from sample
        ``k + delay_samples`` on (0: at once).
    max_path_error : float
        A run whose ``|d - d_d|`` exceeds this (m) has diverged.
    """

    t_end: float
    sample_time: float
    output_rate: float = 1000.0
    zdot_ref: str = "exact"
    plant_step: float = 1e-4
    delay_samples: int = 0
    max_path_error: float = 10.0

    def samples_per_output(self) -> int:
        """Controller samples per saved sample."""
        return max(1, round(1.0 / (self.output_rate * self.sample_time)))

    def substeps(self) -> int:
        """RK4 steps of the plant per controller sample."""
        return max(1, int(np.ceil(self.sample_time / self.plant_step - 1e-9)))

    def output_times(self) -> np.ndarray:
        """Saved instants, a whole number of controller samples apart, shape (N,)."""
        out_dt = self.samples_per_output() * self.sample_time
        n_out = int(np.floor(self.t_end / out_dt + 1e-9)) + 1
        return np.arange(n_out) * out_dt


SimulationOptions = ContinuousOptions | DigitalOptions
