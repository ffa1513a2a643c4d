"""pathfollow: path following of B-spline curves by non-holonomic mobile manipulators.

Implements the two-layer non-orthogonal Serret-Frenet controller of Dyba & Frego,
Robotics 2024, 13(9), 139. Importing the package changes no JAX setting (nor imports
JAX); call :func:`configure` before the first computation to get float64 on the CPU.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from pathfollow._jax import configure
from pathfollow.errors import GeometryError, InputError, NumericalError, PathfollowError

if TYPE_CHECKING:
    from pathfollow.geometry.bspline import BSplinePath

__version__ = "0.1.0"

__all__ = [
    "BSplinePath",
    "GeometryError",
    "InputError",
    "NumericalError",
    "PathfollowError",
    "__version__",
    "configure",
]


def __getattr__(name: str) -> Any:
    # Loaded on first use, so that ``import pathfollow; pathfollow.configure()`` runs
    # before equinox is imported (equinox reads EQX_ON_ERROR at import).
    if name == "BSplinePath":
        from pathfollow.geometry.bspline import BSplinePath

        return BSplinePath
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
