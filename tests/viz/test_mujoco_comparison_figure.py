"""The MuJoCo-plant-against-model figure (plant_comparison_figure), from synthetic runs.

The MuJoCo run is the synthetic run cut short (a divergence), its end effector moved off
the model run's by a known amount, and contact records at twice the sample rate with a
wheel lifting off for a moment.
"""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image
from viz_synthetic import truncate

from pathfollow.robot import unicycle_rpr
from pathfollow.sim.trajectory_analysis import end_effector_distance
from pathfollow.viz.plant_comparison import plant_comparison_figure


def _runs(synthetic_run):
    model_run = synthetic_run.traj
    cut = truncate(synthetic_run, 30.0).traj
    t = cut["t"]
    shift = 1e-4 * np.sin(t)[:, None] * np.array([1.0, 0.0, 0.0])
    mujoco_run = {**cut, "p": cut["p"] + shift, "controls": cut["controls"] * 1.01}
    tc = np.linspace(0.0, float(t[-1]), 2 * t.size)
    normal = np.column_stack([50 + np.sin(tc), 60 + np.cos(tc)])
    normal[(tc > 10.0) & (tc < 10.2), 1] = 0.0  # the left wheel lifts off
    contacts = {
        "t": tc,
        "slip_lateral": 1e-4 * np.column_stack([np.sin(tc), np.cos(tc)]),
        "slip_longitudinal": 1e-4 * np.column_stack([np.cos(tc), np.sin(tc)]),
        "normal_force": normal,
        "roll": 1e-5 * np.sin(tc),
        "pitch": 1e-5 * np.cos(tc),
        "base_height": np.zeros_like(tc),
    }
    # The last samples blow up, as a diverging MuJoCo run's do.
    contacts["slip_lateral"][-3:] = 1e3
    return model_run, mujoco_run, contacts


@pytest.mark.slow
def test_mujoco_plant_comparison_figure_draws_both_runs_and_the_contacts(synthetic_run, tmp_path):
    model_run, mujoco_run, contacts = _runs(synthetic_run)
    out = plant_comparison_figure(
        model_run,
        mujoco_run,
        contacts,
        tmp_path / "figs" / "mujoco-vs-model.png",
        model=unicycle_rpr(),
        scenario_name="synthetic",
    )
    assert out.is_file() and [p.name for p in out.parent.iterdir()] == [out.name]
    with Image.open(out) as im:
        w, h = im.size
        assert w > 1500 and h > 1000
        pixels = np.asarray(im.convert("RGB"), dtype=float)
    assert pixels.std() > 20.0
    # The end-effector distance: the known shift, over the span both runs reached.
    t, dist = end_effector_distance(
        {k: np.asarray(v) for k, v in mujoco_run.items()},
        {k: np.asarray(v) for k, v in model_run.items()},
    )
    assert t[-1] == pytest.approx(30.0, abs=0.02)
    np.testing.assert_allclose(dist, 1e-4 * np.abs(np.sin(t)), atol=1e-12)


def test_mujoco_plant_comparison_figure_checks_its_inputs(synthetic_run, tmp_path):
    model_run, mujoco_run, contacts = _runs(synthetic_run)
    model = unicycle_rpr()
    bad = {k: v for k, v in contacts.items() if k != "roll"}
    with pytest.raises(ValueError, match="contacts is missing arrays: roll"):
        plant_comparison_figure(model_run, mujoco_run, bad, tmp_path / "x.png", model=model)
    bad = {**contacts, "normal_force": contacts["normal_force"][:, :1]}
    with pytest.raises(ValueError, match="normal_force"):
        plant_comparison_figure(model_run, mujoco_run, bad, tmp_path / "x.png", model=model)
    short = {k: v for k, v in mujoco_run.items() if k != "d_des"}
    with pytest.raises(ValueError, match=r"mujoco_run: .*d_des"):
        plant_comparison_figure(model_run, short, contacts, tmp_path / "x.png", model=model)
    assert not list(tmp_path.iterdir())
