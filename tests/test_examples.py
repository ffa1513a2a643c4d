"""Every gallery example runs headless to the end and draws its figure.

``make docs`` executes the same scripts (sphinx-gallery); this keeps a broken example from
reaching the documentation build, and runs each one as a user would, in its own process.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("plot_*.py"))

#: A loaded 2-core CI machine compiles the batch example's vmapped loop in about a
#: minute; far beyond that something hangs.
TIME_LIMIT_S = 300

# Runs one example the way sphinx-gallery does (Agg backend, the script as __main__),
# then saves every figure it left open: the figures the gallery would show.
RUNNER = """
import runpy, sys
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
script, out = sys.argv[1], sys.argv[2]
runpy.run_path(script, run_name="__main__")
for number in plt.get_fignums():
    plt.figure(number).savefig(f"{out}/figure-{number}.png", dpi=60)
"""


def test_the_gallery_has_at_least_five_examples():
    assert len(EXAMPLES) >= 5, [p.name for p in EXAMPLES]
    for script in EXAMPLES:
        head = script.read_text(encoding="utf-8").split("\n", 3)
        # sphinx-gallery needs a docstring with a title underlined by "=".
        assert head[0] == '"""' and set(head[2]) == {"="}, script.name


# An example that runs processes at a wall-clock rate waits for a quiet machine, as the
# pair's own test does (marker realtime: make test runs those after the parallel suite).
_REALTIME_EXAMPLES = {"plot_07_ros_pair"}


@pytest.mark.slow
@pytest.mark.parametrize(
    "script",
    [
        pytest.param(p, marks=pytest.mark.realtime) if p.stem in _REALTIME_EXAMPLES else p
        for p in EXAMPLES
    ],
    ids=lambda p: p.stem,
)
def test_example_runs_headless_and_draws_its_figure(script: Path, tmp_path: Path):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    # The CLI's persistent compilation cache (pathfollow._jax.enable_compilation_cache's
    # default folder), through JAX's own environment variable: repeated test runs then
    # skip most of the XLA compilation, as a second run of an example would for a user.
    cache = os.environ.get("PATHFOLLOW_CACHE") or Path.home() / ".cache" / "pathfollow" / "jax"
    env.setdefault("JAX_COMPILATION_CACHE_DIR", str(cache))
    proc = subprocess.run(
        [sys.executable, "-c", RUNNER, str(script), str(tmp_path)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=TIME_LIMIT_S,
        check=False,
    )
    assert proc.returncode == 0, (
        f"{script.name} failed:\n{proc.stdout[-2000:]}{proc.stderr[-4000:]}"
    )
    figures = sorted(tmp_path.glob("figure-*.png"))
    assert figures, f"{script.name} drew no figure"
    assert all(f.stat().st_size > 10_000 for f in figures), "a figure is (nearly) empty"
