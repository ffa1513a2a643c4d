"""
The real-time controller in a fixed-rate loop
=============================================

:class:`~pathfollow.control.realtime.RealTimeController` is the controller compiled once
into a single function, numpy state in, torques out, as a control computer would call it
at every tick. Here it runs at 1 kHz against a simulated robot: between two ticks the
torque is held and the robot's reduced model (:func:`pathfollow.robot.forward_dynamics`)
is integrated with RK4, exactly what a digital controller with zero-order hold does.

A sampled loop is stable only for :math:`T_s < 2 \\lambda_{min}(Q^*) / k_d`. With the
paper's :math:`k_d = 500` that is about 0.3 ms, too short for a 1 kHz loop, so this loop
uses :math:`k_d = 100`.
"""

import time

import jax
import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np

import pathfollow

pathfollow.configure()  # float64 JAX on the CPU, before any pathfollow computation

from pathfollow.control.realtime import RealTimeController
from pathfollow.robot import end_effector, forward_dynamics
from pathfollow.runner import prepare
from pathfollow.scenario import load_scenario

rate = 1000.0  # Hz
ts = 1.0 / rate
scenario = load_scenario("paper-k4")
scenario = scenario.model_copy(
    update={"controller": scenario.controller.model_copy(update={"Kd": 100.0})}
)
setup = prepare(scenario)
print(f"sample time {ts * 1e3:g} ms, stability bound {setup.ts_bound * 1e3:.2f} ms at q0")

controller = setup.controller
model = controller.model
n_q = model.n_q
# Backward difference: zdot_ref from the last two samples, as a real controller has it.
rt = RealTimeController(controller, zdot_ref="backward-difference", sample_time=ts)


@jax.jit
def hold(y, tau):
    """The robot over one sample with the torque held: 4 RK4 steps of y = (q, z)."""

    def f(y):
        qdot, zdot = forward_dynamics(model, y[:n_q], y[n_q:], tau)
        return jnp.concatenate([qdot, zdot])

    def rk4(_, y):
        h = ts / 4
        k1 = f(y)
        k2 = f(y + 0.5 * h * k1)
        k3 = f(y + 0.5 * h * k2)
        k4 = f(y + h * k3)
        return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    return jax.lax.fori_loop(0, 4, rk4, y)


# %%
# The loop: measure, compute the torque, hold it for one sample. The path parameter
# advances at the scenario's constant rate.
steps = int(1.5 * rate)
y = np.concatenate([setup.q0, setup.z0])
u, udot = setup.u0, scenario.reference.udot
log = {"t": [], "y": [], "u": [], "tau": [], "z_ref": []}
call_times = []
for k in range(steps):
    t = k * ts
    start = time.perf_counter()
    tau = rt.step(y[:n_q], y[n_q:], u, t)
    call_times.append(time.perf_counter() - start)
    for key, value in zip(log, (t, y, u, tau, rt.z_ref), strict=True):
        log[key].append(value)
    y = np.asarray(hold(y, tau))
    u += udot * ts
t, ys, us, taus, z_refs = (np.asarray(v) for v in log.values())
print(f"controller call: median {np.median(call_times) * 1e6:.0f} us over {steps} calls")


# %%
# The path error :math:`\|d - d_d\|` with :math:`d = S^T (p - r)` (eq. 16), evaluated
# afterwards from the logged states.
@jax.jit
@jax.vmap
def path_error(q, u, t):
    p = end_effector(model, q)
    d = controller.path.frame(u).S.T @ (p - controller.path.position(u))
    return jnp.linalg.norm(d - controller.reference.d_des(t))


error = np.asarray(path_error(ys[:, :n_q], us, t))
print(f"path error after 1 s: max {error[t >= 1].max():.2e} m")

fig, axes = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True, layout="constrained")
z = ys[:, n_q:]
labels = model.labels  # names of z and u, from the model
for i, name in enumerate(labels.z_tex[: model.n_eta]):
    axes[0].plot(t, z[:, i], color=f"C{i}", label=f"${name}$")
    axes[0].plot(t, z_refs[:, i], color=f"C{i}", ls="--", label=f"${name}$ reference")
axes[0].set_ylabel("wheel speed [rad/s]")
axes[0].legend(ncols=2)
axes[1].step(t, taus, where="post")
axes[1].set_ylabel("inputs [N m, N]")
# The first few samples absorb the initial velocity error z(0) - z_ref(0) with large
# torques; the scale leaves them out to show the rest.
axes[1].set_ylim(np.percentile(taus, [0.5, 99.5]) + np.array([-5.0, 5.0]))
axes[1].legend([f"${name}$" for name in labels.u_tex], ncols=len(labels.u_tex))
axes[2].semilogy(t, np.maximum(error, 1e-12))
axes[2].set_ylabel(r"$\|d - d_d\|$ [m]")
axes[2].set_xlabel("t [s]")
plt.show()
