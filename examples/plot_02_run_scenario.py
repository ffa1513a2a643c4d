"""
Run a scenario from Python: a knot crossed on and off the path
==============================================================

Load the paper's cubic case, shorten it to the first knot, and run it twice: with the
end effector on the path (``paper-k3``) and with a constant desired offset from it
(``paper-k3-offset``, :math:`d_d = (0, 0.05, 0.05)` m). The cubic path is only
:math:`C^2`, so the Frenet frame's torsion jumps at the knot; whether the torques jump
too depends on the offset.
"""

import matplotlib.pyplot as plt
import numpy as np

import pathfollow

pathfollow.configure()  # float64 JAX on the CPU, before any pathfollow computation

from pathfollow.runner import prepare, run_setup
from pathfollow.scenario import load_scenario


def first_knot_run(name: str, t_end: float = 9.0):
    """The built-in scenario ``name``, cut just after its first knot (at t = 8 s)."""
    scenario = load_scenario(name)
    # Scenarios are immutable; model_copy makes the variant.
    shorter = scenario.simulation.model_copy(update={"t_end": t_end})
    setup = prepare(scenario.model_copy(update={"simulation": shorter}))
    return setup, run_setup(setup)


runs = {name: first_knot_run(name) for name in ("paper-k3", "paper-k3-offset")}

# %%
# The headline numbers are in ``result.summary`` (the ``summary.json`` of a run folder).
for name, (setup, result) in runs.items():
    s = result.summary
    print(f"{name} (knot at t = {setup.knot_times[0]:.1f} s):")
    print(f"  max |d - d_d| after the approach {s['max_path_error_after_approach']:.2e} m")
    print(f"  largest control jump at the knot {s['knot_control_jump'][0]:.3g} N m or N")

# %%
# Around the knot: the torques, and the path error :math:`\|d - d_d\|`. On the path
# (:math:`d = 0`) the torsion jump does not reach the law, because torsion enters it only
# through :math:`\tau d_2` and :math:`\tau d_3`. With the offset the reference velocities
# jump, the torques with them, and the path error takes a kick that the loop removes.
fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True, layout="constrained")
for col, (name, (setup, result)) in enumerate(runs.items()):
    traj = result.trajectory
    t = traj["t"]
    near = (t > 7.9) & (t < 8.1)
    axes[0, col].plot(t[near], traj["controls"][near])
    axes[0, col].set_title(name)
    axes[0, col].set_ylabel("torque [N m] or force [N]")
    error = np.linalg.norm(traj["d"] - traj["d_des"], axis=1)
    axes[1, col].semilogy(t[near], np.maximum(error[near], 1e-12))
    axes[1, col].set_ylabel(r"$\|d - d_d\|$ [m]")
    axes[1, col].set_xlabel("t [s]")
    for ax in axes[:, col]:
        ax.axvline(setup.knot_times[0], color="grey", ls="--", lw=0.8)
# The inputs' names come from the robot's model (``labels``), whichever robot it is.
names = [f"${name}$" for name in setup.controller.model.labels.u_tex]
fig.legend(axes[0, 0].lines[: len(names)], names, loc="outside upper center", ncols=len(names))
plt.show()
