"""Simulate a plant under a controller: the one entry point for both controllers.

``simulate(plant, controller, start, options)`` runs the continuous loop
(:mod:`pathfollow.sim.continuous`) for :class:`~pathfollow.sim.options.ContinuousOptions`
and the digital one (:mod:`pathfollow.sim.digital`, or :mod:`pathfollow.sim.host_loop`
for a host-loop plant) for :class:`~pathfollow.sim.options.DigitalOptions`. The plant
is what is simulated, the controller keeps its own model; pass
``ModelPlant(controller.model)`` to simulate the controller's own model.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from pathfollow.control.controller import PathFollowingController
from pathfollow.errors import InputError
from pathfollow.sim.continuous import simulate_continuous
from pathfollow.sim.digital import simulate_digital
from pathfollow.sim.disturbances import Disturbances
from pathfollow.sim.host_loop import simulate_host
from pathfollow.sim.options import ContinuousOptions, DigitalOptions, SimulationOptions
from pathfollow.sim.plants import HostPlant, ModelPlant
from pathfollow.sim.solution import RawSolution


class Start(NamedTuple):
    """Where a run starts.

    Attributes
    ----------
    q0 : numpy.ndarray, shape (n_q,)
    z0 : numpy.ndarray, shape (n_z,)
    u0 : float
        Path parameter of the frame origin (the domain start).
    """

    q0: np.ndarray
    z0: np.ndarray
    u0: float


def simulate(
    plant: ModelPlant | HostPlant,
    controller: PathFollowingController,
    start: Start,
    options: SimulationOptions,
    disturbances: Disturbances | None = None,
) -> RawSolution:
    """Run ``plant`` under ``controller`` from ``start``.

    Parameters
    ----------
    plant
        The simulated robot: a :class:`ModelPlant` (integrated inside the compiled loops)
        or a :class:`HostPlant` (stepped from the host; digital controller only, see
        :mod:`pathfollow.sim.host_loop`).
    controller
        The path-following controller with its own model.
    start
        Initial ``q``, ``z`` and path parameter.
    options
        :class:`ContinuousOptions` or :class:`DigitalOptions`.
    disturbances
        External forces and (digital only) measurement noise.

    Raises
    ------
    InputError
        Measurement noise with the continuous controller (it samples nothing).
    """
    dist = disturbances if disturbances is not None else Disturbances(None)  # type: ignore[arg-type]
    q0, z0, u0 = start
    if isinstance(plant, HostPlant):
        if not isinstance(options, DigitalOptions):
            raise InputError(
                "controller.sample_time",
                "a host-loop plant is stepped once per controller sample: it needs a "
                "digital controller (controller.sample_time > 0)",
            )
        return simulate_host(plant, controller, q0, z0, u0, options, dist.noise, dist.forces)
    if isinstance(options, DigitalOptions):
        return simulate_digital(plant, controller, q0, z0, u0, options, dist.noise, dist.forces)
    if not isinstance(options, ContinuousOptions):
        raise TypeError(f"options must be ContinuousOptions or DigitalOptions, got {options!r}")
    if dist.noise is not None and dist.noise.active:
        raise InputError(
            "disturbances.noise",
            "measurement noise needs a digital controller: set controller.sample_time > 0",
        )
    return simulate_continuous(plant, controller, q0, z0, u0, options, dist.forces)
