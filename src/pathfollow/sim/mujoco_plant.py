"""A MuJoCo robot on a floor as a host-loop plant: the controller's coordinates in and out.

:class:`MujocoPlant` implements :class:`~pathfollow.sim.plants.HostPlant` on the model of
:func:`pathfollow.sim.mujoco_model.mujoco_spec`, so that
:func:`pathfollow.sim.host_loop.simulate_host` drives it with the unchanged digital
controller. The mapping between the controller's ``(q, z)`` and MuJoCo's
``(qpos, qvel)``:

* ``q = (x, y, theta, q_m)``: ``x, y`` are the free joint's position (the platform frame
  sits on the floor under the axle midpoint), ``theta`` the yaw of its orientation
  (continued across +-pi, as the model's ``theta`` is), ``q_m`` the arm joints;
* ``z = (omega_R, omega_L, qdot_m)``: the wheel joints' rates (what an encoder reads) and
  the arm joint rates. :meth:`MujocoPlant.reset` gives the free joint the velocity that
  rolling without slip implies (``qdot_p = G(q_p) eta``, eq. 10).

What the reduced model rules out is measured at every MuJoCo step and kept
(:meth:`MujocoPlant.records`): the lateral and longitudinal slip velocity of each wheel's
contact point, the base's roll, pitch and height, and each wheel's normal force (zero
when it has lifted off the floor).

No Python runs per MuJoCo step: a :meth:`MujocoPlant.step` call makes all its MuJoCo
steps in one :mod:`mujoco.rollout` call (``mujoco.mj_step(..., nstep)`` without the
records), which returns the state after each step and the model's record sensors
(:data:`~pathfollow.sim.mujoco_model.WHEEL_CONTACT_SENSORS` and the frame sensors beside
it) as evaluated inside it; :meth:`MujocoPlant.records` turns those arrays into the
records, vectorized, when asked. The records stay one row per MuJoCo step. The steps are
MuJoCo's own, bit for bit the same as ``mj_step`` called once per step, and so are the
records (the slip velocities to rounding, ~1e-16 m/s): each row takes the base's
rotation, the wheel centres and the contact forces from the step's forward pass (the
state it started from), the velocities, time and height from the state after it. With
``integrator = "RK4"`` that forward pass is the step's first stage, where the per-step
reading of ``mjData`` used to see its last (a difference of order one step).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import rollout

from pathfollow.errors import InputError
from pathfollow.robot.description import MobileManipulator
from pathfollow.sim.mujoco_model import (
    BASE_AXIS_SENSORS,
    BASE_BODY,
    BASE_POS_SENSOR,
    MAX_STEPS_PER_SAMPLE,
    WHEEL_CONTACT_SENSORS,
    WHEEL_JOINTS,
    WHEEL_POS_SENSORS,
    MujocoBuild,
    captured_warnings,
    mujoco_spec,
    wheel_contact_slots,
)
from pathfollow.sim.mujoco_settings import MujocoSettings
from pathfollow.sim.plants import ModelPlant

#: MuJoCo warnings kept (the first ones say what went wrong; it repeats them).
_KEPT_WARNINGS = 10

_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
#: What a rollout sets before each of its steps: the held inputs and generalized forces
#: (it would clear them otherwise).
_CONTROLS = mujoco.mjtState.mjSTATE_CTRL.value | mujoco.mjtState.mjSTATE_QFRC_APPLIED.value
_BADQACC = mujoco.mjtWarning.mjWARN_BADQACC

#: The arrays of :meth:`MujocoPlant.records`, with their units.
RECORD_UNITS: dict[str, str] = {
    "t": "s",
    "slip_lateral": "m/s",
    "slip_longitudinal": "m/s",
    "normal_force": "N",
    "roll": "rad",
    "pitch": "rad",
    "base_height": "m",
}


class MujocoPlant:
    """A MuJoCo simulation of ``model`` on a floor, stepped in the controller's coordinates.

    Parameters
    ----------
    model
        The robot to simulate (the reference robot, a URDF robot; see
        :func:`~pathfollow.sim.mujoco_model.mujoco_spec`). It also gives ``G(q_p)``, with
        which :meth:`reset` starts the base rolling.
    settings
        Timestep, integrator, friction and contact softness
        (:class:`~pathfollow.sim.mujoco_model.MujocoSettings`).
    record
        Keep the per-step measurements of :meth:`records` (default True).
    limits : numpy.ndarray, shape (n_z,), optional
        Actuator effort limits (``inf``: none), as
        :class:`~pathfollow.sim.plants.ModelPlant`'s: MuJoCo clamps each input to
        ``[-limit, limit]`` (its actuators' ``ctrlrange``), replacing the description's
        own limits. None: the description's (a URDF's ``effort``), if any.
    reduced : ModelPlant, optional
        The reduced model of this robot, along which a run's outputs are evaluated and
        its twin runs (:class:`~pathfollow.sim.plants.Plant`); default ``model`` with
        ``limits``.

    Attributes
    ----------
    build : MujocoBuild
        The MuJoCo model and what was added to the description.
    data : mujoco.MjData
    n_q, n_z : int
    unstable_at : float or None
        Time of the step at which MuJoCo found non-finite accelerations (it then resets
        its data); from there on :meth:`state` is not finite and :meth:`step` does nothing.
    warnings : list of str
        MuJoCo's warnings since :meth:`reset` (the first few), captured rather than
        printed: MuJoCo would write them to stdout and to ``MUJOCO_LOG.TXT`` in the
        working directory.
    """

    def __init__(
        self,
        model: MobileManipulator,
        settings: MujocoSettings | None = None,
        record: bool = True,
        limits: np.ndarray | None = None,
        reduced: ModelPlant | None = None,
    ) -> None:
        self.description = model
        self.settings = settings if settings is not None else MujocoSettings()
        self.build: MujocoBuild = mujoco_spec(model, self.settings)
        m = self.build.model
        self.model = m
        self.data = mujoco.MjData(m)
        self.n_q, self.n_z = int(model.n_q), int(model.n_z)
        self.record = bool(record)

        def joint(name: str) -> tuple[int, int]:
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            return int(m.jnt_qposadr[jid]), int(m.jnt_dofadr[jid])

        base = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "base")
        self._base_qpos, self._base_dof = int(m.jnt_qposadr[base]), int(m.jnt_dofadr[base])
        self._base_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, BASE_BODY)
        wheels = [joint(n) for n in WHEEL_JOINTS]
        arm = [joint(n) for n in self.build.arm_joints]
        self._wheel_qvel = np.array([d for _, d in wheels])
        self._arm_qpos = np.array([p for p, _ in arm], dtype=int)
        self._arm_qvel = np.array([d for _, d in arm], dtype=int)
        # state()'s gathers: q = qpos[x, y, -, arm] (theta set after), z = qvel[wheels, arm].
        a = self._base_qpos
        self._q_index = np.concatenate([[a, a + 1, a], self._arm_qpos]).astype(int)
        self._z_index = np.concatenate([self._wheel_qvel, self._arm_qvel]).astype(int)
        self._radius = self.build.tree.wheel_radius
        self._signs = np.array(self.build.tree.wheel_signs)
        # The hinge axes as MuJoCo has them (normalized at compile): +-y of the wheel body.
        hinges = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in WHEEL_JOINTS]
        self._axis_signs = np.array([m.jnt_axis[j][1] for j in hinges])

        def sensor(name: str) -> int:
            return int(m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)])

        self._sens_base = sensor(BASE_POS_SENSOR)
        self._sens_axes = [sensor(n) for n in BASE_AXIS_SENSORS]
        self._sens_wheels = [sensor(n) for n in WHEEL_POS_SENSORS]
        self._sens_contacts = [sensor(n) for n in WHEEL_CONTACT_SENSORS]
        self._slots = wheel_contact_slots(self.settings)
        # The rollout's state vector (MuJoCo's mjSTATE_FULLPHYSICS: time, qpos, qvel, ...):
        # the columns of it the records keep (time, base height, base and wheel rates).
        self._nstate = mujoco.mj_stateSize(m, _FULL)
        v = self._base_dof
        self._state_cols = np.concatenate(
            [
                [0, 1 + self._base_qpos + 2],
                1 + m.nq + np.arange(v, v + 6),
                1 + m.nq + self._wheel_qvel,
            ]
        )
        self._rollout = rollout.Rollout(nthread=0)
        self._models, self._datas = [m], [self.data]
        self._steps: dict[tuple[float, float], int] = {}  # per (dt, timestep), once checked
        # Held: indexing d.warning builds a new wrapper each time (iterating it, ~0.1 ms).
        self._warnings = [self.data.warning[i] for i in range(len(self.data.warning))]
        self._state0 = np.zeros((1, self._nstate))
        self._warm0 = np.zeros((1, m.nv))
        self._control = np.zeros((1, 0, mujoco.mj_stateSize(m, _CONTROLS)))
        self._scratch = np.zeros((1, 0, self._nstate))
        self._actuators = np.array(
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in self.build.actuators]
        )
        # What simulate_host clips (and saves) before MuJoCo clamps it the same way.
        self.limits: np.ndarray | None = None
        if limits is not None:
            lim = np.asarray(limits, dtype=float).reshape(-1)
            if lim.shape != (self.n_z,) or np.any(~(lim > 0)):
                raise InputError("plant.limits", f"needs {self.n_z} values > 0, got {lim}")
            # On the compiled model: MuJoCo clamps ctrl to ctrlrange at every step, the
            # saturation ModelPlant applies to its input.
            finite = np.isfinite(lim)
            self.limits = lim if finite.any() else None
            m.actuator_ctrllimited[self._actuators] = finite
            m.actuator_ctrlrange[self._actuators] = np.where(
                finite[:, None], np.column_stack([-lim, lim]), 0.0
            )
        if reduced is None:
            reduced = ModelPlant(model, None if self.limits is None else jnp.asarray(self.limits))
        self.reduced = reduced
        self._theta = 0.0
        self.unstable_at: float | None = None
        self.warnings: list[str] = []
        # Per MuJoCo step since reset, rows [0, _n): the kept state columns (after the
        # step) and the sensors (evaluated in the step). Grown by doubling.
        self._n = 0
        self._st = np.zeros((0, self._state_cols.size))
        self._sd = np.zeros((0, m.nsensordata))
        # (time, qpos) at the start and after every step call: enough to redraw the run
        # (MuJoCo's own renderer, pathfollow.viz.mujoco_render) at a few floats per sample.
        self._qpos_t: list[float] = []
        self._qpos: list[np.ndarray] = []

    # -- HostPlant ------------------------------------------------------------------------
    def reset(self, q0: np.ndarray, z0: np.ndarray) -> None:
        """Put the robot at ``(q0, z0)``, the base level on the floor and rolling.

        Parameters
        ----------
        q0 : numpy.ndarray, shape (n_q,)
        z0 : numpy.ndarray, shape (n_z,)
            Wheel rates and arm joint rates; the base moves as ``G(q_p) eta``.
        """
        q0 = np.asarray(q0, dtype=float)
        z0 = np.asarray(z0, dtype=float)
        if q0.shape != (self.n_q,) or z0.shape != (self.n_z,):
            raise InputError(
                "robot.q0", f"needs shapes ({self.n_q},), ({self.n_z},): got {q0.shape}, {z0.shape}"
            )
        self.warnings = []
        with captured_warnings(self.warnings):
            self._reset(q0, z0)

    def _reset(self, q0: np.ndarray, z0: np.ndarray) -> None:
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        x, y, theta = q0[:3]
        a = self._base_qpos
        d.qpos[a : a + 3] = (x, y, 0.0)
        d.qpos[a + 3 : a + 7] = (math.cos(0.5 * theta), 0.0, 0.0, math.sin(0.5 * theta))
        d.qpos[self._arm_qpos] = q0[3:]
        n_eta = int(self.description.n_eta)
        g = np.asarray(self.description.platform_G(jnp.asarray(q0[:3])))
        xd, yd, thd = g @ z0[:n_eta]
        v = self._base_dof
        # Free joint: linear velocity of the body origin in the world frame, angular
        # velocity in the body frame (the same as the world's for a level base).
        d.qvel[v : v + 6] = (xd, yd, 0.0, 0.0, 0.0, thd)
        d.qvel[self._wheel_qvel] = z0[:n_eta]
        d.qvel[self._arm_qvel] = z0[n_eta:]
        self._theta = float(theta)
        self._n = 0
        self.unstable_at = None
        d.qpos[a + 2] = self._rest_height()
        mujoco.mj_forward(m, d)
        self._qpos_t, self._qpos = [], []
        self._keep_qpos()

    def _keep_qpos(self) -> None:
        self._qpos_t.append(float(self.data.time))
        self._qpos.append(self.data.qpos.copy())

    def _rest_height(self) -> float:
        """Height of the base at which the soft contacts carry its weight (m, <= 0).

        Placed at height 0 the wheels only touch the floor: for the first step the contacts
        push nothing, and the wheel torques spin the wheels free (their inertia is small)
        before the friction catches them. Sunk by the contacts' static penetration instead,
        the robot starts standing. Found by bisection on the base's vertical acceleration
        (the contact force grows with the penetration).
        """
        m, d = self.model, self.data
        zpos, zacc = self._base_qpos + 2, self._base_dof + 2

        def accel(height: float) -> float:
            d.qpos[zpos] = height
            mujoco.mj_forward(m, d)
            return float(d.qacc[zacc])

        low, high = -0.05 * self._radius, 0.0  # sunk too deep: pushed up; not at all: falls
        if accel(low) <= 0.0:
            return 0.0
        for _ in range(40):
            mid = 0.5 * (low + high)
            if accel(mid) > 0.0:
                low = mid
            else:
                high = mid
        return 0.5 * (low + high)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The current ``(q, z)`` in the controller's coordinates, shapes (n_q,), (n_z,).

        Not finite once MuJoCo has found the simulation unstable (:attr:`unstable_at`),
        which a host loop reports as a divergence.
        """
        if self.unstable_at is not None:
            return np.full(self.n_q, np.nan), np.full(self.n_z, np.nan)
        d = self.data
        rot = d.xmat[self._base_body]  # (9,): row-major R
        yaw = math.atan2(rot[3], rot[0])  # R = Rz(yaw) Ry(pitch) Rx(roll)
        # Continue theta across +-pi: the yaw closest to the last one read.
        theta = yaw + 2.0 * math.pi * round((self._theta - yaw) / (2.0 * math.pi))
        self._theta = theta
        q = d.qpos[self._q_index]  # x, y, (theta), q_m
        q[2] = theta
        return q, d.qvel[self._z_index]

    def step(self, tau: np.ndarray, dt: float, force: np.ndarray | None = None) -> None:
        """Advance by ``dt`` with the inputs ``tau`` held (zero-order hold).

        Parameters
        ----------
        tau : numpy.ndarray, shape (n_z,)
            ``u``: wheel torques (about the wheel joints' axes), arm joint torques/forces.
        dt : float
            A whole number of MuJoCo timesteps (s).
        force : numpy.ndarray, shape (n_q,), optional
            A generalized force on ``q``: ``(F_x, F_y)`` at the platform frame's origin,
            a yaw torque, and forces on the arm joints.

        Raises
        ------
        InputError
            ``plant.timestep`` does not divide ``dt``.
        """
        m, d = self.model, self.data
        h = m.opt.timestep
        n = self._steps.get((dt, h))
        if n is None:
            n = round(dt / h)
            if n < 1 or abs(n * h - dt) > 1e-9 * dt:
                raise InputError(
                    "plant.timestep",
                    f"= {h:g} s must divide the controller's sample time {dt:g} s (a whole "
                    "number of MuJoCo steps per sample)",
                )
            if n > MAX_STEPS_PER_SAMPLE:
                raise InputError(
                    "plant.timestep",
                    f"= {h:g} s makes {n} MuJoCo steps per sample of {dt:g} s, more than "
                    f"{MAX_STEPS_PER_SAMPLE}",
                )
            self._steps[dt, h] = n
        d.ctrl[self._actuators] = np.asarray(tau, dtype=float)
        d.qfrc_applied[:] = 0.0
        if force is not None:
            f = np.asarray(force, dtype=float)
            v = self._base_dof
            rot = d.xmat[self._base_body].reshape(3, 3)
            d.qfrc_applied[v : v + 3] = (f[0], f[1], 0.0)
            # The rotational dofs are in the body frame: the world yaw torque turned into it.
            d.qfrc_applied[v + 3 : v + 6] = rot.T @ np.array([0.0, 0.0, f[2]])
            d.qfrc_applied[self._arm_qvel] = f[3:]
        if self.unstable_at is not None:
            return
        with captured_warnings(self.warnings):
            advanced = self._advance(n)
        del self.warnings[_KEPT_WARNINGS:]
        if not advanced:
            return
        if force is not None:
            # The torque was turned into the body frame at the start of the interval.
            d.qfrc_applied[:] = 0.0
        self._keep_qpos()

    # -- the MuJoCo steps of one call, without Python between them -------------------------
    def _advance(self, n: int) -> bool:
        """``n`` MuJoCo steps under the inputs set in ``data``; False if they went unstable.

        With records: one rollout, whose per-step states and sensors are kept. Without:
        ``mj_step`` with ``nstep = n``. MuJoCo warns on non-finite accelerations and
        resets its data; a rollout stops at any warning. Either way the steps are made
        again from the saved start, one by one, to find the step (rare: a run ends there).
        """
        m, d = self.model, self.data
        state0, warm0 = self._state0, self._warm0
        mujoco.mj_getState(m, d, state0[0], _FULL)
        warm0[0] = d.qacc_warmstart
        if self._control.shape[1] != n:
            self._control = np.zeros((1, n, self._control.shape[2]))
            self._scratch = np.zeros((1, n, self._nstate))
        control = self._control
        mujoco.mj_getState(m, d, control[0, 0], _CONTROLS)
        if not self.record:
            mujoco.mj_step(m, d, n)
            if not self._warnings[_BADQACC].number:
                return True
            return self._one_by_one(n)
        if n > 1:
            control[0, 1:] = control[0, 0]
        k = self._n
        if k + n > self._st.shape[0]:
            self._reserve(k + n)
        states = self._scratch
        self._rollout.rollout_.rollout(
            self._models, self._datas, n, _CONTROLS, state0, warm0, control, states,
            self._sd[None, k : k + n],
        )  # fmt: skip
        for w in self._warnings:
            if w.number:
                return self._one_by_one(n)
        self._st[k : k + n] = states[0][:, self._state_cols]
        self._n = k + n
        return True

    def _one_by_one(self, n: int) -> bool:
        """The ``n`` steps again from the saved start, one ``mj_step`` each, stopping at the
        first with non-finite accelerations (then False, :attr:`unstable_at` its time)."""
        m, d = self.model, self.data
        # MuJoCo's reset has cleared the inputs too.
        mujoco.mj_setState(m, d, self._state0[0], _FULL)
        mujoco.mj_setState(m, d, self._control[0, 0], _CONTROLS)
        d.qacc_warmstart[:] = self._warm0[0]
        for w in self._warnings:
            w.number = 0
        bad = self._warnings[_BADQACC]
        row = np.zeros(self._nstate)
        for _ in range(n):
            t = d.time
            mujoco.mj_step(m, d)
            if bad.number:
                # MuJoCo has reset the data to its initial state (the robot back at the
                # origin, a plausible state): keep the time and report the state as lost.
                self.unstable_at = float(t)
                return False
            if self.record:
                mujoco.mj_getState(m, d, row, _FULL)
                self._reserve(self._n + 1)
                self._st[self._n] = row[self._state_cols]
                self._sd[self._n] = d.sensordata
                self._n += 1
        return True

    def _reserve(self, rows: int) -> None:
        if rows > self._st.shape[0]:
            size = max(rows, 2 * self._st.shape[0], 4096)
            for name in ("_st", "_sd"):
                old = getattr(self, name)
                grown = np.zeros((size, old.shape[1]))
                grown[: self._n] = old[: self._n]
                setattr(self, name, grown)

    # -- what the non-holonomic model ignores -----------------------------------------------
    def _measure(self) -> np.ndarray:
        """The records as rows (N, 10): t, lateral slip (2), longitudinal slip (2), normal
        force (2), roll, pitch, base height; vectorized over the kept steps.

        Per step, as MuJoCo's step computed them: the base's rotation and the wheel
        centres at the state the step started from (its kinematics, the frame sensors),
        the contact forces it applied (contact sensors), and the velocities, time and
        height after it (the rollout's state).
        """
        n = self._n
        st, sd = self._st[:n], self._sd[:n]
        rot = np.stack([sd[:, a : a + 3] for a in self._sens_axes], axis=2)  # (n, 3, 3)
        roll = np.arctan2(rot[:, 2, 1], rot[:, 2, 2])
        pitch = np.arcsin(np.clip(-rot[:, 2, 0], -1.0, 1.0))
        base = sd[:, self._sens_base : self._sens_base + 3]
        v_lin, w_body, wheel_rates = st[:, 2:5], st[:, 5:8], st[:, 8:10]
        omega = np.einsum("nij,nj->ni", rot, w_body)  # the free joint's rate, in the world
        axle = rot[:, :, 1]
        ez = np.array([0.0, 0.0, 1.0])
        down = -ez + axle[:, 2:3] * axle
        side = axle - axle[:, 2:3] * ez
        side /= np.linalg.norm(side, axis=1, keepdims=True)
        ahead = np.cross(side, ez)
        lateral, longitudinal, normal = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2))
        for i in range(2):
            centre = sd[:, self._sens_wheels[i] : self._sens_wheels[i] + 3]
            # The wheel's lowest rim point: straight down within the wheel's plane.
            rim = self._radius * down / np.linalg.norm(down, axis=1, keepdims=True)
            point = centre + rim
            # Its velocity as a point of the wheel body (what mj_jac's Jacobian gives):
            # the free joint's, then the wheel's spin about its axle.
            spin = (self._axis_signs[i] * wheel_rates[:, i])[:, None] * np.cross(axle, rim)
            vel = v_lin + np.cross(omega, point - base) + spin
            lateral[:, i] = np.einsum("ni,ni->n", vel, side)
            longitudinal[:, i] = np.einsum("ni,ni->n", vel, ahead)
            # Per slot: the number of matching contacts, then the force in the contact
            # frame (normal first); the slots past that number are empty.
            a = self._sens_contacts[i]
            slots = sd[:, a : a + 4 * self._slots].reshape(n, self._slots, 4)
            used = np.arange(self._slots)[None, :] < slots[:, :1, 0]
            normal[:, i] = np.where(used, slots[:, :, 1], 0.0).sum(axis=1)
        return np.column_stack([st[:, 0], lateral, longitudinal, normal, roll, pitch, st[:, 1]])

    def records(self) -> dict[str, np.ndarray]:
        """The per-step measurements since :meth:`reset` (units in :data:`RECORD_UNITS`).

        One row per MuJoCo step (not thinned), computed here, vectorized, from what the
        rollouts kept (see the module docstring for which state each quantity is of).

        Returns
        -------
        dict
            ``t`` (N,); ``slip_lateral``, ``slip_longitudinal`` (N, 2): velocity of each
            wheel's contact point (right, left) along the axle and along the heading, zero
            when it rolls without slip; ``normal_force`` (N, 2): zero when a wheel has
            lifted off; ``roll``, ``pitch`` (N,): tilt of the base; ``base_height`` (N,):
            of the platform frame (0 on a rigid floor; the contacts' softness sinks it).
        """
        rows = self._measure()
        return {
            "t": rows[:, 0],
            "slip_lateral": rows[:, 1:3],
            "slip_longitudinal": rows[:, 3:5],
            "normal_force": rows[:, 5:7],
            "roll": rows[:, 7],
            "pitch": rows[:, 8],
            "base_height": rows[:, 9],
        }

    def qpos_history(self) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's ``qpos`` at :meth:`reset` and at the end of every :meth:`step` call.

        One row per controller sample (plus the start), which is what a picture of the run
        needs (:func:`pathfollow.viz.mujoco_render.render_mujoco_animation`); kept whether
        or not ``record`` is set. Steps after :attr:`unstable_at` add nothing (MuJoCo has
        reset its data, so their ``qpos`` is not the run's).

        Returns
        -------
        times : numpy.ndarray, shape (K,)
            MuJoCo's time (s), from 0; ``K = 1 +`` the number of step calls.
        qpos : numpy.ndarray, shape (K, nq)
            ``nq = model.nq`` (the free joint's 7, the wheels, the arm joints).
        """
        times = np.array(self._qpos_t, dtype=float)
        qpos = np.array(self._qpos, dtype=float).reshape(-1, int(self.model.nq))
        return times, qpos

    # -- Plant ----------------------------------------------------------------------------
    def describe(self) -> dict[str, Any]:
        """``summary.json``'s ``plant.mujoco``: the settings (:class:`MujocoSettings`)."""
        return {"mujoco": dataclasses.asdict(self.settings)}

    def frames(self) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`qpos_history`: what MuJoCo's renderer redraws the run from
        (:func:`pathfollow.viz.mujoco_render.render_mujoco_animation`)."""
        return self.qpos_history()

    def save_records(self, path: str, *, with_qpos: bool = False) -> None:
        """Write :meth:`records` to an ``.npz`` file.

        ``with_qpos`` adds :meth:`qpos_history` as ``qpos_t`` (K,) and ``qpos`` (K, nq), so
        the run can be rendered later from the file alone.
        """
        arrays = self.records()
        if with_qpos:
            arrays["qpos_t"], arrays["qpos"] = self.qpos_history()
        np.savez(path, **arrays)
