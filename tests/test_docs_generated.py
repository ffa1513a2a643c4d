"""The documentation's generated pages cover the code, key for key.

The scenario, CLI, robot and results references are generated from the code when the docs
are built (``docs/_ext/pathfollow_docs.py``). What the code does not say (a scenario key's
meaning when it has no ``Field(description=...)``, an array's shape and unit) is written
in that file's tables; these tests fail when the code gains a key the tables do not
describe, or the tables keep a key the code no longer has.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def gen():
    spec = importlib.util.spec_from_file_location(
        "pathfollow_docs", ROOT / "docs" / "_ext" / "pathfollow_docs.py"
    )
    module = importlib.util.module_from_spec(spec)
    # Registered first: its dataclasses look their module up while being defined.
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_every_scenario_key_has_a_description(gen):
    missing = [f.key for f in gen.schema_fields() if not f.description]
    assert not missing, (
        "scenario keys without a description: give them Field(description=...) in "
        "scenario.py or an entry in FIELD_DOCS (docs/_ext/pathfollow_docs.py): "
        + ", ".join(missing)
    )


def test_no_description_is_left_for_a_key_that_is_gone(gen):
    keys = {f.key for f in gen.schema_fields()}
    stale = sorted(set(gen.FIELD_DOCS) - keys)
    assert not stale, f"FIELD_DOCS describes keys the schema no longer has: {stale}"


def test_the_schema_walk_finds_nested_tables_generically(gen):
    from pydantic import BaseModel

    class Leaf(BaseModel):
        x: float = 1.0

    class Root(BaseModel):
        one: Leaf | None = None
        many: list[Leaf] = []
        named: dict[str, Leaf] = {}

    keys = [f.key for f in gen.schema_fields(Root)]
    assert keys == ["one", "many", "named", "one.x", "many[].x", "named.*.x"]
    headings = [s.heading for s in gen.schema_sections(Root)]
    assert headings == ["Top level", "[one]", "[[many]]", "[named]"]


def test_the_scenario_reference_shows_every_key_and_literal_choice(gen):
    from pathfollow.scenario_spec import PathSpec, SimulationSpec

    page = gen.scenario_reference_markdown()
    for f in gen.schema_fields():
        assert f"`{f.display}`" in page, f.key
    assert "**(no description)**" not in page
    assert "one of `frenet`, `bishop`, `planar`" in page
    assert f"`{PathSpec.model_fields['degree'].default}`" in page
    default = SimulationSpec.model_fields["solver"].default
    assert default == "kencarp5-linear" and f"`{default}`" in page and "`kencarp5`" in page


def test_the_cli_reference_lists_every_command_and_option(gen):
    import typer.main

    from pathfollow.cli import app

    page = gen.cli_reference_markdown()
    root = typer.main.get_command(app)
    for name, command in root.commands.items():
        assert f"## `pathfollow {name}`" in page
        for param in command.params:
            for opt in getattr(param, "opts", []):
                if opt.startswith("--") and opt != "--help":
                    assert f"`{opt}" in page, (name, opt)


def test_the_robot_tables_list_every_parameter(gen):
    from pathfollow.robot.registry import ROBOT_MODELS

    page = gen.robot_params_markdown()
    for entry in ROBOT_MODELS.values():
        for f in dataclasses.fields(entry.params_type):
            assert f"| `{f.name}` |" in page, f.name


def test_every_trajectory_array_and_figure_is_described(gen):
    from pathfollow.runner import LIMITED_KEYS, TRAJECTORY_KEYS
    from pathfollow.viz.run_figures import GOVERNED_FIGURE_NAMES, RUN_FIGURE_NAMES

    assert not gen.missing_descriptions()
    arrays = {*TRAJECTORY_KEYS, *LIMITED_KEYS}
    assert set(gen.TRAJECTORY_DOCS) == arrays, "stale or missing arrays"
    figures = {*RUN_FIGURE_NAMES, *GOVERNED_FIGURE_NAMES}
    assert set(gen.FIGURE_DOCS) == figures, "stale or missing figures"
    page = gen.trajectory_markdown()
    for key in arrays:
        assert f"| `{key}` |" in page


def test_the_getting_started_scenario_is_valid():
    from pathfollow.scenario import load_scenario

    scenario = load_scenario(ROOT / "docs" / "files" / "my-path.toml")
    assert scenario.name == "my-path" and scenario.path.degree == 4
    assert scenario.run_duration() == pytest.approx(20.0)
