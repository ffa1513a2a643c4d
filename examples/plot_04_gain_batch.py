"""
A batch of gain variants: the knot kick against K_d
===================================================

:func:`~pathfollow.batch.simulate_batch` runs many variants of one set-up as a single
vmapped, compiled solve; a variant may change the gains, the desired offset or the initial
state. Here: the cubic paper path with a desired offset of 7 cm from it
(``paper-k3-offset``), crossed at its first knot with four values of :math:`k_d`.

On a :math:`C^2` path the Frenet frame's torsion jumps at the knot, so the desired point
:math:`r + S d_d` changes velocity abruptly there (by :math:`\\dot s\\,|\\Delta\\tau|\\,|d|`).
The robot's velocity cannot jump, so the path error takes a kick that a stiffer velocity
loop keeps smaller. The price is in the torques: their jump at the knot is :math:`K_d`
times the jump of :math:`z_{ref}`, so it grows with :math:`k_d`.
"""

import jax
import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np

import pathfollow

pathfollow.configure()  # float64 JAX on the CPU, before any pathfollow computation

from pathfollow.batch import simulate_batch
from pathfollow.robot import end_effector
from pathfollow.runner import prepare
from pathfollow.scenario import load_scenario

scenario = load_scenario("paper-k3-offset")
# From just before the first knot (t = 8 s) to just after it: keep the run short.
shorter = scenario.simulation.model_copy(update={"t_end": 8.3})
setup = prepare(scenario.model_copy(update={"simulation": shorter}))

gains = [250.0, 500.0, 1000.0, 2000.0]
results = simulate_batch(setup, [{"name": f"Kd = {kd:g}", "Kd": kd} for kd in gains])
for r in results:
    jump = r.summary["knot_control_jump"][0]
    kick = r.summary["max_path_error_after_approach"]
    print(f"{r.summary['name']:>11s}: torque jump at the knot {jump:5.3g}, error kick {kick:.2e} m")

# %%
# The batch returns the raw states ``(q, z, u)`` of every variant; the path error
# :math:`\|d - d_d\|` follows from them (eq. 16).
controller = setup.controller
n_q = controller.model.n_q


@jax.jit
@jax.vmap
def path_error(q, u, t):
    p = end_effector(controller.model, q)
    d = controller.path.frame(u).S.T @ (p - controller.path.position(u))
    return jnp.linalg.norm(d - controller.reference.d_des(t))


knot = float(setup.knot_times[0])
fig, ax = plt.subplots(figsize=(8, 4.5), layout="constrained")
for r in results:
    t, ys = r.raw.ts, r.raw.ys
    near = (t > knot - 0.02) & (t < knot + 0.25)
    error = np.asarray(path_error(ys[near, :n_q], ys[near, -1], t[near]))
    ax.semilogy((t[near] - knot) * 1e3, np.maximum(error, 1e-12), label=r.summary["name"])
ax.axvline(0, color="grey", ls="--", lw=0.8)
ax.set(xlabel="time after the knot [ms]", ylabel=r"$\|d - d_d\|$ [m]")
ax.set_title("paper-k3-offset at its first knot")
ax.legend()
plt.show()
