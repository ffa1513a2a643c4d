"""A mobile manipulator as a mechanism: its bodies, joints and wheels, for a physics engine.

A description (:class:`~pathfollow.robot.description.MobileManipulator`) gives its bodies'
poses as functions of ``q``; a physics engine (MuJoCo, :mod:`pathfollow.sim.mujoco_model`)
needs the same robot as a tree of bodies jointed to one another, with each body's frame at
``q_m = 0``, its joint axis, mass, centre of mass and inertia, and the wheels and limits.
:class:`MobileTree` holds that, plain numbers only; each robot type that knows its joints
returns one from :meth:`~pathfollow.robot.description.MobileManipulator.mechanism`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ArmBody:
    """One moving body of the arm: where its joint is and what it weighs.

    Attributes
    ----------
    name : str
    parent : int
        Index of the parent in the arm's body list, -1 for the platform.
    pos : numpy.ndarray, shape (3,)
        Origin of the body frame in the parent's frame, at ``q_m = 0``.
    rot : numpy.ndarray, shape (3, 3)
        Axes of the body frame in the parent's, at ``q_m = 0``.
    axis : numpy.ndarray, shape (3,)
        Joint axis in the body frame (through its origin).
    prismatic : bool
        Slide joint (else hinge).
    mass : float
    com : numpy.ndarray, shape (3,)
        Centre of mass in the body frame.
    inertia : numpy.ndarray, shape (3, 3)
        About the centre of mass, body axes (as :meth:`MobileManipulator.body_inertias`).
    """

    name: str
    parent: int
    pos: np.ndarray
    rot: np.ndarray
    axis: np.ndarray
    prismatic: bool
    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class MobileTree:
    """The mechanism of a mobile manipulator, as a physics engine needs it.

    Attributes
    ----------
    name : str
    platform_mass : float
    platform_com : numpy.ndarray, shape (3,)
        In the platform frame (on the floor under the axle midpoint, x ahead).
    platform_inertia : numpy.ndarray, shape (3, 3)
        About the centre of mass, platform axes.
    wheel_radius, half_track : float
    wheel_signs : tuple of float
        The wheels' joint axes are ``sign * (0, 1, 0)`` (right, left).
    wheel_inertia : tuple of float
        Spin inertia of each wheel in the model (0: none).
    arm : tuple of ArmBody
        In the model's body order (``body_inertias()[1:]``) and joint order (``q_m``).
    ee_body : int
        Index into ``arm`` of the body carrying the guidance point (-1: the platform).
    ee_point : numpy.ndarray, shape (3,)
        The guidance point in that body's frame.
    payload : float
        A point mass at the guidance point (kg).
    gravity : numpy.ndarray, shape (3,)
    effort_limits : tuple of float
        Per input of ``u`` (inf: none).
    armature : tuple of float
        The rotors' reflected inertia per entry of ``z`` (wheels, then joints), MuJoCo's
        ``joint.armature``; empty: none.
    """

    name: str
    platform_mass: float
    platform_com: np.ndarray
    platform_inertia: np.ndarray
    wheel_radius: float
    half_track: float
    wheel_signs: tuple[float, float]
    wheel_inertia: tuple[float, float]
    arm: tuple[ArmBody, ...]
    ee_body: int
    ee_point: np.ndarray
    payload: float
    gravity: np.ndarray
    effort_limits: tuple[float, ...]
    armature: tuple[float, ...] = ()
