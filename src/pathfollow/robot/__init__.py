"""Mobile manipulator models of type (nh,h): descriptions, autodiff dynamics, reduction.

A description (:class:`MobileManipulator`) holds parameters only; ``Q``, ``C``, ``D``, ``B``
(eq. 13) and the reduced model ``Q*, C*, D*, B*, C_K*`` (eq. 14-15) are pure JAX functions
of it, jit- and vmap-able with the model passed as a pytree argument or closed over.
"""

from pathfollow.robot.description import MobileManipulator
from pathfollow.robot.dynamics import (
    coriolis_matrix,
    full_dynamics,
    gravity_vector,
    input_matrix,
    kinetic_energy,
    mass_matrix,
)
from pathfollow.robot.params import RobotParams
from pathfollow.robot.reduction import (
    G_f,
    ReducedDynamics,
    end_effector,
    forward_dynamics,
    jacobian_star,
    reduced_dynamics,
    reduced_mass_matrix,
)
from pathfollow.robot.reference_robot import (
    UnicycleRPR,
    UnicycleRPRClosedForm,
    UnicycleRPRParams,
    unicycle_rpr,
)
from pathfollow.robot.registry import ROBOT_MODELS, RobotEntry, make_robot, robot_entry
from pathfollow.robot.simulate import OpenLoopTrajectory, simulate_open_loop
from pathfollow.robot.urdf import to_urdf

__all__ = [
    "ROBOT_MODELS",
    "G_f",
    "MobileManipulator",
    "OpenLoopTrajectory",
    "ReducedDynamics",
    "RobotEntry",
    "RobotParams",
    "UnicycleRPR",
    "UnicycleRPRClosedForm",
    "UnicycleRPRParams",
    "coriolis_matrix",
    "end_effector",
    "forward_dynamics",
    "full_dynamics",
    "gravity_vector",
    "input_matrix",
    "jacobian_star",
    "kinetic_energy",
    "make_robot",
    "mass_matrix",
    "reduced_dynamics",
    "reduced_mass_matrix",
    "robot_entry",
    "simulate_open_loop",
    "to_urdf",
    "unicycle_rpr",
]
