"""Helpers shared by the reliability tests: scenarios, a TOML writer, CLI runners.

The scenarios here are short (t_end = 0.05 s at 200 Hz) because every real run compiles
the closed loop first, which dominates the suite's time.
"""

from __future__ import annotations

import copy
import math
import os
import re
import signal
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pathfollow.cli import main

#: The paper's control polygon.
PAPER_POINTS = [
    [1.0, 0.0, 1.0],
    [2.0, 0.0, 0.0],
    [2.0, 2.0, 0.0],
    [3.0, 3.0, 1.0],
    [4.0, 2.0, 0.0],
    [6.0, 0.0, 0.0],
    [5.0, 1.0, 1.0],
    [2.0, 0.5, 0.5],
]

#: A valid, short 3D scenario (Frenet frame on the paper's path).
BASE: dict[str, Any] = {
    "name": "short",
    "path": {"control_points": PAPER_POINTS, "degree": 3, "domain": [0.0, 20.0]},
    "robot": {"model": "unicycle-rpr"},
    "reference": {"udot": 0.5, "approach": {"kind": "quintic", "duration": 5.0}},
    "controller": {"Kk": 50.0, "Kd": 500.0},
    "simulation": {"output_rate": 200.0, "t_end": 0.05},
}

#: Four collinear control points at the start: the first span is a straight segment.
STRAIGHT_3D = [
    [0.0, 0.0, 0.0],
    [1.0, 0.0, 0.0],
    [2.0, 0.0, 0.0],
    [3.0, 0.0, 0.0],
    [4.0, 1.0, 0.5],
    [5.0, 3.0, 1.0],
    [6.0, 4.0, 0.5],
]
STRAIGHT_2D = [p[:2] for p in STRAIGHT_3D]

#: The straight-segment path in 2D under the planar frame: valid, and run for real.
PLANAR_STRAIGHT: dict[str, Any] = {
    **copy.deepcopy(BASE),
    "name": "planar-straight",
    "path": {
        "control_points": STRAIGHT_2D,
        "degree": 3,
        "domain": [0.0, 10.0],
        "frame": "planar",
        "height": 0.5,
    },
}

DELETE = object()


def mutate(base: Mapping[str, Any], *changes: tuple[str, Any]) -> dict[str, Any]:
    """A deep copy of ``base`` with ``("a.b.c", value)`` changes (``DELETE`` removes)."""
    data = copy.deepcopy(dict(base))
    for dotted, value in changes:
        *parents, last = dotted.split(".")
        cur = data
        for p in parents:
            if not isinstance(cur.get(p), dict):
                cur[p] = {}
            cur = cur[p]
        if value is DELETE:
            cur.pop(last, None)
        else:
            cur[last] = value
    return data


def _toml_str(text: str) -> str:
    # TOML basic string: JSON's escapes would write non-BMP characters as surrogate pairs,
    # which TOML rejects; here only quotes, backslashes and control characters are escaped.
    out = []
    for ch in text:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return _toml_str(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return (
            "{"
            + ", ".join(f"{_toml_str(str(k))} = {_toml_value(v)}" for k, v in value.items())
            + "}"
        )
    raise TypeError(f"no TOML form for {value!r}")


def toml_dumps(data: Mapping[str, Any]) -> str:
    """A TOML document for ``data``: one ``key = value`` line per top-level key.

    Tables become inline tables; NaN and infinities use TOML's ``nan``/``inf``.
    """
    return "".join(f"{_toml_str(str(k))} = {_toml_value(v)}\n" for k, v in data.items())


def write_scenario(folder: Path, data: Mapping[str, Any], name: str = "scenario.toml") -> Path:
    """Write ``data`` as a TOML file in ``folder``; returns its path."""
    path = folder / name
    path.write_text(toml_dumps(data), encoding="utf-8")
    return path


def run_cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """``pathfollow ARGS`` in-process: ``(exit code, stdout, stderr)``."""
    with pytest.raises(SystemExit) as exc:
        main(args)
    out, err = capsys.readouterr()
    code = exc.value.code
    return (code if isinstance(code, int) else 1), out, err


def entry_point() -> list[str]:
    """The installed ``pathfollow`` console script (or the module, if not installed)."""
    script = Path(sys.executable).parent / "pathfollow"
    if script.exists():
        return [str(script)]
    return [sys.executable, "-c", "from pathfollow.cli import main; main()"]


def _default_sigint() -> None:
    # A shell without job control starts background jobs with SIGINT ignored, and children
    # inherit that: give the child Python's usual Ctrl-C behaviour whatever ran the tests.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def popen(args: list[str], cwd: Path | None = None) -> subprocess.Popen[str]:
    """Start a subprocess with pipes, default SIGINT and CPU-only JAX."""
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(
        args,
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )


#: A progress line of a run whose stderr is not a terminal (not an error line).
PROGRESS_LINE = re.compile(r"^\S.* \((continuous|digital, Ts = \S+ s)\): \S+ / \S+ s simulated$")


def assert_one_line_error(err: str, field: str | None = None) -> str:
    """stderr holds exactly one non-empty line besides progress lines, no traceback,
    naming ``field``."""
    lines = [ln for ln in err.splitlines() if ln.strip() and not PROGRESS_LINE.match(ln)]
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}:\n{err}"
    line = lines[0]
    assert "Traceback" not in err and "internal error" not in err, err
    if field is not None:
        assert field in line, f"{field!r} not named in: {line}"
    return line


def listing(folder: Path) -> dict[str, int]:
    """Every file under ``folder`` (relative path -> size)."""
    return {
        p.relative_to(folder).as_posix(): p.stat().st_size
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def synthetic_trajectory(n: int, marker: int, seed: int = 0) -> dict[str, np.ndarray]:
    """A trajectory with design.md's arrays; ``t[0] == marker`` identifies the version."""
    rng = np.random.default_rng(seed)
    shapes = {
        "q": (n, 6), "z": (n, 5), "controls": (n, 5), "z_ref": (n, 5), "zdot_ref": (n, 5),
        "d": (n, 3), "d_des": (n, 3), "path_param": (n,), "p": (n, 3), "r": (n, 3),
        "S": (n, 3, 3), "curvature": (n,), "torsion": (n,), "lyapunov_vdot": (n,),
        "lyapunov_target": (n,),
    }  # fmt: skip
    traj = {"t": marker + np.arange(n) / 200.0}
    for key, shape in shapes.items():
        traj[key] = rng.standard_normal(shape)
    return traj


def loop_version(marker: int, n: int) -> Any:
    """Version ``marker`` of the write-loop's results (a completed run, no figures)."""
    from types import SimpleNamespace

    from pathfollow.robot import unicycle_rpr
    from pathfollow.runner import RunResult

    summary = {"scenario": "loop", "completed": True, "marker": marker}
    # Writing needs only the model's labels from the setup (the CSV header).
    setup = SimpleNamespace(controller=SimpleNamespace(model=unicycle_rpr()))
    return RunResult(setup, synthetic_trajectory(n, marker), summary, None)  # type: ignore[arg-type]


def temp_files(folder: Path) -> list[Path]:
    """Temporary files (``.<name>.<random>.tmp``) anywhere under ``folder``."""
    return [p for p in folder.rglob(".*") if p.is_file() and ".tmp" in p.name]
