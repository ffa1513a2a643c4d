"""The MuJoCo model is written from the description's own mechanism, or refused by name."""

from __future__ import annotations

import pytest

from pathfollow.errors import InputError
from pathfollow.robot import UnicycleRPRClosedForm, unicycle_rpr
from pathfollow.robot.builtin_urdf import tiago
from pathfollow.robot.payload import with_payload
from pathfollow.sim.mujoco_model import mujoco_spec


class _NoMechanism(UnicycleRPRClosedForm):
    """A description that does not say how its bodies are jointed."""

    def mechanism(self) -> None:
        return None


def test_a_description_without_a_mechanism_is_refused_naming_plant_kind():
    with pytest.raises(InputError) as info:
        mujoco_spec(_NoMechanism(unicycle_rpr().params))
    assert info.value.field == "plant.kind"
    assert "no MuJoCo model for _NoMechanism" in info.value.message
    assert "states no mechanism" in info.value.message


@pytest.mark.parametrize(
    "build",
    [unicycle_rpr, tiago, lambda: with_payload(tiago(), 0.5)],
    ids=["reference", "tiago", "tiago-payload"],
)
def test_the_build_is_of_the_descriptions_mechanism(build):
    model = build()
    built = mujoco_spec(model)
    tree = model.mechanism()
    assert built.tree.name == tree.name and built.tree.payload == tree.payload
    assert built.body_names[1:] == tuple(a.name for a in tree.arm)
    assert built.model.nu == len(tree.effort_limits) == model.n_z
