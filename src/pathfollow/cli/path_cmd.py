"""``pathfollow path``: the geometry report of a path alone (docs/cli.md).

Writes ``geometry.csv``, ``knots.json`` and figures of the path, its frame, its curvature
and torsion; prints a short summary with the continuity verdict. Every input is validated
(one-line errors naming the field, exit 2) before the output folder is created.
"""

from __future__ import annotations

import difflib
import io
import math
import re
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from pathfollow.cli._app import app
from pathfollow.errors import InputError, not_found_error
from pathfollow.geometry.arclength import ArcLength
from pathfollow.geometry.bishop import initial_normal
from pathfollow.geometry.bspline import BSplinePath
from pathfollow.geometry.continuity import ContinuityReport, analyze_continuity, curvature_torsion
from pathfollow.geometry.defects import check_frame, frenet_defects
from pathfollow.geometry.frames import FRAME_KINDS, make_framed_path, sample_frames
from pathfollow.geometry.waypoints import WAYPOINT_KEYS, WaypointFit, fit_path, has_waypoints
from pathfollow.sim.io import write_text_atomic

FIGURE_CHOICES: tuple[str, ...] = ("orders",)
_FRAME_COLUMNS = tuple(f"{axis}{c}" for axis in "TNB" for c in "xyz")
CSV_COLUMNS: tuple[str, ...] = (
    "u",
    "s",
    "x",
    "y",
    "z",
    "speed",
    "curvature",
    "torsion",
    *_FRAME_COLUMNS,
)

# The paper's path (docs/paper-study.md).
_PAPER_POINTS = [
    [1.0, 0.0, 1.0],
    [2.0, 0.0, 0.0],
    [2.0, 2.0, 0.0],
    [3.0, 3.0, 1.0],
    [4.0, 2.0, 0.0],
    [6.0, 0.0, 0.0],
    [5.0, 1.0, 1.0],
    [2.0, 0.5, 0.5],
]
_BUILTIN_PATHS: dict[str, dict[str, Any]] = {
    f"paper-k{k}": {
        "control_points": _PAPER_POINTS,
        "degree": k,
        "domain": [0.0, 20.0],
        "frame": "frenet",
    }
    for k in (3, 4)
}
_TOP_KEYS = ("name", "description", "path", "robot", "reference", "controller", "simulation")
_PATH_KEYS = (
    "control_points", "degree", "domain", "knots", "frame", "height", "bishop_normal", "weights",
)  # fmt: skip
_PATH_KEYS += WAYPOINT_KEYS


@dataclass(frozen=True)
class _PathSpec:
    """What ``pathfollow path`` needs of a scenario; ``None`` means not given."""

    name: str
    control_points: Any = None
    degree: Any = None
    domain: Any = None
    knots: Any = None
    frame: Any = None
    height: Any = None
    bishop_normal: Any = None
    weights: Any = None
    waypoints: Any = None
    waypoints_file: Any = None
    topic: Any = None
    fit: Any = None
    smoothing: Any = None
    control_points_count: Any = None
    parametrization: Any = None
    corner_radius: Any = None
    #: Folder of the scenario file: a relative waypoints_file lies there.
    base: Any = None


def _unknown_key(field: str, key: str, valid: tuple[str, ...]) -> InputError:
    near = difflib.get_close_matches(key, valid, n=1)
    hint = f"did you mean '{near[0]}'?" if near else f"valid keys: {', '.join(valid)}"
    return InputError(f"{field}{key}", f"unknown key; {hint}")


def _load_path_spec(scenario: str) -> _PathSpec:
    """The ``[path]`` table of a built-in scenario or a TOML file.

    A stand-in for the project's scenario loader, kept in this one function so it can be
    swapped for it: it knows the built-in ``paper-k3``/``paper-k4`` paths and reads a TOML
    file's ``[path]`` table, rejecting unknown keys with the nearest valid one.

    Raises
    ------
    InputError
        Unknown scenario, unreadable file, invalid TOML, unknown or missing keys.
    """
    if scenario in _BUILTIN_PATHS:
        return _PathSpec(name=scenario, **_BUILTIN_PATHS[scenario])
    from pathfollow.scenario import builtin_names

    file = Path(scenario)
    if scenario in builtin_names():
        from importlib import resources

        file = Path(str(resources.files("pathfollow") / "scenarios" / f"{scenario}.toml"))
    if not file.is_file():
        raise not_found_error("scenario", "scenario", scenario, list(_BUILTIN_PATHS))
    try:
        data = tomllib.loads(file.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("scenario", f"cannot read '{scenario}': {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError("scenario", f"'{scenario}' is not valid TOML: {exc}") from None
    for key in data:
        if key not in _TOP_KEYS:
            raise _unknown_key("", key, _TOP_KEYS)
    table = data.get("path")
    if not isinstance(table, dict):
        raise InputError("path", f"'{scenario}' needs a [path] table with control_points")
    for key in table:
        if key not in _PATH_KEYS:
            raise _unknown_key("path.", key, _PATH_KEYS)
    if "control_points" not in table and not has_waypoints(table):
        raise InputError("path", "needs one of control_points, waypoints or waypoints_file")
    name = data.get("name", file.stem)
    if not isinstance(name, str) or not name.strip() or "/" in name or "\\" in name:
        raise InputError("name", f"must be a plain, non-empty name, got {name!r}")
    return _PathSpec(name=name, base=file.parent, **table)


def _numbers(text: str, field: str) -> list[float]:
    tokens = [t for t in re.split(r"[,\s]+", text.strip()) if t]
    if not tokens:
        raise InputError(field, f"no numbers in {text!r}")
    out = []
    for tok in tokens:
        try:
            out.append(float(tok))
        except ValueError:
            raise InputError(field, f"{tok!r} is not a number (in {text!r})") from None
    return out


def parse_points(text: str) -> list[list[float]]:
    """Control points from ``"x,y,z; x,y,z; ..."`` (2 or 3 coordinates, all alike).

    Raises
    ------
    InputError
        ``--points``: unparsable, non-finite, or points of different dimensions.
    """
    parts = [p.strip() for p in text.strip().rstrip(";").split(";")]
    if not text.strip() or any(not p for p in parts):
        raise InputError(
            "--points", f"expected points separated by ';' like \"1,0,1; 2,0,0\", got {text!r}"
        )
    points = []
    for i, part in enumerate(parts):
        coords = _numbers(part, "--points")
        if not all(math.isfinite(c) for c in coords):
            raise InputError("--points", f"point {i} ({part!r}) has a non-finite coordinate")
        points.append(coords)
    dims = [len(p) for p in points]
    if dims[0] not in (2, 3):
        raise InputError("--points", f"points need 2 or 3 coordinates; point 0 has {dims[0]}")
    for i, n in enumerate(dims):
        if n != dims[0]:
            raise InputError(
                "--points",
                f"all points need the same number of coordinates: point 0 has {dims[0]}, "
                f"point {i} ({parts[i]!r}) has {n}",
            )
    return points


def _build(spec: _PathSpec) -> tuple[BSplinePath, str, WaypointFit | None]:
    """The path, its frame kind and, from waypoints, the fit (all validation happens here)."""
    table = {key: getattr(spec, key) for key in _PATH_KEYS}
    fitted = fit_path(table, spec.base) if has_waypoints(table) else None
    if fitted is not None:
        path = fitted.path
    else:
        path = BSplinePath.from_control_points(
            spec.control_points,
            degree=3 if spec.degree is None else spec.degree,
            domain=(0.0, 1.0) if spec.domain is None else spec.domain,
            knots=spec.knots,
            height=0.0 if spec.height is None else spec.height,
            weights=spec.weights,
        )
        if spec.knots is not None and spec.domain is not None:
            dom = np.asarray(spec.domain, dtype=float)
            if dom.shape != (2,) or not np.allclose(dom, path.domain, rtol=0, atol=0):
                raise InputError(
                    "path.domain",
                    f"{list(np.ravel(dom))} does not match the knots' domain "
                    f"[{path.domain[0]:g}, {path.domain[1]:g}]; give one of them",
                )
    kind = spec.frame if spec.frame is not None else ("planar" if path.dim == 2 else "frenet")
    if kind not in FRAME_KINDS:
        raise InputError("path.frame", f"must be one of {', '.join(FRAME_KINDS)}; got {kind!r}")
    check_frame(path, kind)
    if kind == "bishop":
        # A bad normal is an input error: found here, before anything is written.
        initial_normal(path, spec.bishop_normal)
    return path, kind, fitted


#: Rows of geometry.csv at most (~0.5 GB in memory, ~0.3 GB of text).
MAX_GEOMETRY_SAMPLES = 2_000_000


def geometry_table(
    path: BSplinePath, kind: str, samples: int, normal: Any = None
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The columns of ``geometry.csv`` at ``samples`` equally spaced u, and the frames.

    ``curvature`` and ``torsion`` are the curve's (eq. 3; signed curvature and 0 for a
    planar path, NaN torsion where the curvature vanishes), for the Bishop frame its rates
    ``k1, k2`` instead (docs/method.md); T, N, B are the columns of the chosen frame's S
    (Bishop: T, N1, N2), returned also as S, shape (samples, 3, 3).
    """
    u = np.linspace(*path.domain, samples)
    framed = (
        make_framed_path(path, kind, normal) if kind == "bishop" else make_framed_path(path, kind)
    )
    fr = sample_frames(framed, u)
    if kind == "bishop":
        kappa, tau = fr["rates"][:, 0], fr["rates"][:, 1]
    else:
        kappa, tau = curvature_torsion(path, u)
    cols = {
        "u": u,
        "s": ArcLength(path)(u),
        **dict(zip("xyz", path.evaluate(u, embed=True).T, strict=True)),
        "speed": np.linalg.norm(path.evaluate(u, 1), axis=-1),
        "curvature": kappa,
        "torsion": tau,
    }
    for j, axis in enumerate("TNB"):
        for i, c in enumerate("xyz"):
            cols[f"{axis}{c}"] = fr["S"][:, i, j]
    return cols, fr["S"]


def _csv_text(cols: dict[str, np.ndarray], header: str) -> str:
    buf = io.StringIO()
    data = np.column_stack([cols[c] for c in CSV_COLUMNS]) + 0.0  # no "-0" in the file
    np.savetxt(buf, data, fmt="%.15g", delimiter=",", header=header, comments="")
    return buf.getvalue()


def _summary(
    console: Console,
    name: str,
    path: BSplinePath,
    kind: str,
    length: float,
    report: ContinuityReport,
    notes: list[str],
    out: Path,
    written: list[str],
) -> None:
    a, b = path.domain
    console.print(
        f"[bold]{name}[/bold]: degree {path.degree}, {len(path.control_points)} control points "
        f"({path.dim}D), u in [{a:g}, {b:g}], length {length:.6g} m, frame {kind}"
    )
    if report.knots:
        table = Table(box=None, pad_edge=False, header_style="bold")
        for col in ("knot u", "mult.", "class", "|Δr''|", "|Δr'''|", "|Δκ|", "|Δτ|"):
            table.add_column(col, justify="right")
        for kn in report.knots:
            j = kn.jumps
            tau = "undefined" if j.torsion is None else f"{j.torsion:.3g}"
            table.add_row(
                f"{kn.value:g}",
                str(kn.multiplicity),
                f"C{kn.continuity}",
                f"{j.d2:.3g}",
                f"{j.d3:.3g}",
                f"{j.curvature:.3g}",
                tau,
            )
        console.print(table)
    style = "green" if report.fit else "yellow"
    console.print(f"[{style}]{report.verdict}[/{style}]")
    for note in notes:
        console.print(note)
    console.print(f"wrote {out}/: {', '.join(written)}")


@app.command("path")
def path_command(
    scenario: Annotated[
        str | None,
        typer.Argument(help="A built-in scenario (paper-k3, paper-k4) or a TOML file."),
    ] = None,
    points: Annotated[
        str | None,
        typer.Option("--points", help='Control points instead of a scenario: "x,y,z; x,y,z; ..."'),
    ] = None,
    degree: Annotated[
        int | None, typer.Option("--degree", help="Degree k of the B-spline.")
    ] = None,
    domain: Annotated[
        tuple[float, float] | None,
        typer.Option("--domain", help="Parameter domain A B (uniform simple interior knots)."),
    ] = None,
    knots: Annotated[
        str | None, typer.Option("--knots", help='Full knot vector, "0,0,0,0,4,...".')
    ] = None,
    frame: Annotated[str | None, typer.Option("--frame", help="frenet | planar | bishop.")] = None,
    samples: Annotated[
        int, typer.Option("--samples", help="Rows of geometry.csv (equally spaced u).")
    ] = 2001,
    out: Annotated[
        Path | None, typer.Option("--out", help="Output folder [default: results/<name>/geometry].")
    ] = None,
    figure: Annotated[
        list[str] | None,
        typer.Option("--figure", help="Extra figure: 'orders' (the paper's Fig. 3)."),
    ] = None,
) -> None:
    """Geometry report of a path: arc length, frame, curvature, torsion, knot continuity."""
    # Everything is validated before anything is written.
    if scenario is not None and points is not None:
        raise InputError("--points", "give either a SCENARIO or --points, not both")
    if scenario is None and points is None:
        raise InputError(
            "scenario", "give a SCENARIO (paper-k3, paper-k4 or a TOML file) or --points"
        )
    extra = list(figure or [])
    for f in extra:
        if f not in FIGURE_CHOICES:
            near = difflib.get_close_matches(f, FIGURE_CHOICES, n=1)
            hint = f"; did you mean '{near[0]}'?" if near else ""
            raise InputError("--figure", f"unknown figure {f!r} (choices: orders){hint}")
    if samples < 2:
        raise InputError("--samples", f"must be >= 2, got {samples}")
    if samples > MAX_GEOMETRY_SAMPLES:
        # About 30 doubles a row plus the frames: 10^9 rows would need over 100 GB.
        raise InputError(
            "--samples",
            f"must be <= {MAX_GEOMETRY_SAMPLES:,} (rows of geometry.csv), got {samples:,}",
        )
    if domain is not None and knots is not None:
        raise InputError("--domain", "give either --domain or --knots, not both")
    if points is not None:
        spec = _PathSpec(name="points", control_points=parse_points(points))
    else:
        spec = _load_path_spec(scenario)  # type: ignore[arg-type]
    overrides: dict[str, Any] = {}
    if degree is not None:
        overrides["degree"] = degree
    if domain is not None:
        overrides.update(domain=list(domain), knots=None)
    if knots is not None:
        overrides.update(knots=_numbers(knots.replace(";", ","), "--knots"), domain=None)
    if frame is not None:
        if frame not in FRAME_KINDS:
            near = difflib.get_close_matches(frame, FRAME_KINDS, n=1)
            hint = f"; did you mean '{near[0]}'?" if near else ""
            raise InputError("--frame", f"must be one of {', '.join(FRAME_KINDS)}{hint}")
        overrides["frame"] = frame
    spec = replace(spec, **overrides)
    path, kind, fitted = _build(spec)
    out_dir = Path("results") / spec.name / "geometry" if out is None else out
    from pathfollow.cli.run_cmd import check_out_dir

    check_out_dir(out_dir)

    arc = ArcLength(path)
    report = analyze_continuity(path)
    cols, frames = geometry_table(path, kind, samples, spec.bishop_normal)
    notes = [] if fitted is None else fitted.describe()
    if kind != "frenet" and not (fitted is not None and fitted.straight):
        zero = [d.u for d in frenet_defects(path) if not math.isnan(d.ratio)]
        if zero:
            where = ", ".join(f"{u:.6g}" for u in zero[:5]) + (" ..." if len(zero) > 5 else "")
            notes.append(f"zero curvature (the Frenet frame would be undefined) at u = {where}")
    if kind == "bishop":
        rates_note = " (Bishop frame: curvature = k1, torsion = k2, kappa N = k1 N1 + k2 N2)"
    elif path.dim == 2:
        rates_note = " (signed curvature, torsion 0: planar path)"
    else:
        rates_note = ""
    units = (
        f"# pathfollow path '{spec.name}': degree {path.degree}, frame {kind}. Units: u [-], "
        "s x y z [m], speed = |dr/du| [m per unit u], curvature torsion [1/m]"
        + rates_note
        + ", T N B unit vectors (columns of the frame"
        + ("; Bishop: N = N1, B = N2" if kind == "bishop" else "")
        + ")"
    )

    from pathfollow.viz.path_figures import (
        ORDERS_POLYGON,
        curvature_torsion_figure,
        frames_figure,
        orders_figure,
        path_figure,
    )

    fig_dir = out_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    write_text_atomic(
        out_dir / "geometry.csv", _csv_text(cols, units + "\n" + ",".join(CSV_COLUMNS))
    )
    write_text_atomic(out_dir / "knots.json", report.to_json())
    written = ["geometry.csv", "knots.json"]
    path_figure(path, fig_dir / "path.png", waypoints=None if fitted is None else fitted.waypoints)
    frames_figure(path, cols["u"], frames, fig_dir / "frames.png", kind=kind)
    curvature_torsion_figure(path, fig_dir / "curvature-torsion.png", report=report)
    written += ["figures/path.png", "figures/frames.png", "figures/curvature-torsion.png"]
    if "orders" in extra:
        own = path.dim == 2 and len(path.control_points) >= 6
        orders_figure(
            fig_dir / "bspline-orders.png", path.control_points if own else ORDERS_POLYGON
        )
        written.append("figures/bspline-orders.png")
        notes.append(
            "bspline-orders.png: degrees 2-5 on "
            + ("this path's control polygon" if own else "the built-in 9-point polygon")
        )
    _summary(
        Console(highlight=False), spec.name, path, kind, arc.length, report, notes, out_dir, written
    )
