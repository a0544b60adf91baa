"""``quadnav demo``: the embedded default course, the paper's multi-box S-curve (fig. 33)."""

from __future__ import annotations

import argparse

from quadnav.commands.run import add_run_options, execute

HELP = "the simulated robot crosses the built-in S-curve course end to end (report in runs/demo)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_run_options(p, default_out="runs/demo")


def run(args: argparse.Namespace) -> int:
    from quadnav.worlds import builtin_world

    m = execute(builtin_world("s_curve"), args)
    return 0 if m["status"] == "reached" else 4
