"""Package structure: no import cycles, and importing pathfollow leaves JAX alone.

The import graph is read from the source with :mod:`ast` (nothing is imported), so a
cycle hidden behind a function-level import, which Python tolerates until the day the
import order changes, is found as well.
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import pathfollow

PACKAGE_DIR = Path(pathfollow.__file__).resolve().parent


def module_files(root: Path = PACKAGE_DIR) -> dict[str, Path]:
    """Dotted module name -> source file, for every module of the package."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _imported(
    node: ast.Import | ast.ImportFrom, name: str, is_pkg: bool, modules: set[str]
) -> set[str]:
    """The package's modules one import statement in module ``name`` runs."""
    if isinstance(node, ast.Import):
        targets = [alias.name for alias in node.names]
    else:
        if node.level:
            # Relative to the module's package (a package's __init__ is its own package).
            base = name.split(".") if is_pkg else name.split(".")[:-1]
            base = base[: len(base) - (node.level - 1)]
            source = ".".join(base + ([node.module] if node.module else []))
        else:
            source = node.module or ""
        # ``from pkg import name`` imports the submodule pkg.name when there is one; any
        # other name comes from pkg's __init__.
        subs = [f"{source}.{a.name}" for a in node.names if f"{source}.{a.name}" in modules]
        targets = subs if len(subs) == len(node.names) else [*subs, source]
    found = set()
    for target in targets:
        # ``import a.b.c`` where only ``a.b`` is ours (or ``c`` is an attribute): the
        # deepest module of the package that the dotted name reaches.
        while target and target not in modules:
            target = target.rpartition(".")[0]
        if target:
            found.add(target)
    return found


def import_graph(files: dict[str, Path] | None = None) -> dict[str, set[str]]:
    """Module -> the package modules it imports anywhere (top level or inside functions).

    Importing ``a.b.c`` also runs the ``__init__`` of ``a`` and ``a.b``; those implicit
    edges are left out, as every import tool does: Python finds the parents already in
    ``sys.modules`` and they never make a cycle fail.
    """
    files = files or module_files()
    modules = set(files)
    graph: dict[str, set[str]] = {}
    for name, path in files.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        is_pkg = path.name == "__init__.py"
        edges: set[str] = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import | ast.ImportFrom):
                edges |= _imported(node, name, is_pkg, modules)
        edges.discard(name)
        graph[name] = edges
    return graph


def cycle_components(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def strongconnect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                strongconnect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                components.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strongconnect(v)
    return sorted(components)


def shortest_cycle(graph: dict[str, set[str]], comp: list[str]) -> list[str]:
    """A shortest cycle through the first module of ``comp`` (breadth-first)."""
    start, members = comp[0], set(comp)
    parent: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & members):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(parent[path[-1]])
                    return [*reversed(path), start]
                if w not in parent:
                    parent[w] = v
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"no cycle in the component {comp}")  # Tarjan guarantees one


def describe_cycles(graph: dict[str, set[str]]) -> str:
    """One line per component: a shortest cycle, then every module caught in it."""
    lines = []
    for comp in cycle_components(graph):
        cycle = " -> ".join(shortest_cycle(graph, comp))
        lines.append(f"  {cycle}   (component: {', '.join(comp)})")
    return "\n".join(lines)


def test_graph_sees_every_kind_of_import(tmp_path: Path) -> None:
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    sources = {
        "__init__.py": "from pkg.a import A\n",
        "a.py": "A = 1\ndef f():\n    from . import b\n",
        "b.py": "from .sub import c\nimport pkg.sub.d as d\n",
        "sub/__init__.py": "from ..a import A\n",
        "sub/c.py": "from pkg import a, b\n",
        "sub/d.py": "from pkg import A\n",
    }
    for rel, text in sources.items():
        (pkg / rel).write_text(text)
    graph = import_graph(module_files(pkg))
    assert graph == {
        "pkg": {"pkg.a"},
        "pkg.a": {"pkg.b"},
        "pkg.b": {"pkg.sub.c", "pkg.sub.d"},
        "pkg.sub": {"pkg.a"},
        "pkg.sub.c": {"pkg.a", "pkg.b"},
        "pkg.sub.d": {"pkg"},
    }
    comps = cycle_components(graph)
    assert comps == [["pkg", "pkg.a", "pkg.b", "pkg.sub.c", "pkg.sub.d"]]
    assert shortest_cycle(graph, comps[0]) == ["pkg", "pkg.a", "pkg.b", "pkg.sub.d", "pkg"]


def test_no_import_cycles() -> None:
    graph = import_graph()
    assert not cycle_components(graph), "import cycles:\n" + describe_cycles(graph)


# ------------------------------------------------------------------- layers (docs/architecture.md)

#: The layers from the bottom up, each by the module names (below ``pathfollow.``) or
#: packages it holds. A module may import its own layer and the layers below.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("foundation", ("", "errors", "_jax", "small_linalg", "side_process")),
    ("geometry", ("geometry",)),
    ("robot", ("robot",)),
    ("control", ("control",)),
    ("sim", ("sim", "persistent_jit")),
    (
        "scenario",
        (
            "scenario",
            "scenario_spec",
            "scenario_errors",
            "scenario_toml",
            "run_folder",
            "scenarios",
        ),
    ),
    ("viz", ("viz",)),
    ("runner", ("runner", "batch")),
    ("applications", ("studies", "sweep", "ros")),
    ("cli", ("cli",)),
)

#: Imports across the layers allowed besides the direction, each with its reason.
EXCEPTIONS: dict[tuple[str, str], str] = {
    # The package's __init__ loads the path type lazily, as ``pathfollow.BSplinePath``.
    ("pathfollow", "pathfollow.geometry.bspline"): "the public facade",
    # A sweep's report.html draws the rows the sweep saved (reading them, not running).
    ("pathfollow.viz.html_report.sweep_page", "pathfollow.sweep.results"): "saved rows",
}

#: Applications build on the runner, not on each other.
APPLICATIONS = ("studies", "sweep", "ros")

#: No module of the package is longer than this (one idea per file).
MAX_MODULE_LINES = 600


def layer_of(module: str) -> tuple[int, str]:
    """``(rank, top-level name)`` of a package module: its layer's rank, bottom = 0."""
    top = module.split(".")[1] if "." in module else ""
    for rank, (_, members) in enumerate(LAYERS):
        if top in members:
            return rank, top
    raise AssertionError(
        f"{module} is in no layer: add its top-level name to LAYERS in tests/test_structure.py "
        "and docs/architecture.md"
    )


def layer_violations(graph: dict[str, set[str]]) -> list[str]:
    """Every import that goes up a layer or across applications, as one line each."""
    bad = []
    for module in sorted(graph):
        rank, top = layer_of(module)
        for target in sorted(graph[module]):
            t_rank, t_top = layer_of(target)
            if (module, target) in EXCEPTIONS:
                continue
            if t_rank > rank:
                bad.append(
                    f"  {module} ({LAYERS[rank][0]}) imports {target} ({LAYERS[t_rank][0]}), "
                    "a layer above it"
                )
            elif top in APPLICATIONS and t_top in APPLICATIONS and t_top != top:
                bad.append(f"  {module} imports {target}: applications build on the runner only")
    return bad


def test_layer_rule_finds_an_upward_import() -> None:
    graph = {
        "pathfollow.geometry.bspline": {"pathfollow.errors"},
        "pathfollow.robot.description": {"pathfollow.sim.outputs"},
        "pathfollow.sweep.execution": {"pathfollow.studies.paper", "pathfollow.runner"},
        "pathfollow.errors": set(),
        "pathfollow.sim.outputs": set(),
        "pathfollow.studies.paper": set(),
        "pathfollow.runner": set(),
    }
    bad = layer_violations(graph)
    assert len(bad) == 2
    assert "pathfollow.robot.description (robot) imports pathfollow.sim.outputs (sim)" in bad[0]
    assert "applications build on the runner only" in bad[1]


def test_imports_go_down_the_layers() -> None:
    bad = layer_violations(import_graph())
    assert not bad, "imports against docs/architecture.md's layers:\n" + "\n".join(bad)


def test_every_exception_to_the_layers_is_still_needed() -> None:
    graph = import_graph()
    stale = [f"{a} -> {b}" for (a, b) in EXCEPTIONS if b not in graph.get(a, set())]
    assert not stale, "exceptions no module needs any more (remove them): " + ", ".join(stale)


def test_no_module_is_over_the_size_limit() -> None:
    long = {
        name: n
        for name, path in module_files().items()
        if (n := len(path.read_text(encoding="utf-8").splitlines())) > MAX_MODULE_LINES
    }
    assert not long, f"modules over {MAX_MODULE_LINES} lines (split them by job): {long}"


# ------------------------------------------------------------------- JAX configuration

_PROBE = """
import json, os, sys
import jax

def state():
    return {
        "x64": bool(jax.config.jax_enable_x64),
        "platforms": jax.config.jax_platforms,
        "xla_flags": os.environ.get("XLA_FLAGS"),
        "eqx_on_error": os.environ.get("EQX_ON_ERROR"),
    }

before = state()
import pathfollow
after_import = state()
# The library's whole surface (the CLI configures on purpose: it owns its process).
import pathfollow.batch, pathfollow.runner, pathfollow.studies.paper, pathfollow.studies.knot_spikes
import pathfollow.viz.animation, pathfollow.viz.path_figures, pathfollow.viz.run_figures
after_library = state()
pathfollow.configure()
print(json.dumps({"before": before, "after_import": after_import,
                  "after_library": after_library, "configured": state()}))
"""


def _probe(env: dict[str, str]) -> dict[str, dict]:
    done = subprocess.run(
        [sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
@pytest.mark.parametrize(
    "host",
    [
        {},
        {"XLA_FLAGS": "--xla_force_host_platform_device_count=2", "EQX_ON_ERROR": "raise"},
        {"XLA_FLAGS": "--xla_cpu_use_fusion_emitters=true"},
    ],
    ids=["bare", "host-settings", "host-flag-value"],
)
def test_import_leaves_jax_alone(host: dict[str, str]) -> None:
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("XLA_FLAGS", "EQX_ON_ERROR", "JAX_PLATFORMS", "JAX_ENABLE_X64")
    }
    out = _probe({**env, **host})
    assert out["after_import"] == out["before"]
    assert out["after_library"] == out["before"]
    assert out["before"]["x64"] is False
    configured = out["configured"]
    assert configured["x64"] is True
    assert configured["platforms"] == "cpu"
    assert "--xla_cpu_multi_thread_eigen=false" in configured["xla_flags"].split()
    # A flag the host set keeps the host's value.
    emitters = "true" if "fusion_emitters=true" in host.get("XLA_FLAGS", "") else "false"
    assert f"--xla_cpu_use_fusion_emitters={emitters}" in configured["xla_flags"].split()
    assert configured["xla_flags"].count("xla_cpu_use_fusion_emitters") == 1
    # The host's own settings survive configure() too.
    assert host.get("XLA_FLAGS", "") in configured["xla_flags"]
    assert configured["eqx_on_error"] == host.get("EQX_ON_ERROR", "nan")


_LATE = """
import json, warnings
import pathfollow
from pathfollow._jax import require_x64
from pathfollow.errors import PathfollowError

def caught(fn):
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        fn()
    return [str(x.message) for x in w if issubclass(x.category, RuntimeWarning)]

try:
    require_x64()
    refused = None
except PathfollowError as exc:
    refused = str(exc)
import equinox._errors as eqx_errors  # imported before configure(): patched by it
first = caught(lambda: (pathfollow.configure(), pathfollow.configure()))
import jax.numpy as jnp
dtype = str(jnp.zeros(1).dtype)  # starts the backend
same = caught(pathfollow.configure)
changed = caught(lambda: pathfollow.configure(async_dispatch=True))
require_x64()
print(json.dumps({"refused": refused, "first": first, "dtype": dtype, "same": same,
                  "changed": changed, "eqx": eqx_errors.EQX_ON_ERROR}))
"""


def test_configure_is_idempotent_and_warns_when_too_late() -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("EQX_ON_ERROR", "JAX_ENABLE_X64")}
    done = subprocess.run(
        [sys.executable, "-c", _LATE], env=env, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out["refused"] == "call pathfollow.configure() first (JAX float64 is off)"
    assert out["first"] == [] and out["same"] == []
    assert out["dtype"] == "float64"
    assert out["eqx"] == "nan"
    assert len(out["changed"]) == 1 and "jax_cpu_enable_async_dispatch" in out["changed"][0]
