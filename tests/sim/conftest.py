"""Shared fixtures of the sim tests: a dummy robot MJCF and small scenes."""

from __future__ import annotations

from pathlib import Path

import mujoco
import pytest

from quadnav.sim.scene import build_model
from quadnav.sim.worlds import parse_world

DUMMY_ROBOT = """
<mujoco model="dummy">
  <worldbody>
    <body name="base" pos="0 0 0.2">
      <freejoint name="root"/>
      <!-- principal axes rotated against the body frame, as real robots' often are -->
      <inertial pos="0 0 0" quat="0.7071068 0 0.7071068 0" mass="1" diaginertia="0.0015 0.005 0.006"/>
      <geom name="torso" type="box" size=".12 .06 .03" mass="0" group="1"/>
      <body name="leg" pos="0.1 0 -0.05">
        <joint name="j1" axis="0 1 0"/>
        <geom name="shin" type="capsule" fromto="0 0 0 0 0 -0.12" size="0.01" mass="0.1"/>
      </body>
    </body>
  </worldbody>
  <actuator><position name="a1" joint="j1" kp="10"/></actuator>
  <keyframe><key name="home" qpos="0 0 0.2 1 0 0 0 0.3"/></keyframe>
</mujoco>
"""


@pytest.fixture
def dummy_robot_xml(tmp_path: Path) -> Path:
    p = tmp_path / "robot.xml"
    p.write_text(DUMMY_ROBOT)
    return p


def minimal(**extra):
    """A minimal valid world dict, with extra top-level entries."""
    d = {"robot": {"start": [0.0, 0.0, 0.0]}, "goal": {"position": [4.0, 0.0]}}
    d.update(extra)
    return d


@pytest.fixture(name="minimal")
def minimal_fixture():
    """The :func:`minimal` world-dict builder."""
    return minimal


@pytest.fixture
def flat_scene():
    world = parse_world(minimal(), source="flat")
    model = build_model(world)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return world, model, data
