"""
A path from control points, and whether it is fit to follow
===========================================================

Build the paper's path from its eight control points as a cubic and as a quartic
B-spline, ask :func:`~pathfollow.geometry.continuity.analyze_continuity` for the verdict,
and plot curvature and torsion with their one-sided limits at the knots: the cubic's
torsion jumps at every knot, the quartic's does not.
"""

import matplotlib.pyplot as plt
import numpy as np

import pathfollow

pathfollow.configure()  # float64 JAX on the CPU, before any pathfollow computation

from pathfollow import BSplinePath
from pathfollow.geometry.continuity import analyze_continuity, curvature_torsion

# The paper's control points (its §7), on u in [0, 20] with uniform simple knots.
points = [
    [1, 0, 1], [2, 0, 0], [2, 2, 0], [3, 3, 1],
    [4, 2, 0], [6, 0, 0], [5, 1, 1], [2, 0.5, 0.5],
]  # fmt: skip
paths = {k: BSplinePath.from_control_points(points, degree=k, domain=(0, 20)) for k in (3, 4)}

# %%
# The continuity report: one entry per distinct interior knot, and a one-line verdict.
for k, path in paths.items():
    report = analyze_continuity(path)
    print(f"degree {k}: knots {path.interior_knots[0].tolist()}")
    for knot in report.knots:
        jump = knot.jumps.torsion
        print(f"  u = {knot.value:g}: C{knot.continuity}, torsion jump {jump:.3g} 1/m")
    print(f"  verdict: {report.verdict}")

# %%
# Curvature and torsion along the path. At a knot the left limit (open circle) and the
# right limit (dot) are evaluated exactly, from the polynomial pieces on either side.
fig, axes = plt.subplots(2, 2, figsize=(10, 5.5), sharex=True, layout="constrained")
u = np.linspace(0, 20, 2001)
for col, (k, path) in enumerate(paths.items()):
    kappa, tau = curvature_torsion(path, u)
    axes[0, col].plot(u, kappa)
    axes[1, col].plot(u, tau, color="C3")
    knots = path.interior_knots[0]
    for row in range(2):
        ax = axes[row, col]
        for side, marker in (("left", "o"), ("right", ".")):
            limits = curvature_torsion(path, knots, side=side)[row]
            face = "none" if side == "left" else f"C{3 * row}"
            ax.plot(knots, limits, marker, color=f"C{3 * row}", mfc=face, ms=7)
        for knot in knots:
            ax.axvline(knot, color="grey", lw=0.6, ls=":")
    axes[0, col].set_title(f"degree {k}: C{k - 1} at the knots")
    axes[1, col].set_xlabel("path parameter u")
axes[0, 0].set_ylabel(r"curvature $\kappa$ [1/m]")
axes[1, 0].set_ylabel(r"torsion $\tau$ [1/m]")
plt.show()
