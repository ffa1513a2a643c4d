"""Reference pages generated from the code at build time, so they cannot drift from it.

Each ``*_markdown`` function returns one Markdown fragment; :func:`write_generated` writes
them into ``docs/_generated/`` (git-ignored), where the hand-written pages ``{include}``
them. Sphinx calls it through :func:`setup` when the builder starts; the tests call the
same functions, so what they check is what the site shows.

Generated here:

* the scenario reference, by walking the pydantic schema
  (:class:`pathfollow.scenario_spec.Scenario` and every model nested in it, found generically,
  so a new section appears without touching this file);
* the robot parameter tables, from each registered robot's parameter dataclass;
* the command-line reference, from the typer application's click commands;
* the results contract: ``trajectory.npz``/``.csv`` arrays and the run figures.

What the code does not say (a field's meaning when it has no ``description``, units,
shapes) is written here, in tables keyed by name; the tests fail when a key of the code
has no entry, or an entry no longer matches a key of the code.
"""

from __future__ import annotations

import dataclasses
import html
import math
import re
import types
import typing
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args, get_origin

import annotated_types
from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

GENERATED_DIR = "_generated"

# ---------------------------------------------------------------------------------------
# Scenario schema
# ---------------------------------------------------------------------------------------

#: Meaning and unit of every scenario key that has no ``Field(description=...)``, by
#: dotted name (``[]`` for the items of a list of tables, ``*`` for the values of a table
#: of tables). Markdown, MyST math allowed. A ``Field(description=...)`` or
#: ``json_schema_extra={"unit": ...}`` in the schema takes precedence.
FIELD_DOCS: dict[str, tuple[str, str]] = {
    "name": (
        "",
        "Name of the scenario; the default result folder is `results/<name>`. A file that "
        "sets none is named after its file name.",
    ),
    "description": ("", "Free text, shown by `pathfollow scenarios`."),
    "path.control_points": (
        "m",
        "Control points $P_0, \\dots, P_r$, each `[x, y]` (a planar path) or `[x, y, z]`; "
        "at least `degree + 1` of them. The only required key.",
    ),
    "path.degree": (
        "",
        "Polynomial degree $k$ of the B-spline (the paper's *order*). With simple interior "
        "knots the path is $C^{k-1}$: $k = 3$ gives $C^2$, $k = 4$ gives $C^3$.",
    ),
    "path.domain": (
        "",
        "Parameter interval $[a, b]$ of $u$: a clamped knot vector with uniformly spaced "
        "simple interior knots. With `knots` the domain follows from them (a `domain` given "
        "as well must agree).",
    ),
    "path.knots": (
        "",
        "An explicit knot vector instead of `domain`: non-decreasing, "
        "`len(control_points) + degree + 1` values, interior multiplicities at most "
        "`degree` (a knot of multiplicity $m$ leaves $C^{k-m}$ there).",
    ),
    "path.frame": (
        "",
        "The moving frame the controller works in: `frenet` (needs nonzero curvature "
        "everywhere; its torsion is continuous only on a $C^3$ path), `bishop` "
        "(rotation-minimizing: $C^2$ is enough and straight pieces are fine), `planar` "
        "(2D control points only; signed curvature, no flip at inflections).",
    ),
    "path.height": ("m", "Planar paths only: the height $z$ at which the 2D path lies."),
    "path.bishop_normal": (
        "",
        "Bishop frame only: the first normal $N_1$ at the start of the path (projected "
        "onto the plane normal to $T(a)$). Default: $e_z \\times T(a)$ normalised "
        "($e_x$ instead of $e_z$ when $T(a)$ is vertical).",
    ),
    "path.waypoints": (
        "m",
        "Waypoints `[x, y]` or `[x, y, z]` instead of `control_points`: the path is fitted "
        "to them when the scenario is loaded, over $u \\in [0, L]$, $L$ the length of their "
        "polyline (see [Paths from data](paths-from-data.md)). Default degree 5.",
    ),
    "path.waypoints_file": (
        "",
        "Waypoints from a file instead: a CSV table (header `x,y` or `x,y,z`, optionally "
        "`t`), an `.mcap`/`.db3` ROS 2 bag or a bag folder (with `topic`); relative to the "
        "scenario file. At most 20 MiB and 100 000 waypoints.",
    ),
    "path.topic": (
        "",
        "ROS 2 bags only: the topic, of `nav_msgs/msg/Path` (the last plan) or "
        "`geometry_msgs/msg/PoseStamped` (one waypoint a message).",
    ),
    "path.fit": (
        "",
        "`interpolate` (default: through every waypoint, scipy's `make_interp_spline`) or "
        "`smooth` (least squares: needs `smoothing` or `control_points_count`).",
    ),
    "path.smoothing": (
        "m",
        '`fit = "smooth"`: the RMS distance allowed between the waypoints and the path '
        "(scipy's `make_splprep` with $s = N\\,\\text{smoothing}^2$).",
    ),
    "path.control_points_count": (
        "",
        '`fit = "smooth"`: the number of control points instead (scipy\'s '
        "`make_lsq_spline`, interior knots at quantiles of the waypoints' parameters).",
    ),
    "path.parametrization": (
        "",
        "How the waypoints share $[0, L]$: `centripetal` (default, steps "
        "$\\lVert \\Delta P \\rVert^{1/2}$), `chord` ($\\lVert \\Delta P \\rVert$) or "
        "`uniform`.",
    ),
    "path.corner_radius": (
        "m",
        "The waypoints are the corners of a route of straight lines: each corner is "
        "rounded by an arc of this radius, exactly straight between them (use the planar "
        "or Bishop frame there). Not with `fit`.",
    ),
    "robot.model": (
        "",
        "The robot model, by its registry name (see [Robots](robots.md)): `unicycle-rpr` "
        "(the reference robot), `tiago`, `ur5-on-base`, or `urdf` for your own URDF.",
    ),
    "robot.base": (
        "SI",
        "URDF robots only (`tiago`, `ur5-on-base`, `urdf`): the differential-drive platform "
        "and gravity, e.g. `{ mass = 40.0, mount_z = 0.45 }`. For a URDF with its own base "
        "(wheel joints) only `gravity` may be set. Names and defaults on the "
        "[Robots](robots.md) page.",
    ),
    "robot.effort_limits": (
        "N m, N",
        "Actuator effort limits, one per input in $u$ (`inf` for an unlimited one), or "
        "`\"urdf\"` for a URDF robot's own `<limit effort>`. The plant's inputs saturate "
        "there; `summary.json` reports the time each spent saturated and the largest "
        "demand. Not set: ideal actuators (a URDF robot's limits are then reported, not "
        "enforced).",
    ),
    "robot.urdf": (
        "",
        'With `model = "urdf"`: the URDF file, relative to the scenario file. An arm on a '
        "differential-drive base: the URDF has the base (two wheel joints named `*wheel*right*` "
        "and `*wheel*left*`, its root link on the floor under the axle midpoint) or is an arm "
        "only, mounted on the platform of `[robot.base]`.",
    ),
    "robot.end_effector": (
        "",
        'With `model = "urdf"`: the link whose origin is the guidance point $p(q)$.',
    ),
    "robot.actuated": (
        "",
        'With `model = "urdf"`: the joints that are coordinates of $q$ (in the URDF\'s '
        "order whatever the order here). Not set: every movable joint but the wheels.",
    ),
    "robot.locked": (
        "m, rad",
        'With `model = "urdf"`: values of the movable joints that are not actuated, e.g. '
        "`{ head_1_joint = 0.3 }`; the others are locked at 0.",
    ),
    "robot.wheels": (
        "",
        'With `model = "urdf"`: the drive wheels\' joints `[right, left]`, when their names '
        "do not say it.",
    ),
    "robot.armature": (
        "kg m^2, kg",
        "URDF robots (`tiago`, `tiago-geared`, `ur5-on-base`, `urdf`): the rotor inertia "
        "reflected through each joint's gearbox, $N^2 I_{rotor}$, by joint name, e.g. "
        "`{ arm_7_joint = 0.03, wheel_right_joint = 6e-3 }` (kg for a prismatic joint). It "
        "adds to $Q^*$ on that joint's velocity and to MuJoCo's `joint.armature`; actuated "
        "joints and drive wheels only, finite and $\\geq 0$. Not set: none (`tiago-geared`: "
        "its assumed values, which this overrides joint by joint; [Robots](robots.md)).",
    ),
    "robot.params": (
        "SI",
        "Overrides of the model's parameters by name, e.g. `{ link3_mass = 2.0 }`; every "
        "other parameter keeps its default. The names, units and defaults are tabled on the "
        "[Robots](robots.md) page; an unknown name is an error.",
    ),
    "robot.q0": (
        "m, rad",
        "Initial generalized coordinates $q$; for `unicycle-rpr` "
        "$(x, y, \\theta, q_1, q_2, q_3)$ in m, m, rad, rad, m, rad. The default is the "
        "paper's initial state $(0, 0, \\pi/2, \\pi/4, 1, \\pi/2)$.",
    ),
    "robot.z0": (
        "rad/s, m/s",
        "Initial auxiliary velocities $z$; for `unicycle-rpr` "
        "$(\\omega_R, \\omega_L, \\dot q_1, \\dot q_2, \\dot q_3)$. Not set: all zero.",
    ),
    "reference.udot": (
        "1/s",
        "Rate $\\dot u$ at which the frame origin $r(u)$ moves along the path (after the "
        "soft start, `reference.udot_ramp`); $u(0) = a$ and the run ends when $u$ reaches "
        "$b$, at $t = (b - a)/\\dot u + T_r / 2$. Not set: 0.5, unless `speed` is given; "
        "giving both is an error.",
    ),
    "reference.speed": (
        "m/s",
        "Speed $v$ of the frame origin along the path, instead of `udot`: "
        "$\\dot u = v(t) / \\lVert r'(u) \\rVert$, so that $r(u(t))$ moves at $v$ metres "
        "per second however the spline is parametrized; $v(t)$ rises to `speed` over the "
        "soft start `udot_ramp`. The run ends at $t = L / v + T_r / 2$ ($L$ the path's arc "
        "length). Not set: the path moves at `udot`.",
    ),
    "reference.udot_ramp": (
        "s",
        "Soft start $T_r$: $\\dot u$ (or, with `speed`, the speed along the path) rises "
        "from 0 to `udot` (or `speed`) over $T_r$ along the quintic "
        "blend (zero rate, acceleration and jerk at $t = 0$), and the law's null-space term "
        "with it, so that $z_{ref}(0) = 0$ for a robot at rest and the torques start at "
        "what holds it. 0 is the paper's step (its scenarios set 0). Default 2 s.",
    ),
    "reference.offset": (
        "m",
        "Desired position $d_d$ of the end effector in the path frame after the approach "
        "(components along the frame's axes $T$, $N$, $B$ or $T$, $N_1$, $N_2$).",
    ),
    "reference.approach.kind": (
        "",
        "How $d_d(t)$ moves from $d(0)$, where the robot starts, to `offset`: `quintic` "
        "blends over `duration` with $\\sigma(x) = 10x^3 - 15x^4 + 6x^5$ (zero velocity and "
        "acceleration at both ends); `exponential` decays with time constant `duration`.",
    ),
    "reference.approach.duration": (
        "s",
        "Quintic: the blend time $T_a$. Exponential: the time constant (the approach counts "
        "as over after 5 of them).",
    ),
    "controller.Kk": (
        "1/s",
        "Kinematic gain $K_k$ (eq. 26): one number for $K_k = k_k I$, or 3 diagonal values, "
        "one per path-frame axis. With $z = z_{ref}$ the path error decays as "
        "$\\dot e_d = -K_k e_d$.",
    ),
    "controller.Kd": (
        "N m s",
        "Dynamic gain $K_d$ (eq. 27): one number, or one diagonal value per velocity in $z$ "
        "(5 for `unicycle-rpr`; N s/m for the prismatic joint). It sets the stiffness of "
        "the loop and the digital sample-time bound $2\\lambda_{min}(Q^*)/k_d$.",
    ),
    "controller.zdot_ref": (
        "",
        "How $\\dot z_{ref}$ is obtained by a digital controller: `exact` (the total time "
        "derivative of eq. 26 by automatic differentiation) or `backward-difference` "
        "($(z_{ref}(t_k) - z_{ref}(t_{k-1}))/T_s$, as a real sampled controller would). The "
        "continuous controller always uses `exact`.",
    ),
    "controller.sample_time": (
        "s",
        "$T_s$: 0 for the continuous controller; $> 0$ for a digital controller whose torques "
        "are held constant over each sample (zero-order hold). Stable only for roughly "
        "$T_s < 2\\lambda_{min}(Q^*)/k_d$ (about 0.3 ms for the paper's gains); at most "
        "`1 / simulation.output_rate`. `pathfollow run` refuses a $T_s$ above the bound at "
        "$q_0$ before it compiles (`pathfollow robot SCENARIO` prints it).",
    ),
    "controller.allow_unstable_sample_time": (
        "",
        "`true`: run a digital controller whose `sample_time` exceeds "
        "$2\\lambda_{min}(Q^*(q_0))/k_d$ anyway, with a warning (it diverges; "
        "`paper-k4-digital` shows it). `false` (default): such a run is an error before it "
        "compiles.",
    ),
    "controller.damping": (
        "",
        "Damping $\\mu$ of the pseudo-inverse in eq. 26: 0 is the Moore–Penrose "
        "$L^T (L L^T)^{-1}$ of the paper; $\\mu > 0$ gives damped least squares "
        "$L^T (L L^T + \\mu^2 I)^{-1}$, which trades path accuracy for bounded velocities "
        "near singular poses.",
    ),
    "controller.weights": (
        "",
        "A weight $w_i > 0$ per velocity in $z$: the law takes the weighted pseudo-inverse "
        "$W^{-1} L^T (L W^{-1} L^T)^{-1}$, $W = \\mathrm{diag}(w)$, so a larger weight makes "
        "that joint move less (the path constraint $L z = v$ still holds exactly). Not set: "
        "all 1 (the paper).",
    ),
    "controller.nullspace": (
        "",
        "A secondary objective $H(q)$ descended in the law's null space: "
        "$z_{ref} = L^\\#_W v + (I - L^\\#_W L) \\zeta$, "
        "$\\zeta = -k W^{-1} G_f^T \\nabla H$. The path is followed as before; the arm's "
        "free motion goes downhill in $H$.",
    ),
    "controller.nullspace.gain": ("1/s", "$k$, the rate of the null-space descent."),
    "controller.governor": (
        "",
        "A torque-aware path speed (needs `robot.effort_limits`): the path advances at "
        "$\\dot u = s\\,\\dot u_{nom}(t)$ and the speed factor's rate $\\dot s$ is chosen at "
        "each instant so that the law's torque, exactly affine in $\\dot s$ "
        "($u = u_0 + \\dot s\\, u_s$), stays within `margin` of every limit; otherwise $s$ "
        "recovers towards 1. The run lasts until the end of the path (at most twice the "
        "nominal duration, or `simulation.t_end`). The continuous controller integrates $s$ "
        "with the loop; there Frenet paths must be C3 at the knots (C2 for Bishop/planar): "
        "the knot crossings move in time. A digital controller (`sample_time > 0`, "
        '`zdot_ref = "exact"`; also on MuJoCo) carries $s$ from sample to sample: each '
        "sample chooses $\\dot s$ for the torque it holds, and $s$ follows the exact "
        "exponential of that rate's relaxation, $1 - (1 - s)e^{-a t}$ or $s e^{-a t}$ with "
        "$0 \\le a \\le \\mathrm{brake}$, so it stays in $[0, 1]$ at any sample time.",
    ),
    "controller.governor.margin": (
        "",
        "Fraction of each effort limit the governor keeps the demanded torque within.",
    ),
    "controller.governor.recover": (
        "1/s",
        "Rate at which $s$ returns to 1 when the limits allow: $\\dot s = "
        "\\mathrm{recover}\\,(1 - s)$, clipped into the admissible interval.",
    ),
    "controller.governor.brake": (
        "1/s",
        "Braking rate $\\dot s = -\\mathrm{brake}\\, s$ where no $\\dot s$ keeps every "
        "torque within its limit; also bounds $\\dot s$ to $[-\\mathrm{brake}\\, s, "
        "\\mathrm{brake}\\,(1 - s)]$ so $s$ stays in $[0, 1]$.",
    ),
    "controller.speed_profile": (
        "",
        "A path speed planned before the run (needs `controller.governor` and the "
        "`profile` extra, toppra): time-optimal path parametrization (TOPP-RA) of the "
        "motion the kinematic law plans ($z = z_{ref}$, $e_d = 0$) on the controller's "
        "model, keeping every torque within `margin` of its limit and the rate at most the "
        "nominal one. The run follows it as $\\dot u = s\\,\\sigma(t)\\,P(u)$, the "
        "governor's $s$ handling what the plan cannot foresee.",
    ),
    "controller.speed_profile.margin": (
        "",
        "Fraction of each effort limit the planned motion's torque is kept within "
        "(below the governor's, so that it has room to act).",
    ),
    "controller.speed_profile.points": (
        "",
        "Grid intervals of the plan along the path's domain.",
    ),
    "controller.nullspace.posture": (
        "m, rad",
        "Preferred arm joint values $q^{pref}$ (one per arm joint): "
        "$H \\mathrel{+}= \\tfrac12 \\sum_i c_i (q_i - q_i^{pref})^2$.",
    ),
    "controller.nullspace.posture_weights": (
        "",
        "$c_i \\ge 0$ per arm joint (0: that joint is free). Not set: all 1.",
    ),
    "controller.nullspace.joint_limits": (
        "",
        "Weight $c_l$ of $\\frac{c_l}{2n} \\sum_i ((q_i - \\bar q_i)/(q_i^{max} - "
        "q_i^{min}))^2$ over the arm joints with finite limits (a URDF robot's).",
    ),
    "controller.nullspace.manipulability": (
        "",
        "Weight $c_m$ of $-c_m \\log \\det(J_m J_m^T)$, $J_m = \\partial p / \\partial q_m$ "
        "the arm's own Jacobian: it grows without bound at the arm's singular poses (the "
        "reference robot's stretched pose).",
    ),
    "simulation.output_rate": (
        "Hz",
        "Samples per second saved in `trajectory.npz` (and the grid of every figure).",
    ),
    "simulation.rtol": ("", "Relative tolerance of the adaptive solver (continuous controller)."),
    "simulation.atol": ("", "Absolute tolerance of the adaptive solver (continuous controller)."),
    "simulation.solver": (
        "",
        "The method of the continuous controller. `kencarp5-linear` (the default): "
        "Kennedy & Carpenter's 5th-order IMEX method, implicit only in the stiff "
        "velocity-error part, which is linear, so each implicit stage is one direct "
        "linear solve. `kencarp5/4/3`: diffrax's IMEX methods (chord iterations on the "
        "stage Jacobian; `kencarp5` gives the same results to its iteration tolerance, "
        "2-3x slower). `kvaerno5/4/3` (fully "
        "implicit), `tsit5`, `dopri8` (explicit, for comparison: limited by stability).",
    ),
    "simulation.max_steps": (
        "",
        "Step budget of the solver per segment (at most $10^7$); exhausting it fails the run.",
    ),
    "simulation.max_samples": (
        "",
        "Digital controller only: the most controller samples $t_{end}/T_s$ a run may take "
        "(default $10^8$, days of work); more is an error before the run starts, so that a "
        "mistyped `controller.sample_time` cannot start a run of days. Raise it deliberately.",
    ),
    "simulation.velocity_error_weight": (
        "",
        "Continuous controller with a `[plant]` that is not the model: the weight of the "
        "velocity error $e_z$ in the step-size controller's error norm (1: like every other "
        "component). There $e_z$ settles at a steady value instead of decaying, and an $e_z$ "
        "error reaches the path only divided by $K_k$; the default $10^{-3}$ keeps the "
        "trajectory within ~$10^{-8}$ of a tight reference at half the steps.",
    ),
    "simulation.t_end": (
        "s",
        "Duration of the run. Not set: the time the frame origin needs to cross the whole "
        "domain, $(b - a)/\\dot u$. Shorter runs are handy for experiments.",
    ),
    "simulation.plant_step": (
        "s",
        "Digital controller only: the fixed RK4 step with which the robot is integrated "
        "between two controller samples.",
    ),
    "simulation.max_path_error": (
        "m",
        "A run counts as diverged (and stops, keeping its partial trajectory) when "
        "$\\lVert d - d_d \\rVert$ exceeds this, or the state stops being finite.",
    ),
    # The plant when it is not the controller's model (see the method page, "Plant and
    # model"), and what else a robustness study perturbs.
    "plant.kind": (
        "",
        '`"model"`: the reduced model, integrated with the loop. `"mujoco"`: that robot '
        "built in MuJoCo (needs `pip install 'pathfollow[mujoco]'` and a digital "
        "controller): a free-floating base on two hinge wheels that roll on a floor "
        "through friction and frictionless casters, the arm's bodies with the model's "
        "inertials, stepped `controller.sample_time / plant.timestep` times per sample. "
        "The run also runs the reduced model at the same sample time and compares.",
    ),
    "plant.timestep": (
        "s",
        "MuJoCo's step; it must divide `controller.sample_time`, with at most 10 000 MuJoCo "
        "steps per controller sample and 5e6 in the run (the plant keeps a record per "
        "step), checked when the scenario is read.",
    ),
    "plant.integrator": (
        "",
        "MuJoCo's integrator: `implicitfast` (default), `RK4`, `Euler`, `implicit`.",
    ),
    "plant.friction": (
        "",
        "Wheel-floor friction `[sliding, torsional, rolling]` (default `[1, 0, 0]`); "
        "torsional or rolling > 0 raise the contact dimension to 4 or 6. Sliding must be "
        "> 0: the wheels drive through it.",
    ),
    "plant.solref": (
        "s, -",
        "MuJoCo's contact softness `[time constant, damping ratio]` (default `[0.005, 1]`), "
        "both > 0, or MuJoCo's direct `[-stiffness, -damping]`, both <= 0 (the first < 0).",
    ),
    "plant.solimp": (
        "",
        "MuJoCo's contact impedance `[dmin, dmax, width, midpoint, power]` (default "
        "`[0.9, 0.95, 0.001, 0.5, 2]`): dmin, dmax and midpoint in (0, 1), width > 0, "
        "power >= 1.",
    ),
    "plant.cone": ("", "Friction cone: `elliptic` (default) or `pyramidal`."),
    "plant.noslip_iterations": ("", "MuJoCo's no-slip post-solve iterations (default 0: off)."),
    "plant.wheel_contact": (
        "",
        '`"point"` (default): a sphere of the wheel radius touches the floor under the '
        'axle; `"cylinder"`: the drawn cylinder collides (two contacts per tread: turning '
        "scrubs).",
    ),
    "plant.wheel_width": ("m", "Width of the wheel cylinders (default 0.03)."),
    "plant.wheel_inertia": (
        "kg m^2",
        "Spin inertia of a wheel where the model has none (default 1e-4).",
    ),
    "plant.wheel_mass": (
        "kg",
        "Mass of each wheel body, taken out of the platform's (default 0.1).",
    ),
    "plant.caster_radius": ("m", "Radius of the caster spheres (default 0.03)."),
    "plant.caster_x": (
        "m",
        "Caster positions ahead of the axle midpoint (default `[0.25, -0.25]`).",
    ),
    "plant.caster_y": ("m", "Their lateral positions, one per caster (default all 0)."),
    "plant.model": ("", "The simulated robot's model (registry name). Not set: `robot.model`."),
    "plant.params": (
        "SI",
        "The plant's parameters: `[robot.params]` (when the plant is the same model), then "
        "these overrides. The controller keeps the model of `[robot]`.",
    ),
    "plant.payload.mass": (
        "kg",
        "A point mass carried at the guidance point that the controller's model does not know.",
    ),
    "plant.payload.at": ("", "Where the payload sits."),
    "disturbances.seed": (
        "",
        "Seed of the measurement noise: the same seed draws the same noise, bit for bit.",
    ),
    "disturbances.noise_q": (
        "m, rad",
        "Standard deviation of the Gaussian noise on the $q$ a digital controller measures: "
        "one number, or one per coordinate.",
    ),
    "disturbances.noise_z": (
        "rad/s, m/s",
        "Standard deviation of the Gaussian noise on the measured $z$: one number, or one per "
        "velocity.",
    ),
    "disturbances.delay_samples": (
        "",
        "Computation delay of a digital controller: the torque computed at sample $k$ is "
        "applied from sample $k$ + `delay_samples` on.",
    ),
    "disturbances.force[].value": (
        "N, N m",
        "A generalized force on the plant, one value per coordinate of $q$ (N for $x$, $y$ "
        "and the prismatic joint, N m for the angles).",
    ),
    "disturbances.force[].start": ("s", "When the force starts acting."),
    "disturbances.force[].duration": (
        "s",
        "How long it acts. Not set: until the end of the run.",
    ),
}


@dataclass(frozen=True)
class SchemaField:
    """One key of the scenario schema, as the reference table shows it."""

    key: str  # dotted documentation key, e.g. "path.degree", "items[].kind"
    display: str  # as shown: "path.degree", "items[i].kind"
    type_text: str
    default_text: str
    unit: str
    description: str | None
    has_table: bool  # its type holds a nested model (documented in its own section)


@dataclass(frozen=True)
class SchemaSection:
    """One table of the schema: the top level, ``[path]``, ``[reference.approach]``, ..."""

    key: str  # "" for the top level
    heading: str
    model: type[BaseModel]
    fields: tuple[SchemaField, ...]


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    """Every pydantic model class inside an annotation, in order, without repeats."""
    found: list[type[BaseModel]] = []

    def walk(a: Any) -> None:
        if isinstance(a, type) and issubclass(a, BaseModel):
            if a not in found:
                found.append(a)
            return
        for arg in get_args(a):
            walk(arg)

    walk(annotation)
    return found


def _container_suffix(annotation: Any) -> str:
    """``[]`` when the models sit in a list (array of tables), ``.*`` in a dict."""
    origin = get_origin(annotation)
    if origin is typing.Annotated:
        return _container_suffix(get_args(annotation)[0])
    if origin in (typing.Union, types.UnionType):
        for arg in get_args(annotation):
            if _models_in(arg):
                return _container_suffix(arg)
        return ""
    if origin in (list, tuple, set, frozenset):
        return "[]"
    if origin is dict:
        return ".*"
    return ""


def _bound_text(meta: Any) -> str | None:
    pairs = (
        (annotated_types.Gt, "gt", "> "),
        (annotated_types.Ge, "ge", "≥ "),
        (annotated_types.Lt, "lt", "< "),
        (annotated_types.Le, "le", "≤ "),
    )
    for cls, attr, sign in pairs:
        if isinstance(meta, cls):
            return f"{sign}{getattr(meta, attr):g}"
    return None


def _constraints(metadata: list[Any] | tuple[Any, ...]) -> list[str]:
    out: list[str] = []
    for meta in metadata:
        if isinstance(meta, FieldInfo):
            out += _constraints(meta.metadata)
            continue
        text = _bound_text(meta)
        if text:
            out.append(text)
        elif isinstance(meta, annotated_types.MinLen):
            out.append(f"at least {meta.min_length} values")
        elif isinstance(meta, annotated_types.MaxLen):
            out.append(f"at most {meta.max_length} values")
    return out


def type_text(annotation: Any, metadata: list[Any] | tuple[Any, ...] = ()) -> str:
    """A reader's description of a field's type: ``number (> 0)``, ``one of `a`, `b```."""
    base = _type_core(annotation)
    bounds = _constraints(metadata)
    return f"{base} ({', '.join(bounds)})" if bounds else base


def _type_core(a: Any) -> str:
    origin = get_origin(a)
    args = get_args(a)
    if origin is typing.Annotated:
        inner = _type_core(args[0])
        bounds = _constraints(args[1:])
        return f"{inner} ({', '.join(bounds)})" if bounds else inner
    if origin in (typing.Union, types.UnionType):
        parts = [_type_core(x) for x in args if x is not type(None)]
        text = " or ".join(dict.fromkeys(parts))
        return text + (", optional" if type(None) in args else "")
    if origin is Literal:
        return "one of " + ", ".join(f"`{v}`" if isinstance(v, str) else f"`{v!r}`" for v in args)
    if origin is list or origin is set or origin is frozenset:
        return f"list of {_type_core(args[0])}" if args else "list"
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"list of {_type_core(args[0])}"
        parts = [_type_core(x) for x in args]
        if len(set(parts)) == 1:
            return f"{len(parts)} × {parts[0]}"
        return "[" + ", ".join(parts) + "]"
    if origin is dict:
        return f"table of {_type_core(args[1])}" if len(args) == 2 else "table"
    if isinstance(a, type) and issubclass(a, BaseModel):
        return "table"
    names = {float: "number", int: "integer", str: "string", bool: "boolean"}
    if a in names:
        return names[a]
    if a is Any:
        return "any"
    return getattr(a, "__name__", str(a))


def _value_text(value: Any) -> str:
    if isinstance(value, BaseModel):
        return "(table)"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}" if math.isfinite(value) else str(value)
    if isinstance(value, int):
        return f"{value:_}".replace("_", " ") if abs(value) >= 10_000 else str(value)
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value_text(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_value_text(v)}" for k, v in value.items()) + "}"
    return str(value)


def _default_text(info: FieldInfo) -> str:
    if info.default_factory is not None:
        try:
            value = info.default_factory()  # type: ignore[call-arg]
        except TypeError:
            return "(computed)"
    elif info.default is PydanticUndefined:
        return "**required**"
    else:
        value = info.default
    if value is None:
        return "not set"
    return f"`{_value_text(value)}`"


def _doc_key(prefix: str, name: str) -> str:
    if not prefix:
        return name
    return f"{prefix}{name}" if prefix.endswith(("[].", ".*.")) else f"{prefix}.{name}"


def _display(key: str) -> str:
    return key.replace("[]", "[i]").replace(".*.", ".<key>.")


def _first_paragraph(doc: str | None) -> str:
    if not doc:
        return ""
    return " ".join(doc.strip().split("\n\n")[0].split())


def _rst_literals_to_md(text: str) -> str:
    """``x`` (reST literal) to `x` (Markdown code)."""
    return re.sub(r"``([^`]+)``", r"`\1`", text)


def _field_description(key: str, info: FieldInfo, models: list[type[BaseModel]]) -> str | None:
    if info.description:
        return md_escape(info.description)
    if key in FIELD_DOCS:
        return FIELD_DOCS[key][1]
    if models:
        # A table: its model's docstring says what it is.
        text = "; ".join(_rst_literals_to_md(_first_paragraph(m.__doc__)) for m in models)
        return text or None
    return None


def _field_unit(key: str, info: FieldInfo) -> str:
    extra = info.json_schema_extra
    if isinstance(extra, dict) and extra.get("unit"):
        return str(extra["unit"])
    return FIELD_DOCS.get(key, ("", ""))[0]


def schema_sections(root: type[BaseModel] | None = None) -> list[SchemaSection]:
    """The schema as sections, depth first: the top level, then each nested table."""
    if root is None:
        from pathfollow.scenario_spec import Scenario

        root = Scenario
    sections: list[SchemaSection] = []
    seen: set[tuple[str, type]] = set()

    def visit(model: type[BaseModel], prefix: str, heading: str) -> None:
        if (prefix, model) in seen:
            return
        seen.add((prefix, model))
        fields: list[SchemaField] = []
        nested: list[tuple[type[BaseModel], str, str]] = []
        for name, info in model.model_fields.items():
            key = _doc_key(prefix, name)
            models = _models_in(info.annotation)
            fields.append(
                SchemaField(
                    key=key,
                    display=_display(key),
                    type_text=type_text(info.annotation, info.metadata),
                    default_text=_default_text(info),
                    unit=_field_unit(key, info),
                    description=_field_description(key, info, models),
                    has_table=bool(models),
                )
            )
            suffix = _container_suffix(info.annotation)
            for sub in models:
                sub_prefix = key + ("[]." if suffix == "[]" else ".*." if suffix == ".*" else "")
                shown = _display(key)
                head = f"[[{shown}]]" if suffix == "[]" else f"[{shown}]"
                if len(models) > 1:
                    head += f" ({sub.__name__})"
                nested.append((sub, sub_prefix if suffix else key, head))
        sections.append(SchemaSection(prefix, heading, model, tuple(fields)))
        for sub, sub_prefix, head in nested:
            visit(sub, sub_prefix, head)

    visit(root, "", "Top level")
    return sections


def schema_fields(root: type[BaseModel] | None = None) -> Iterator[SchemaField]:
    """Every key of the schema (the tests check each has a description)."""
    for section in schema_sections(root):
        yield from section.fields


def md_escape(text: str) -> str:
    """Plain text for a Markdown table cell: punctuation that Markdown or MyST would read."""
    text = html.escape(text, quote=False)
    return re.sub(r"([\\`*_\[\]|$])", r"\\\1", " ".join(text.split()))


def _cell(text: str) -> str:
    # Markdown written here may hold "|" only inside math or code; a table cell needs it
    # escaped everywhere.
    return text.replace("|", "\\|").replace("\n", " ")


def scenario_reference_markdown(root: type[BaseModel] | None = None) -> str:
    """The scenario reference: one table per schema section."""
    lines: list[str] = []
    for section in schema_sections(root):
        lines += ["", f"### `{section.heading}`" if section.key else f"### {section.heading}", ""]
        intro = (
            _rst_literals_to_md(_first_paragraph(section.model.__doc__))
            if section.key
            else "The keys outside any table, and the tables themselves."
        )
        if intro:
            lines += [intro, ""]
        lines += [
            "| key | type | default | unit | meaning |",
            "|---|---|---|---|---|",
        ]
        for f in section.fields:
            desc = f.description or "**(no description)**"
            if f.has_table:
                desc += " See below."
            lines.append(
                f"| `{f.display}` | {_cell(f.type_text)} | {_cell(f.default_text)} | "
                f"{_cell(f.unit)} | {_cell(desc)} |"
            )
    return "\n".join(lines).lstrip() + "\n"


# ---------------------------------------------------------------------------------------
# Robots
# ---------------------------------------------------------------------------------------

_RULES = {"positive": "> 0", "nonnegative": "≥ 0", "finite": "any finite value"}
# A summary's pointer to the robots page says nothing on that page itself.
_SELF_POINTER = re.compile(r",? ?docs/[\w-]+[.]md")


def robot_params_markdown() -> str:
    """Per registered robot: its parameters with default, unit, meaning and validity."""
    from pathfollow.robot.registry import ROBOT_MODELS

    lines: list[str] = []
    shown: dict[type, str] = {}
    for name, entry in ROBOT_MODELS.items():
        summary = md_escape(_SELF_POINTER.sub("", entry.summary))
        if entry.params_type in shown:
            lines += [
                f"### `{name}`",
                "",
                f"{summary}. Parameters (`[robot.{entry.params_key}]` keys): as "
                f"`{shown[entry.params_type]}`.",
                "",
            ]
            continue
        shown[entry.params_type] = name
        lines += [
            f"### `{name}`",
            "",
            f"{summary}. "
            f"Parameters (`[robot.{entry.params_key}]` keys) of "
            f"`{entry.params_type.__module__}.{entry.params_type.__qualname__}`:",
            "",
            "| name | default | unit | meaning | valid |",
            "|---|---:|---|---|---|",
        ]
        defaults = entry.params_type()
        for f in dataclasses.fields(entry.params_type):
            meta = f.metadata
            value = getattr(defaults, f.name)
            lines.append(
                f"| `{f.name}` | {value:g} | {md_escape(meta.get('unit', ''))} | "
                f"{md_escape(meta.get('meaning', ''))} | "
                f"{_RULES.get(meta.get('rule', 'finite'), meta.get('rule', ''))} |"
            )
        lines.append("")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------


def cli_reference_markdown() -> str:
    """Every command of the ``pathfollow`` typer app: usage, help, arguments and options."""
    import typer.main

    from pathfollow.cli import app

    root = typer.main.get_command(app)
    root_ctx = root.context_class(root, info_name="pathfollow")
    lines: list[str] = []
    for name, command in root.commands.items():
        if getattr(command, "hidden", False):
            continue
        ctx = command.context_class(command, info_name=name, parent=root_ctx)
        usage = " ".join(command.get_usage(ctx).split()).removeprefix("Usage: ")
        lines += [
            f"## `pathfollow {name}`",
            "",
            md_escape(command.help or ""),
            "",
            "```text",
            usage,
            "```",
            "",
        ]
        rows = []
        for param in command.get_params(ctx):
            record = param.get_help_record(ctx)
            if record is None or param.name == "help":
                continue
            opts, help_text = record
            kind = "argument" if param.param_type_name == "argument" else "option"
            rows.append(f"| `{opts}` | {kind} | {md_escape(help_text)} |")
        if rows:
            lines += ["| argument or option | kind | meaning |", "|---|---|---|", *rows, ""]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------
# Results
# ---------------------------------------------------------------------------------------

#: ``trajectory.npz`` arrays: shape, unit when ``sim.io.csv_columns`` has none, meaning.
#: ``N`` samples; ``n_q``, ``n_z`` are the robot's sizes (6 and 5 for ``unicycle-rpr``).
TRAJECTORY_DOCS: dict[str, tuple[str, str, str]] = {
    "t": ("(N,)", "s", "Sample times, `1 / simulation.output_rate` apart."),
    "q": ("(N, n_q)", "", "Generalized coordinates $q$."),
    "z": ("(N, n_z)", "", "Auxiliary velocities $z$ (wheel speeds, joint rates)."),
    "controls": ("(N, n_z)", "", "Inputs $u$ of eq. 27: wheel torques, joint torques/force."),
    "z_ref": ("(N, n_z)", "", "Reference velocities $z_{ref}$ of the kinematic law (eq. 26)."),
    "zdot_ref": (
        "(N, n_z)",
        "rad/s², m/s²",
        "$\\dot z_{ref}$ as the controller used it (exact, or the backward difference).",
    ),
    "d": ("(N, 3)", "m", "End effector in the path frame, $d = S^T (p - r)$ (eq. 16)."),
    "d_des": ("(N, 3)", "m", "Desired $d_d(t)$: the approach, then `reference.offset`."),
    "path_param": ("(N,)", "", "Path parameter $u(t)$ of the frame origin."),
    "speed_factor": (
        "(N,)",
        "",
        "The speed governor's factor $s(t) \\in [0, 1]$: the path advances at "
        "$\\dot u = s\\,\\dot u_{nom}(t)$. All 1 without `controller.governor`.",
    ),
    "controls_demanded": (
        "(N, n_z)",
        "",
        "Only with `robot.effort_limits`: the law's torques (eq. 27) before the actuators "
        "saturate; `controls` is what they delivered, $\\mathrm{clip}(u, -u_{max}, u_{max})$.",
    ),
    "p": ("(N, 3)", "m", "End effector (guidance point) in the world frame."),
    "r": ("(N, 3)", "m", "Frame origin $r(u)$ on the path."),
    "S": (
        "(N, 3, 3)",
        "–",
        "The frame's rotation $S(u)$, columns $T$, $N$, $B$ (or $N_1$, $N_2$).",
    ),
    "curvature": (
        "(N,)",
        "1/m",
        "Frenet: $\\kappa$; planar: signed $\\kappa$; Bishop: the rate $k_1$.",
    ),
    "torsion": ("(N,)", "1/m", "Frenet: $\\tau$; planar: 0; Bishop: the rate $k_2$."),
    "lyapunov_vdot": (
        "(N,)",
        "W",
        "$\\dot V$ of $V = \\tfrac12 e_z^T Q^* e_z$ (eq. 30), from the plant's equation of "
        "motion, not from the identity it checks.",
    ),
    "lyapunov_target": ("(N,)", "W", "$-e_z^T K_d e_z$, what $\\dot V$ must equal (eq. 31)."),
    "lyapunov_floor": (
        "(N,)",
        "W",
        "Rounding bound of `lyapunov_vdot`: where the target is below it, float64 cannot "
        "resolve the identity.",
    ),
}

#: The run figures, by file name.
FIGURE_DOCS: dict[str, str] = {
    "speed.png": (
        "Governed runs only (`controller.governor`): (a) the speed factor $s$, (b) the path "
        "parameter against the run without governor (arrival times, lag), (c) the demanded "
        "inputs relative to their limits, with the governor's margin."
    ),
    "path-3d.png": "Desired path and the end effector's path in 3D, knots marked "
    "(the paper's Fig. 5a, 10a).",
    "frames.png": "The moving frame drawn along the path (Fig. 5b, 10b).",
    "curvature-torsion.png": "Curvature and torsion (or the Bishop rates) along the run "
    "(Fig. 8, 11).",
    "reference.png": "$d_d$ and $z_{ref}$ (Fig. 6, 13).",
    "errors.png": "Path error $e_d$ and velocity error $e_z$, log scale, with the first "
    "second in linear scale (Fig. 7, 14).",
    "controls.png": "The five inputs; off-scale peaks are written in the panel (Fig. 9, 15).",
    "controls-knots.png": "The inputs zoomed at each knot crossing (Fig. 9b).",
}


def _unit_cell(units: tuple[str, ...]) -> str:
    return ", ".join(dict.fromkeys(u.strip() for u in units))


def trajectory_markdown() -> str:
    """The arrays of ``trajectory.npz`` (and which are columns of ``trajectory.csv``)."""
    from pathfollow.robot.reference_robot import LABELS
    from pathfollow.runner import LIMITED_KEYS, TRAJECTORY_KEYS
    from pathfollow.sim.io import csv_columns

    # The robot's columns are named by its model; the page shows the reference robot's.
    columns = csv_columns(LABELS)

    lines = [
        "| array | shape | unit | in `trajectory.csv` as | meaning |",
        "|---|---|---|---|---|",
    ]
    for key in (*TRAJECTORY_KEYS, *LIMITED_KEYS):
        shape, unit, meaning = TRAJECTORY_DOCS.get(key, ("?", "", "**(no description)**"))
        csv = columns.get(key)
        if csv is not None:
            unit = _unit_cell(csv[0])
            comps = csv[1]
            cols = ", ".join(f"`{key}_{c}`" if c else f"`{key}`" for c in comps)
        else:
            cols = "–"
        lines.append(f"| `{key}` | {shape} | {_cell(unit)} | {cols} | {_cell(meaning)} |")
    return "\n".join(lines) + "\n"


def figures_markdown() -> str:
    """The figures ``pathfollow run`` writes into ``figures/``."""
    from pathfollow.viz.run_figures import GOVERNED_FIGURE_NAMES, RUN_FIGURE_NAMES

    lines = ["| file | what it shows |", "|---|---|"]
    for name in (*RUN_FIGURE_NAMES, *GOVERNED_FIGURE_NAMES):
        lines.append(
            f"| `figures/{name}` | {_cell(FIGURE_DOCS.get(name, '**(no description)**'))} |"
        )
    lines.append(
        "| `figures/robot-snapshots.png` | The robot drawn at five instants along the path "
        "(Fig. 12). |"
    )
    return "\n".join(lines) + "\n"


def geometry_csv_markdown() -> str:
    """The columns of ``pathfollow path``'s ``geometry.csv``."""
    from pathfollow.cli.path_cmd import CSV_COLUMNS

    return ", ".join(f"`{c}`" for c in CSV_COLUMNS)


# ---------------------------------------------------------------------------------------
# Sphinx
# ---------------------------------------------------------------------------------------

#: File name in ``_generated/`` -> the function producing it.
GENERATORS = {
    "scenario-reference.md": scenario_reference_markdown,
    "robot-params.md": robot_params_markdown,
    "cli-reference.md": cli_reference_markdown,
    "trajectory-arrays.md": trajectory_markdown,
    "run-figures.md": figures_markdown,
    "geometry-columns.md": geometry_csv_markdown,
}


def write_generated(docs_dir: Path) -> list[Path]:
    """Write every generated fragment into ``docs_dir/_generated`` (unchanged files kept).

    Keeping unchanged files untouched keeps Sphinx's incremental build incremental.
    """
    out = docs_dir / GENERATED_DIR
    out.mkdir(exist_ok=True)
    written = []
    for name, make in GENERATORS.items():
        target = out / name
        text = make()
        if not target.exists() or target.read_text(encoding="utf-8") != text:
            target.write_text(text, encoding="utf-8")
        written.append(target)
    return written


def missing_descriptions() -> list[str]:
    """Keys of the code that the generated pages would show without a description."""
    from pathfollow.runner import LIMITED_KEYS, TRAJECTORY_KEYS
    from pathfollow.viz.run_figures import GOVERNED_FIGURE_NAMES, RUN_FIGURE_NAMES

    missing = [f"scenario key {f.key}" for f in schema_fields() if not f.description]
    missing += [
        f"trajectory array {k}"
        for k in (*TRAJECTORY_KEYS, *LIMITED_KEYS)
        if k not in TRAJECTORY_DOCS
    ]
    missing += [
        f"figure {n}" for n in (*RUN_FIGURE_NAMES, *GOVERNED_FIGURE_NAMES) if n not in FIGURE_DOCS
    ]
    return missing


def _on_builder_inited(app: Any) -> None:
    from sphinx.util import logging

    logger = logging.getLogger(__name__)
    write_generated(Path(app.srcdir))
    # Under -W these warnings fail the build: a new key needs its meaning written down.
    for what in missing_descriptions():
        logger.warning(
            "pathfollow_docs: %s has no description (docs/_ext/pathfollow_docs.py)", what
        )


def setup(app: Any) -> dict[str, Any]:
    app.connect("builder-inited", _on_builder_inited)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
