"""pathfollow: path following of B-spline curves by non-holonomic mobile manipulators.

Implements the two-layer non-orthogonal Serret-Frenet controller of Dyba & Frego,
Robotics 2024, 13(9), 139. Importing the package switches JAX to float64.
"""

from __future__ import annotations

from pathfollow import _jax  # noqa: F401  (float64 before anything else)
from pathfollow.errors import GeometryError, InputError, NumericalError, PathfollowError
from pathfollow.geometry.bspline import BSplinePath

__version__ = "0.1.0"

__all__ = [
    "BSplinePath",
    "GeometryError",
    "InputError",
    "NumericalError",
    "PathfollowError",
    "__version__",
]
