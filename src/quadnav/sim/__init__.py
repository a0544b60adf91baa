"""Simulation: world files, MuJoCo scenes and simulated sensors.

- :mod:`quadnav.sim.worlds`: world files (boxes, stairs, ramps) -> :class:`World`, terrain
  height, MuJoCo terrain, procedural courses.
- :mod:`quadnav.sim.scene`: world + robot MJCF -> compiled ``MjModel``.
- :mod:`quadnav.sim.sensors`: ray-cast depth/colour, stereo noise model, pan servo, depth
  camera, ToF and IMU behind the :mod:`quadnav.drivers.base` Protocols.
- :mod:`quadnav.sim.ground_truth`: true poses and heights, for evaluators only (perception,
  planning and gait code must never import it).
"""

from quadnav.sim.scene import build_model
from quadnav.sim.worlds import World, feasible_route, load_world, parse_world, random_world, world_to_spec

__all__ = ["World", "build_model", "feasible_route", "load_world", "parse_world", "random_world", "world_to_spec"]
