"""A synthetic closed-loop trajectory for the figure and animation tests.

(A module with a unique name rather than ``conftest``, so that tests can import its
helpers without colliding with other directories' conftest modules.)

The figures only need arrays that look like a run, not a solved one, so this builds them
from closed forms: a helix-like path (radius and height varying slowly, so curvature and
torsion are not constant), its Frenet frame by finite differences, a desired offset
``d_d`` that blends to zero like the paper's quintic approach, the end effector put at
``r + S d``, and joint coordinates that place it there through the reference robot's
forward kinematics (reference-robot.md). Errors decay exponentially down to ~1e-11 and
the controls jump a little at the knots, so every figure has something to show.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pathfollow.robot.reference_robot import UnicycleRPRParams, unicycle_rpr

# reference-robot.md
R_WHEEL, HALF_TRACK, MOUNT_L, MOUNT_H, LINK3 = 0.1, 0.3, 0.2, 0.3, 0.8
U_END, UDOT, APPROACH = 20.0, 0.5, 5.0
KNOT_PARAMS = [4.0, 8.0, 12.0, 16.0]


@dataclass(frozen=True)
class SyntheticRun:
    """A trajectory mapping and the metadata the writers take as keyword arguments."""

    traj: dict[str, np.ndarray]
    meta: dict[str, Any]


def helix(u: np.ndarray) -> np.ndarray:
    """Desired path r(u), shape (..., 3): 1.5 turns, radius 1.5 +- 0.3, height 1.0-1.4 m."""
    phi = 3.0 * np.pi * u / U_END
    rho = 1.5 + 0.3 * np.sin(2.0 * np.pi * u / U_END)
    z = 1.0 + 0.4 * np.sin(np.pi * u / U_END)
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=-1)


def end_effector(q: np.ndarray) -> np.ndarray:
    """Forward kinematics of reference-robot.md, q (..., 6) -> p (..., 3)."""
    x, y, th, q1, _q2, q3 = np.moveaxis(q, -1, 0)
    psi = th + q1
    return np.stack(
        [
            x + MOUNT_L * np.cos(th) + LINK3 * np.sin(q3) * np.cos(psi),
            y + MOUNT_L * np.sin(th) + LINK3 * np.sin(q3) * np.sin(psi),
            MOUNT_H + q[..., 4] + LINK3 * np.cos(q3),
        ],
        axis=-1,
    )


def _frenet(u: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frenet frame (N,3,3) with columns T, N, B, curvature and torsion, by differences."""
    d1 = np.gradient(r, u, axis=0, edge_order=2)
    d2 = np.gradient(d1, u, axis=0, edge_order=2)
    d3 = np.gradient(d2, u, axis=0, edge_order=2)
    cross = np.cross(d1, d2)
    speed = np.linalg.norm(d1, axis=1)
    cn = np.linalg.norm(cross, axis=1)
    T = d1 / speed[:, None]
    B = cross / cn[:, None]
    N = np.cross(B, T)
    kappa = cn / speed**3
    tau = np.einsum("ij,ij->i", cross, d3) / cn**2
    return np.stack([T, N, B], axis=-1), kappa, tau


def make_run(n: int = 4001, *, seed: int = 0) -> SyntheticRun:
    """Build a synthetic 40 s run with ``n`` samples.

    Parameters
    ----------
    n : int
        Number of samples over t in [0, 40] s.
    seed : int
        Seed of the tiny noise floor added to the errors.

    Returns
    -------
    SyntheticRun
        ``traj`` holds every array of design.md's ``trajectory.npz``.
    """
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, U_END / UDOT, n)
    u = UDOT * t
    r = helix(u)
    S, kappa, tau = _frenet(u, r)
    knot_times = [k / UDOT for k in KNOT_PARAMS]
    # A C2 spline's torsion steps at its knots; imitate that on the smooth helix.
    for i, tk in enumerate(knot_times):
        tau = tau + (0.04 if i % 2 == 0 else -0.03) * (t >= tk)

    x = np.clip(t / APPROACH, 0.0, 1.0)
    sigma = 10 * x**3 - 15 * x**4 + 6 * x**5
    d0 = np.array([0.4, -0.9, 0.5])
    d_des = d0[None, :] * (1.0 - sigma)[:, None]
    e_d = np.array([2e-3, -1e-3, 5e-4])[None, :] * np.exp(-2.5 * t)[
        :, None
    ] + 1e-11 * rng.standard_normal((n, 3))
    d = d_des - e_d
    p_target = r + np.einsum("nij,nj->ni", S, d)

    # The platform trails the end effector; the arm's pose is prescribed and the platform
    # position solved from the forward kinematics so that p is exactly on p_target.
    theta = np.unwrap(np.arctan2(S[:, 1, 0], S[:, 0, 0]))
    q1 = 1.2 + 0.2 * np.sin(0.3 * t)
    q3 = 1.1 + 0.1 * np.cos(0.2 * t)
    psi = theta + q1
    reach = LINK3 * np.sin(q3)
    xp = p_target[:, 0] - MOUNT_L * np.cos(theta) - reach * np.cos(psi)
    yp = p_target[:, 1] - MOUNT_L * np.sin(theta) - reach * np.sin(psi)
    q2 = p_target[:, 2] - MOUNT_H - LINK3 * np.cos(q3)
    q = np.stack([xp, yp, theta, q1, q2, q3], axis=1)
    p = end_effector(q)

    qdot = np.gradient(q, t, axis=0)
    v = qdot[:, 0] * np.cos(theta) + qdot[:, 1] * np.sin(theta)
    w_r = (v + HALF_TRACK * qdot[:, 2]) / R_WHEEL
    w_l = (v - HALF_TRACK * qdot[:, 2]) / R_WHEEL
    z = np.stack([w_r, w_l, qdot[:, 3], qdot[:, 4], qdot[:, 5]], axis=1)
    e_z = np.array([1.5, -1.0, 0.6, 0.3, -0.4])[None, :] * np.exp(-3.0 * t)[:, None]
    e_z = e_z + 1e-11 * rng.standard_normal((n, 5))
    z_ref = z - e_z

    jump = sum((0.5 if i % 2 == 0 else -0.4) * (t >= tk) for i, tk in enumerate(knot_times))
    burst = np.exp(-t / 0.05)
    controls = np.stack(
        [
            2.0 * np.sin(0.4 * t) + jump + 40.0 * burst,
            -1.5 * np.sin(0.4 * t) - jump - 30.0 * burst,
            0.5 * np.cos(0.3 * t) + 0.3 * jump,
            45.0 + 5.0 * np.sin(0.2 * t) + 2.0 * jump + 80.0 * burst,
            -0.8 + 0.3 * np.sin(0.5 * t) - 0.2 * jump,
        ],
        axis=1,
    )

    traj = {
        "t": t,
        "q": q,
        "z": z,
        "controls": controls,
        "z_ref": z_ref,
        "d": d,
        "d_des": d_des,
        "path_param": u,
        "p": p,
        "r": r,
        "S": S,
        "curvature": kappa,
        "torsion": tau,
    }
    meta = {
        "knot_times": knot_times,
        "knot_params": list(KNOT_PARAMS),
        "approach_duration": APPROACH,
        "scenario_name": "synthetic-helix",
        "frame": "frenet",
        "path_xyz": helix(np.linspace(0.0, U_END, 1500)),
        "model": unicycle_rpr(
            UnicycleRPRParams(
                wheel_radius=R_WHEEL,
                half_track=HALF_TRACK,
                mount_offset=MOUNT_L,
                mount_height=MOUNT_H,
                link3_length=LINK3,
            )
        ),
    }
    return SyntheticRun(traj, meta)


def truncate(run: SyntheticRun, t_stop: float) -> SyntheticRun:
    """The same run cut at ``t_stop``, like a partial trajectory of a failed simulation."""
    keep = run.traj["t"] <= t_stop
    return SyntheticRun({k: v[keep] for k, v in run.traj.items()}, dict(run.meta))
