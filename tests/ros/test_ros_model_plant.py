"""The real-time model plant steps exactly as the host loop's RK4 plant does."""

from __future__ import annotations

import numpy as np
import pytest

from pathfollow.ros.model_plant import SampledModelPlant
from pathfollow.scenario import load_scenario, robot_model
from pathfollow.sim.host_loop import RK4HostPlant


@pytest.mark.slow
def test_ros_sampled_model_plant_equals_the_host_loops_rk4_plant():
    model = robot_model(load_scenario("paper-k4"))
    ts = 1e-3
    ours, theirs = SampledModelPlant(model, ts, 4), RK4HostPlant(model, max_step=ts / 4)
    q0 = np.array([0.0, 0.0, 1.57, 0.78, 1.0, 1.57])
    z0 = np.array([0.1, -0.2, 0.3, 0.0, 0.1])
    for p in (ours, theirs):
        p.reset(q0, z0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        tau = rng.normal(scale=5.0, size=5)
        ours.step(tau, ts)
        theirs.step(tau, ts)
    (q1, z1), (q2, z2) = ours.state(), theirs.state()
    assert not np.allclose(q1, q0)
    np.testing.assert_allclose(q1, q2, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(z1, z2, rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="steps by"):
        ours.step(np.zeros(5), 2 * ts)
