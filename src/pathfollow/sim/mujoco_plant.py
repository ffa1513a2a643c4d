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
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import mujoco
import numpy as np

from pathfollow.errors import InputError
from pathfollow.robot.description import MobileManipulator
from pathfollow.sim.mujoco_model import (
    BASE_BODY,
    FLOOR_GEOM,
    WHEEL_GEOMS,
    WHEEL_JOINTS,
    MujocoBuild,
    MujocoSettings,
    mujoco_spec,
)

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


def _yaw_roll_pitch(rot: np.ndarray) -> tuple[float, float, float]:
    """ZYX angles of a rotation (3, 3): ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    yaw = math.atan2(rot[1, 0], rot[0, 0])
    pitch = math.asin(max(-1.0, min(1.0, -rot[2, 0])))
    roll = math.atan2(rot[2, 1], rot[2, 2])
    return yaw, roll, pitch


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

    Attributes
    ----------
    build : MujocoBuild
        The MuJoCo model and what was added to the description.
    data : mujoco.MjData
    n_q, n_z : int
    unstable_at : float or None
        Time of the step at which MuJoCo found non-finite accelerations (it then resets
        its data); from there on :meth:`state` is not finite and :meth:`step` does nothing.
    """

    def __init__(
        self,
        model: MobileManipulator,
        settings: MujocoSettings | None = None,
        record: bool = True,
        limits: np.ndarray | None = None,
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
        self._wheel_bodies = [
            int(m.jnt_bodyid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)])
            for n in WHEEL_JOINTS
        ]
        self._wheel_geoms = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in WHEEL_GEOMS]
        self._floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, FLOOR_GEOM)
        self._radius = self.build.tree.wheel_radius
        self._signs = np.array(self.build.tree.wheel_signs)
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
        self._theta = 0.0
        self.unstable_at: float | None = None
        self._jacp = np.zeros((3, m.nv))
        self._force6 = np.zeros(6)
        self._rows: list[np.ndarray] = []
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
        self._rows = []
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
        a = self._base_qpos
        yaw, _, _ = _yaw_roll_pitch(d.xmat[self._base_body].reshape(3, 3))
        # Continue theta across +-pi: the yaw closest to the last one read.
        theta = yaw + 2.0 * math.pi * round((self._theta - yaw) / (2.0 * math.pi))
        self._theta = theta
        q = np.concatenate([[d.qpos[a], d.qpos[a + 1], theta], d.qpos[self._arm_qpos]])
        z = np.concatenate([d.qvel[self._wheel_qvel], d.qvel[self._arm_qvel]])
        return q, z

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
        n = round(dt / h)
        if n < 1 or abs(n * h - dt) > 1e-9 * dt:
            raise InputError(
                "plant.timestep",
                f"= {h:g} s must divide the controller's sample time {dt:g} s (a whole "
                "number of MuJoCo steps per sample)",
            )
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
        bad = d.warning[mujoco.mjtWarning.mjWARN_BADQACC]
        for _ in range(n):
            t = d.time
            mujoco.mj_step(m, d)
            if bad.number:
                # MuJoCo has reset the data to its initial state (the robot back at the
                # origin, a plausible state): keep the time and report the state as lost.
                self.unstable_at = float(t)
                return
            if self.record:
                self._rows.append(self._measure())
        if force is not None:
            # The torque was turned into the body frame at the start of the interval.
            d.qfrc_applied[:] = 0.0
        self._keep_qpos()

    # -- what the non-holonomic model ignores -----------------------------------------------
    def _measure(self) -> np.ndarray:
        """One row: t, lateral slip (2), longitudinal slip (2), normal force (2), roll, pitch,
        base height."""
        m, d = self.model, self.data
        rot = d.xmat[self._base_body].reshape(3, 3)
        _, roll, pitch = _yaw_roll_pitch(rot)
        ez = np.array([0.0, 0.0, 1.0])
        lateral, longitudinal = np.zeros(2), np.zeros(2)
        for i, body in enumerate(self._wheel_bodies):
            axle = rot[:, 1]
            centre = d.xpos[body]
            # The wheel's lowest rim point: straight down within the wheel's plane.
            down = -ez + (ez @ axle) * axle
            point = centre + self._radius * down / np.linalg.norm(down)
            mujoco.mj_jac(m, d, self._jacp, None, point, body)
            vel = self._jacp @ d.qvel
            side = axle - (axle @ ez) * ez
            side /= np.linalg.norm(side)
            ahead = np.cross(side, ez)
            lateral[i], longitudinal[i] = vel @ side, vel @ ahead
        normal = np.zeros(2)
        geoms = d.contact.geom[: d.ncon]
        for c in range(d.ncon):
            g1, g2 = geoms[c]
            for i, wg in enumerate(self._wheel_geoms):
                if {g1, g2} == {wg, self._floor}:
                    mujoco.mj_contactForce(m, d, c, self._force6)
                    normal[i] += self._force6[0]
        height = d.qpos[self._base_qpos + 2]
        return np.concatenate([[d.time], lateral, longitudinal, normal, [roll, pitch, height]])

    def records(self) -> dict[str, np.ndarray]:
        """The per-step measurements since :meth:`reset` (units in :data:`RECORD_UNITS`).

        Returns
        -------
        dict
            ``t`` (N,); ``slip_lateral``, ``slip_longitudinal`` (N, 2): velocity of each
            wheel's contact point (right, left) along the axle and along the heading, zero
            when it rolls without slip; ``normal_force`` (N, 2): zero when a wheel has
            lifted off; ``roll``, ``pitch`` (N,): tilt of the base; ``base_height`` (N,):
            of the platform frame (0 on a rigid floor; the contacts' softness sinks it).
        """
        rows = np.array(self._rows).reshape(-1, 10)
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

    def save_records(self, path: str, *, with_qpos: bool = False) -> None:
        """Write :meth:`records` to an ``.npz`` file.

        ``with_qpos`` adds :meth:`qpos_history` as ``qpos_t`` (K,) and ``qpos`` (K, nq), so
        the run can be rendered later from the file alone.
        """
        arrays = self.records()
        if with_qpos:
            arrays["qpos_t"], arrays["qpos"] = self.qpos_history()
        np.savez(path, **arrays)
