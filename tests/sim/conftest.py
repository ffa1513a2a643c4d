"""Closed-loop runs shared by the simulation tests (each is compiled and run once)."""

from __future__ import annotations

import dataclasses

import pytest

import pathfollow  # noqa: F401
from pathfollow.runner import prepare, run_setup
from pathfollow.scenario import load_scenario, scenario_from_mapping


def short_scenario(t_end: float = 0.3, **changes) -> dict:
    """A paper-k4 scenario cut short, as a mapping (tests edit it further)."""
    data = load_scenario("paper-k4").model_dump()
    data["name"] = "short-k4"
    data["simulation"]["t_end"] = t_end
    data["simulation"]["output_rate"] = 200.0
    for key, value in changes.items():
        section, name = key.split("__")
        data[section][name] = value
    return data


@pytest.fixture(scope="session")
def paper_k4_run():
    """The paper's C3 case, continuous controller, the whole 40 s."""
    return run_setup(prepare(load_scenario("paper-k4")))


@pytest.fixture(scope="session")
def digital_1ms_run():
    """paper-k4 under the digital controller at Ts = 1 ms (expected to diverge)."""
    setup = prepare(load_scenario("paper-k4-digital"))
    setup = dataclasses.replace(setup, options=dataclasses.replace(setup.options, t_end=2.0))
    return run_setup(setup)


@pytest.fixture(scope="session")
def short_setup():
    return prepare(scenario_from_mapping(short_scenario()))
