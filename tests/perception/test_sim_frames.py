"""Simulated OAK-D frames from the sim helper's MuJoCo ray caster (skips until it is committed)."""

import pytest

sensors = pytest.importorskip("quadnav.sim.sensors", reason="quadnav.sim.sensors (simulated camera) not available yet")


def test_simulated_frames_give_a_usable_map():
    import numpy as np

    from quadnav.perception.pipeline import perceive

    make = getattr(sensors, "example_frames", None)
    if make is None:
        pytest.skip("quadnav.sim.sensors has no example_frames() helper to render a world yet")
    frames = make()
    res = perceive(frames)
    hm = res.heightmap
    assert any(g.found for g in res.grounds)
    assert hm["walkable"].sum() > 500 and np.isfinite(hm["elevation"]).sum() > 1000
