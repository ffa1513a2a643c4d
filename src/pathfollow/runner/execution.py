"""Running a :class:`~pathfollow.runner.assembly.Setup`: the closed loop, its outputs and,
with a host-loop plant, its reduced-model twin.

:func:`run_setup` runs the compiled (or host-stepped) loop, evaluates every output along
the reduced model (:attr:`~pathfollow.sim.plants.Plant.reduced`) and summarizes it
(:mod:`pathfollow.runner.summaries`) into a :class:`RunResult`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any

import jax
import numpy as np

from pathfollow.runner.assembly import Setup
from pathfollow.runner.summaries import run_summary
from pathfollow.sim.closed_loop import simulate as simulate_loop
from pathfollow.sim.continuous import make_loop
from pathfollow.sim.outputs import evaluate_outputs
from pathfollow.sim.solution import RawSolution

TRAJECTORY_KEYS = (
    "t", "q", "z", "controls", "z_ref", "zdot_ref", "d", "d_des", "path_param", "p", "r", "S",
    "curvature", "torsion", "lyapunov_vdot", "lyapunov_target", "lyapunov_floor",
    "speed_factor",
)  # fmt: skip
#: Saved only for a run with actuator limits.
LIMITED_KEYS = ("controls_demanded",)


@dataclass(frozen=True, eq=False)
class RunResult:
    """A finished (or failed) run.

    Attributes
    ----------
    setup : Setup
    trajectory : dict of numpy.ndarray
        the ``trajectory.npz`` arrays of docs/results.md (the finite part of the run).
    summary : dict
        ``summary.json`` (docs/results.md).
    raw : RawSolution
    twin : RunResult or None
        With a MuJoCo plant: the same scenario on the reduced model at the same sample
        time, what the MuJoCo run is compared with.
    """

    setup: Setup
    trajectory: dict[str, np.ndarray]
    summary: dict[str, Any]
    raw: RawSolution
    twin: RunResult | None = None

    @property
    def completed(self) -> bool:
        """True when the run reached the end of the path."""
        return bool(self.summary["completed"])


def run_setup(setup: Setup) -> RunResult:
    """Run the closed loop of ``setup`` and evaluate every output and metric.

    A failed run (divergence, solver failure) still returns its partial trajectory with
    ``summary["completed"] = False`` and a ``failure`` message; nothing is raised here.
    With a host-loop plant (MuJoCo) the same scenario also runs on its reduced model
    (``twin``), and ``summary["plant"]["model_twin"]`` says how far the two runs' end
    effectors part.
    """
    result = _run_once(setup)
    if not setup.hosted:
        return result
    twin = _run_once(dataclasses.replace(setup, plant=setup.plant.reduced))
    summary = dict(result.summary)
    summary["plant"] = {**summary["plant"], "model_twin": twin_summary(result, twin)}
    return dataclasses.replace(result, summary=summary, twin=twin)


def twin_summary(run: RunResult, twin: RunResult) -> dict[str, Any]:
    """A MuJoCo run against the same scenario on the reduced model: the distance between
    their end effectors (m) over the samples both reached, and the twin's own numbers."""
    a, b = run.trajectory, twin.trajectory
    n = min(len(a["t"]), len(b["t"]))
    dist = np.linalg.norm(a["p"][:n] - b["p"][:n], axis=1)
    after = a["t"][:n] >= run.setup.controller.reference.approach_time() + 1.0
    return {
        "completed": twin.completed,
        "max_path_error_after_approach": twin.summary["max_path_error_after_approach"],
        "max_end_effector_distance_m": float(dist.max()) if n else None,
        "max_end_effector_distance_after_approach_m": float(dist[after].max())
        if after.any()
        else None,
        "wall_time_s": twin.summary["wall_time_s"],
    }


def run_outputs(setup: Setup, raw: RawSolution) -> dict[str, np.ndarray]:
    """Every output of :func:`pathfollow.sim.outputs.evaluate_outputs` along a run of
    ``setup``, taken on the plant's reduced model (:attr:`Plant.reduced`)."""
    forces = setup.disturbances.forces
    loop = make_loop(setup.plant.reduced, setup.controller, setup.q0, forces)
    return evaluate_outputs(loop, raw, forces)


def _run_once(setup: Setup) -> RunResult:
    opts = setup.options
    t0 = time.perf_counter()
    raw = simulate_loop(setup.plant, setup.controller, setup.start, opts, setup.disturbances)
    wall = time.perf_counter() - t0
    full = run_outputs(setup, raw)
    traj = {k: full[k] for k in (*TRAJECTORY_KEYS, *LIMITED_KEYS) if k in full}
    return RunResult(setup, traj, run_summary(setup, raw, full, traj, wall), raw)


def device_info() -> str:
    """A short description of the JAX backend (for summaries and benchmarks)."""
    return f"jax {jax.__version__} on {jax.default_backend()}"
