"""Whole-process timings: the console command as a user starts it, `make demo`, `make test`.

Each sample is a new process (``pathfollow run ...`` through the installed console
script), timed from launch to exit, so it includes the interpreter, the imports, the
set-up, loading or building the compiled programs, the run, the outputs and the result
files. The compilation cache is a fresh temporary folder per benchmark, so "cold" means
the first run ever and "cached" the runs after it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SCENARIO = ROOT / "src" / "pathfollow" / "scenarios" / "paper-k4.toml"
CACHED_REPEATS = 3


def _console_script() -> list[str]:
    script = Path(sys.executable).with_name("pathfollow")
    if script.is_file():
        return [str(script)]
    return [sys.executable, "-c", "from pathfollow.cli import main; main()"]


def scenario_text(t_end: float | None, new_structure: bool = False) -> str:
    """paper-k4's TOML, optionally cut to ``t_end`` or changed to a structure no program
    has been built for (Bishop frame, degree 5, 30 s: a user's own path)."""
    text = SCENARIO.read_text(encoding="utf-8")
    name = "bench-bishop-k5" if new_structure else "bench-paper-k4"
    text = text.replace('name = "paper-k4"', f'name = "{name}"')
    if new_structure:
        text = text.replace("degree = 4", "degree = 5").replace('"frenet"', '"bishop"')
        t_end = 30.0 if t_end is None else t_end
    if t_end is not None:
        text = text.replace("[simulation]\n", f"[simulation]\nt_end = {t_end}\n")
    return text


def run_once(scenario: Path, cache: Path, out: Path, timeout: float) -> tuple[float, int, str]:
    """``pathfollow run SCENARIO --no-figures --no-animation``: wall s, exit code, last line."""
    cmd = [*_console_script(), "run", str(scenario), "--no-figures", "--no-animation",
           "--out", str(out)]  # fmt: skip
    env = {**os.environ, "PATHFOLLOW_CACHE": str(cache)}
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return time.perf_counter() - t0, -1, f"timeout after {timeout:.0f} s"
    wall = time.perf_counter() - t0
    tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or [""]
    return wall, proc.returncode, tail[0]


def bench_cli(entry: Callable[..., dict], timeout: Callable[[], float], quick: bool):
    """cli_paper_k4_cold, cli_paper_k4_cached and cli_new_structure_cold."""
    t_end = 2.0 if quick else None
    work = Path(tempfile.mkdtemp(prefix="pathfollow-bench-cli-"))
    out: dict[str, dict[str, Any]] = {}
    try:
        cache = work / "cache"
        paper = work / "paper-k4.toml"
        paper.write_text(scenario_text(t_end), encoding="utf-8")
        new = work / "bishop-k5.toml"
        new.write_text(scenario_text(2.0 if quick else None, new_structure=True), encoding="utf-8")
        horizon = "t_end 2 s (--quick)" if quick else "the 40 s run"
        wall, code, tail = run_once(paper, cache, work / "run0", timeout())
        ok = code == 0
        note = f"one process, empty compilation cache, {horizon}; exit {code}"
        out["cli_paper_k4_cold"] = entry(
            "cli_paper_k4_cold", [wall] if ok else [], note if ok else f"{note}: {tail}", {},
            status="ok" if ok else f"exit {code}",
        )  # fmt: skip
        samples: list[float] = []
        codes = []
        for i in range(1 if quick else CACHED_REPEATS):
            if not ok:
                break
            w, c, tail = run_once(paper, cache, work / f"run{i + 1}", timeout())
            codes.append(c)
            if c == 0:
                samples.append(w)
        note = (
            f"{len(samples)} processes after the cold one, same cache, {horizon}; "
            f"pathfollow's stored programs (jax.export) and XLA's compilation cache both hit"
        )
        status = "ok" if samples else "not run: the cold run failed"
        out["cli_paper_k4_cached"] = entry(
            "cli_paper_k4_cached", samples, note, {"exit_codes": codes}, status=status
        )
        w, c, tail = run_once(new, cache, work / "new", timeout())
        note = (
            "Bishop frame, degree 5, 30 s" + (" (2 s, --quick)" if quick else "")
            + ": a structure with no stored program (cache filled by paper-k4 only); "
            f"one process; exit {c}"
        )  # fmt: skip
        out["cli_new_structure_cold"] = entry(
            "cli_new_structure_cold", [w] if c == 0 else [], note if c == 0 else f"{note}: {tail}",
            {}, status="ok" if c == 0 else f"exit {c}",
        )  # fmt: skip
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return out


def bench_make(target: str, entry: Callable[..., dict], name: str) -> dict[str, dict[str, Any]]:
    """``make demo`` (into a temporary folder, empty compilation cache, the installed venv)
    or ``make test`` in a fresh clone (its own venv, everything installed from the package
    registries): one sample, minutes of both cores."""
    work = Path(tempfile.mkdtemp(prefix=f"pathfollow-bench-make-{target}-"))
    try:
        env = {**os.environ, "PATHFOLLOW_CACHE": str(work / "cache")}
        if target == "test":
            clone = work / "clone"
            subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
            cmd, cwd, what = ["make", "test"], clone, "a fresh clone (git clone), install included"
        else:
            out = work / "paper"
            cmd = [*_console_script(), "paper", "--out", str(out)]
            cwd, what = ROOT, "pathfollow paper (make demo's command) after install"
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        # The whole output is kept: a failing test suite must be readable afterwards.
        log = Path(tempfile.gettempdir()) / f"pathfollow-bench-make-{target}.log"
        log.write_text(f"{proc.stdout}\n--- stderr ---\n{proc.stderr}", encoding="utf-8")
        lines = [ln for ln in proc.stdout.strip().splitlines() if ln.strip()]
        tail = [*lines[-2:], f"output in {log}"]
        note = f"{what}, empty compilation cache; exit {proc.returncode}; {' | '.join(tail)}"
        ok = proc.returncode == 0
        return {name: entry(name, [wall] if ok else [], note, {},
                            status="ok" if ok else f"exit {proc.returncode}")}  # fmt: skip
    finally:
        shutil.rmtree(work, ignore_errors=True)
