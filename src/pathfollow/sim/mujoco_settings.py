"""What a MuJoCo model adds to the controller's model: integration, contacts, wheels, casters.

:class:`MujocoSettings` (``[plant]`` of a ``kind = "mujoco"`` scenario) is checked at
construction, so that a setting MuJoCo would clamp silently or that would make its
contacts attract is refused with the field's name before anything is built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import mujoco

from pathfollow.errors import InputError

Integrator = Literal["implicitfast", "RK4", "Euler", "implicit"]

#: MuJoCo's integrator of each :attr:`MujocoSettings.integrator` name.
INTEGRATORS: dict[str, int] = {
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
}


def _check_solref(solref: tuple[float, ...]) -> None:
    """MuJoCo's ``solref``: ``(time constant, damping ratio)`` both > 0, or both <= 0
    (``(-stiffness, -damping)``); a mix makes the contacts attract or never settle."""
    if len(solref) != 2 or not all(math.isfinite(v) for v in solref):
        raise InputError("plant.solref", f"needs 2 finite values, got {list(solref)!r}")
    tc, ratio = solref
    if not ((tc > 0 and ratio > 0) or (tc < 0 and ratio <= 0)):
        raise InputError(
            "plant.solref",
            f"= {list(solref)!r}: give [time constant > 0, damping ratio > 0] (e.g. "
            "[0.005, 1.0]) or MuJoCo's direct form [-stiffness < 0, -damping <= 0]",
        )


def _check_solimp(solimp: tuple[float, ...]) -> None:
    """MuJoCo's ``solimp``: ``(dmin, dmax, width, midpoint, power)`` with impedances in
    (0, 1), ``width > 0``, ``midpoint`` in (0, 1) and ``power >= 1``; MuJoCo clamps other
    values silently, so the contacts would not be those written."""
    if len(solimp) != 5 or not all(math.isfinite(v) for v in solimp):
        raise InputError("plant.solimp", f"needs 5 finite values, got {list(solimp)!r}")
    dmin, dmax, width, mid, power = solimp
    if not (0 < dmin < 1 and 0 < dmax < 1 and width > 0 and 0 < mid < 1 and power >= 1):
        raise InputError(
            "plant.solimp",
            f"= {list(solimp)!r}: give [dmin, dmax, width, midpoint, power] with dmin and "
            "dmax in (0, 1), width > 0, midpoint in (0, 1), power >= 1 (e.g. "
            "[0.9, 0.95, 0.001, 0.5, 2.0])",
        )


@dataclass(frozen=True)
class MujocoSettings:
    """What the MuJoCo model adds to the controller's model: contacts, wheels, casters.

    Attributes
    ----------
    timestep : float
        MuJoCo's step (s). It must divide every ``dt`` the plant is stepped by.
    integrator : str
        ``"implicitfast"`` (default: implicit in the velocity-dependent forces, the usual
        choice for robots), ``"RK4"``, ``"Euler"`` (semi-implicit) or ``"implicit"``.
    friction : tuple of float
        Wheel-floor friction ``(sliding, torsional, rolling)``. Torsional > 0 makes the
        wheel contacts ``condim = 4``, rolling > 0 ``condim = 6``; otherwise 3.
    solref, solimp : tuple of float
        MuJoCo's contact softness (time constant and damping ratio; impedance). The time
        constant should be at least twice the timestep (MuJoCo's advice).
    cone : str
        ``"pyramidal"`` or ``"elliptic"`` friction cones.
    noslip_iterations : int
        MuJoCo's post-solve that removes the soft contacts' creep (0: off).
    wheel_contact : str
        ``"point"`` (default): each wheel touches the floor at one point under its axle,
        the model's wheel (a sphere of the wheel radius collides, the cylinder is drawn).
        ``"cylinder"``: the wheel cylinder collides; MuJoCo puts a contact at each edge of
        its tread, so turning scrubs the tread, a torsional friction of moment arm
        ``wheel_width / 2`` that the model does not have.
    wheel_width : float
        Width of the wheel cylinders (m); the model has none.
    wheel_inertia : float
        Spin inertia of each wheel (kg m^2) where the model has none.
    wheel_mass : float
        Mass of each wheel body (kg), > 0 (MuJoCo needs it on a moving body). It is taken
        from the platform's, so the robot weighs what the model does.
    caster_radius : float
        Radius of the caster spheres (m).
    caster_x : tuple of float
        Caster positions ahead of the axle midpoint (m, signed), on the centre line; one
        ahead and one behind (default) keep the base from tipping either way.
    caster_y : tuple of float
        Lateral caster positions (m, left positive), one per ``caster_x``; empty (default):
        all on the centre line. A real base's four corner casters (TIAGo's, say) need it.
    """

    timestep: float = 5e-4
    integrator: Integrator = "implicitfast"
    friction: tuple[float, float, float] = (1.0, 0.0, 0.0)
    solref: tuple[float, float] = (0.005, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.9, 0.95, 0.001, 0.5, 2.0)
    cone: Literal["pyramidal", "elliptic"] = "elliptic"
    noslip_iterations: int = 0
    wheel_contact: Literal["point", "cylinder"] = "point"
    wheel_width: float = 0.03
    wheel_inertia: float = 1e-4
    wheel_mass: float = 0.1
    caster_radius: float = 0.03
    caster_x: tuple[float, ...] = (0.25, -0.25)
    caster_y: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if not (self.timestep > 0 and math.isfinite(self.timestep)):
            raise InputError("plant.timestep", f"must be > 0 s, got {self.timestep!r}")
        if self.integrator not in INTEGRATORS:
            raise InputError(
                "plant.integrator",
                f"must be one of {', '.join(INTEGRATORS)}, got {self.integrator!r}",
            )
        if len(self.friction) != 3 or not all(math.isfinite(f) and f >= 0 for f in self.friction):
            raise InputError(
                "plant.friction",
                f"needs 3 finite values >= 0 (sliding, torsional, rolling), got "
                f"{list(self.friction)!r}",
            )
        if not self.friction[0] > 0:
            # Frictionless wheels spin in place under any torque: MuJoCo finds the
            # accelerations non-finite within a few steps.
            raise InputError(
                "plant.friction",
                f"sliding friction {self.friction[0]:g}: the wheels drive through friction "
                "with the floor, without it they spin in place; give friction[0] > 0 "
                "(e.g. [1.0, 0.0, 0.0])",
            )
        _check_solref(self.solref)
        _check_solimp(self.solimp)
        if self.wheel_contact not in ("point", "cylinder"):
            raise InputError(
                "plant.wheel_contact", f"must be point or cylinder, got {self.wheel_contact!r}"
            )
        if self.cone not in ("pyramidal", "elliptic"):
            raise InputError("plant.cone", f"must be pyramidal or elliptic, got {self.cone!r}")
        for name in ("wheel_width", "caster_radius"):
            if not getattr(self, name) > 0:
                raise InputError(f"plant.{name}", f"must be > 0, got {getattr(self, name)!r}")
        for name in ("wheel_inertia", "wheel_mass"):
            if not getattr(self, name) > 0:
                raise InputError(f"plant.{name}", f"must be > 0, got {getattr(self, name)!r}")
        if not self.caster_x:
            raise InputError("plant.caster_x", "needs at least one caster")
        if self.caster_y and len(self.caster_y) != len(self.caster_x):
            raise InputError(
                "plant.caster_y",
                f"needs one value per caster_x ({len(self.caster_x)}), got {len(self.caster_y)}",
            )

    def caster_positions(self) -> tuple[tuple[float, float], ...]:
        """``(x, y)`` of each caster in the platform frame (m)."""
        ys = self.caster_y or (0.0,) * len(self.caster_x)
        return tuple((float(x), float(y)) for x, y in zip(self.caster_x, ys, strict=True))

    @property
    def condim(self) -> int:
        """Contact dimensionality of the wheel-floor contacts."""
        if self.friction[2] > 0:
            return 6
        return 4 if self.friction[1] > 0 else 3
