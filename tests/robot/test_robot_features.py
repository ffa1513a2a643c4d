"""What a description states beyond its dynamics: limits, names, base, payload, mechanism.

The optional features are properties of :class:`MobileManipulator` with defaults, which
the reference robot, URDF robots and the payload wrapper override; they must not add
pytree leaves (what is traced stays the same).
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import jax
import numpy as np
import pytest

import pathfollow  # noqa: F401
from pathfollow.robot.builtin_urdf import tiago
from pathfollow.robot.mechanism import MobileTree
from pathfollow.robot.payload import with_payload
from pathfollow.robot.reference_robot import unicycle_rpr


def test_the_reference_robot_states_no_limits_names_or_payload():
    model = unicycle_rpr()
    assert model.effort_limits is None
    assert model.velocity_limits is None
    assert model.position_limits is None
    assert model.joint_limits == {}
    assert model.body_names is None
    assert model.own_base is False
    assert model.payload_mass is None


def test_a_urdf_robot_states_the_urdfs_limits_and_links():
    model = tiago()
    assert model.own_base is True
    assert model.effort_limits[:3] == (6.0, 6.0, 2000.0)
    assert len(model.effort_limits) == len(model.velocity_limits) == model.n_z
    assert len(model.position_limits) == model.n_m
    assert model.body_names[:2] == ("base_footprint", "torso_lift_link")
    assert len(model.body_names) == len(np.asarray(model.body_inertias()[0]))
    lower, upper = model.position_limits[0]
    assert model.joint_limits["torso_lift_joint"] == (
        lower,
        upper,
        model.velocity_limits[2],
        model.effort_limits[2],
    )
    # The stated values are static: the model's leaves are the physical arrays only.
    assert all(hasattr(leaf, "shape") for leaf in jax.tree_util.tree_leaves(model))


@pytest.mark.parametrize("build", [unicycle_rpr, tiago], ids=["reference", "tiago"])
def test_a_payload_adds_one_leaf_and_keeps_the_robots_features(build):
    model = build()
    loaded = with_payload(model, 1.25)
    assert float(loaded.payload_mass) == 1.25
    assert len(jax.tree_util.tree_leaves(loaded)) == len(jax.tree_util.tree_leaves(model)) + 1
    assert loaded.effort_limits == model.effort_limits
    assert loaded.body_names == model.body_names
    assert loaded.own_base == model.own_base


@pytest.mark.parametrize("build", [unicycle_rpr, tiago], ids=["reference", "tiago"])
def test_the_mechanism_has_the_models_bodies_and_the_payload(build):
    model = build()
    tree = model.mechanism()
    assert isinstance(tree, MobileTree)
    masses = np.asarray(model.body_inertias()[0])
    assert tree.platform_mass == masses[0]
    np.testing.assert_array_equal([a.mass for a in tree.arm], masses[1:])
    assert len(tree.arm) == model.n_m
    assert len(tree.effort_limits) == model.n_z
    assert tree.payload == 0.0
    if model.effort_limits is None:
        assert tree.effort_limits == (math.inf,) * model.n_z
    else:
        assert tree.effort_limits == model.effort_limits
    loaded = with_payload(model, 0.75).mechanism()
    assert loaded.payload == 0.75
    # Everything but the payload is the bare robot's.
    for f in dataclasses.fields(MobileTree):
        if f.name not in ("payload", "arm"):
            np.testing.assert_array_equal(getattr(loaded, f.name), getattr(tree, f.name))


def test_the_robot_layer_imports_no_simulator():
    """``pathfollow.robot`` describes robots; building them for MuJoCo is ``pathfollow.sim``."""
    code = (
        "import pkgutil, importlib, sys, pathfollow.robot as r\n"
        "for m in pkgutil.iter_modules(r.__path__):\n"
        "    importlib.import_module('pathfollow.robot.' + m.name)\n"
        "bad = sorted(n for n in sys.modules if n.startswith('pathfollow.sim') or n == 'mujoco')\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert out.stdout.strip() == ""
