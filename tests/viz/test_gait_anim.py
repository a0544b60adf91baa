"""The gait visualisation tool: a self-contained HTML page holding every frame."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from quadnav.errors import InvalidInput
from quadnav.gait import plan_gait
from quadnav.gait.kinematics import leg_fk
from quadnav.robots import load_robot
from quadnav.types import BezierPath
from quadnav.viz.gait_anim import animate_gait, gait_html, leg_chain_points

PROFILE = load_robot("spotmicro")
PATH = BezierPath(np.array([[[0.0, 0.0], [0.3, 0.0], [0.5, 0.2]]]))


@pytest.fixture(scope="module")
def plan():
    return plan_gait(PATH, PROFILE, gait="crawl")


def _embedded(html: str) -> dict:
    m = re.search(r'<script id="gait-data" type="application/json">(.*?)</script>', html, re.S)
    assert m, "no embedded data"
    return json.loads(m.group(1).replace("<\\/", "</"))


def test_html_is_self_contained_and_holds_the_frames(plan, tmp_path):
    out = animate_gait(plan, PROFILE, PATH, tmp_path / "gait.html")
    html = out.read_text(encoding="utf-8")
    assert "http://" not in html and "https://" not in html
    assert "<script src" not in html and "<link" not in html
    data = _embedded(html)
    T = len(plan.t)
    assert len(data["t"]) == T and len(data["feet"]) == T and len(data["chain"]) == T
    assert data["contacts"] == plan.contacts.astype(int).tolist()
    assert data["ref"] == plan.reference_leg.tolist()
    assert len(data["footholds"]) == len(plan.footholds)
    assert np.allclose(data["feet"], plan.feet_world, atol=1e-4)
    # the controls a person scrubs with
    for needle in ('id="slider"', 'id="play"', "requestAnimationFrame", "reachable region", "support polygon"):
        assert needle in html


def test_long_plans_are_subsampled(plan):
    data = _embedded(gait_html(plan, PROFILE, PATH, max_frames=50))
    assert len(data["t"]) == 50
    assert data["t"][0] == 0.0 and data["t"][-1] == pytest.approx(plan.t[-1], abs=1e-3)


def test_leg_chain_ends_at_the_forward_kinematics_foot():
    rng = np.random.default_rng(0)
    lo, hi = PROFILE.joint_lower, PROFILE.joint_upper
    q = lo + (hi - lo) * rng.random((20, 4, 3))
    chain = leg_chain_points(PROFILE, q)
    assert chain.shape == (20, 4, 4, 3)
    assert np.allclose(chain[..., 3, :], leg_fk(PROFILE, q), atol=1e-12)
    # thigh and shin lengths
    assert np.allclose(np.linalg.norm(chain[..., 2, :] - chain[..., 1, :], axis=-1), PROFILE.l_upper)
    assert np.allclose(np.linalg.norm(chain[..., 3, :] - chain[..., 2, :], axis=-1), PROFILE.l_lower)


def test_bad_input(plan, tmp_path):
    with pytest.raises(InvalidInput):
        animate_gait("not a plan", PROFILE, PATH, tmp_path / "x.html")
    with pytest.raises(InvalidInput):
        animate_gait(plan, PROFILE, PATH, tmp_path / "x.html", max_frames=1)
