"""``quadnav dump-config``: print the resolved configuration as TOML."""

from __future__ import annotations

import argparse

from quadnav.config import dump_config, load_config

HELP = "print the resolved configuration (defaults + --config overrides) as TOML"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="C.toml", help="partial TOML file of overrides")


def run(args: argparse.Namespace) -> int:
    print(dump_config(load_config(args.config)), end="")
    return 0
