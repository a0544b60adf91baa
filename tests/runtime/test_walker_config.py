"""The [gait] section reaches the walker: changed values override the named gait's preset."""

from __future__ import annotations

from dataclasses import replace

from quadnav.config import GaitConfig
from quadnav.robots import load_robot
from quadnav.runtime.simrun import gait_overrides
from quadnav.runtime.walker import GaitWalker


def test_defaults_override_nothing():
    assert gait_overrides(GaitConfig()) == {}


def test_changed_values_override_the_named_gait_only():
    g = replace(GaitConfig(), gait="rough", speed_mps=0.04, step_height_m=0.06)
    ov = gait_overrides(g)
    assert ov == {"rough": {"speed_mps": 0.04, "step_height_m": 0.06}}
    w = GaitWalker(None, load_robot("spotmicro"), gait="auto", plan_overrides=ov)
    assert w._gait_kwargs("rough") == {"speed_mps": 0.04, "step_height_m": 0.06}
    assert w._gait_kwargs("crawl") == {"speed_mps": None}  # the crawl preset stays

