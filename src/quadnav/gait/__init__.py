"""Procedural gait (paper 4.6): kinematics, gait generation, self-levelling and execution."""

from quadnav.gait.kinematics import body_ik, leg_fk, leg_ik, reachable, workspace_check

__all__ = ["body_ik", "leg_fk", "leg_ik", "reachable", "workspace_check"]
