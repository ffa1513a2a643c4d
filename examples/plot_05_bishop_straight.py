"""
The Bishop frame on a path with a straight piece
================================================

Four collinear control points make a cubic B-spline straight over its first span. There
the curvature is zero and the Frenet frame, whose normal is the direction of
:math:`r' \\times r''`, is undefined: pathfollow refuses the path for ``frame = "frenet"``
before any simulation. The Bishop (rotation-minimizing) frame needs only the tangent's
rate of turn, so it is defined everywhere and turns smoothly out of the straight piece.
"""

import matplotlib.pyplot as plt
import numpy as np

import pathfollow

pathfollow.configure()  # float64 JAX on the CPU, before any pathfollow computation

from pathfollow import BSplinePath, GeometryError
from pathfollow.geometry import make_framed_path, sample_frames
from pathfollow.geometry.defects import check_frame, frenet_defects

points = [[0, 0, 1], [1, 0, 1], [2, 0, 1], [3, 0, 1], [4, 1, 1.2], [4.5, 2.5, 1.6], [4, 4, 2]]
path = BSplinePath.from_control_points(points, degree=3, domain=(0, 8))

# %%
# Where is the Frenet frame undefined? ``check_frame`` is what ``runner.prepare`` calls.
print("zero curvature from u =", [round(d.u, 6) for d in frenet_defects(path)])
try:
    check_frame(path, "frenet")
except GeometryError as exc:
    print("frenet:", exc)
check_frame(path, "bishop")  # no error
print("bishop: defined along the whole path")

# %%
# The Bishop frame :math:`S = [T\; N_1\; N_2]` along the path, and its rates
# :math:`(k_1, k_2)`, the curvature vector's components along :math:`N_1, N_2`: zero on the
# straight piece, continuous across the knots of this :math:`C^2` path.
framed = make_framed_path(path, "bishop")
u = np.linspace(*path.domain, 801)
frames = sample_frames(framed, u)
r, S, rates = frames["r"], frames["S"], frames["rates"]

fig = plt.figure(figsize=(11, 4.8), layout="constrained")
ax3d = fig.add_subplot(1, 2, 1, projection="3d")
ax3d.plot(*r.T, color="k", lw=1.5)
ax3d.plot(*np.asarray(points, float).T, "o--", color="grey", lw=0.8, ms=3)
every = slice(0, None, 40)
for axis, color, name in ((0, "tab:red", "T"), (1, "tab:green", "N1"), (2, "tab:blue", "N2")):
    ax3d.quiver(*r[every].T, *S[every, :, axis].T, length=0.35, color=color, label=name)
ax3d.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]", title="Bishop frame along the path")
ax3d.legend(loc="upper left")

ax = fig.add_subplot(1, 2, 2)
kappa = np.hypot(rates[:, 0], rates[:, 1])
ax.plot(u, rates[:, 0], label="$k_1$")
ax.plot(u, rates[:, 1], label="$k_2$")
ax.plot(u, kappa, "k:", label=r"$\kappa = \sqrt{k_1^2 + k_2^2}$")
for knot in path.interior_knots[0]:
    ax.axvline(knot, color="grey", lw=0.6, ls=":")
straight = u[kappa < 1e-9]  # where the curvature vanishes to rounding
ax.axvspan(straight.min(), straight.max(), color="0.9", label="straight piece")
ax.set(xlabel="path parameter u", ylabel="rate [1/m]", title="Bishop rates")
ax.legend()
plt.show()
