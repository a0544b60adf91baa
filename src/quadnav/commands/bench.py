"""``quadnav bench``: run the benchmark suite (see :mod:`quadnav.benchmarking`)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

HELP = "run the benchmark suite; print min/median/max and ours-vs-reference ratios"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", metavar="OUT", help="also write the results as JSON")
    p.add_argument("--quick", action="store_true", help="few repeats, small inputs (smoke run)")
    p.add_argument("--select", metavar="TEXT", help="only cases whose name contains TEXT")
    p.add_argument("--dir", metavar="DIR", help="benchmarks folder (default: the checkout's)")


def run(args: argparse.Namespace) -> int:
    from quadnav import benchmarking

    doc = benchmarking.run(quick=args.quick, select=args.select, directory=args.dir,
                           progress=lambda n: print(f"  running {n} ...", flush=True))
    print(benchmarking.format_table(doc))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(doc, indent=2, default=str) + "\n")
        print(f"wrote {args.json}")
    return 1 if doc["errors"] else 0
