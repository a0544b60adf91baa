"""Procedural gait (paper 4.6): kinematics, gait generation, self-levelling and execution."""

from quadnav.gait.gait import (
    GaitState,
    PlannedGait,
    final_state,
    gait_summary,
    load_plan,
    plan_gait,
    plan_gait_with_state,
    plan_spot_turn,
    save_plan,
    support_margin,
)
from quadnav.gait.kinematics import body_ik, leg_fk, leg_ik, reachable, workspace_check
from quadnav.gait.presets import GAIT_NAMES, PRESETS, GaitPreset, get_preset, params_for_speed

__all__ = ["body_ik", "leg_fk", "leg_ik", "reachable", "workspace_check",
           "plan_gait", "plan_gait_with_state", "plan_spot_turn", "final_state", "GaitState", "PlannedGait",
           "gait_summary", "support_margin", "save_plan", "load_plan",
           "GAIT_NAMES", "PRESETS", "GaitPreset", "get_preset", "params_for_speed"]
