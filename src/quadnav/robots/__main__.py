"""Regenerate a profile's robot.xml and scene.xml: ``python -m quadnav.robots [NAME-OR-FOLDER ...]``."""

from __future__ import annotations

import sys

from quadnav.robots import available_robots, load_robot, write_mjcf


def main(argv: list[str] | None = None) -> int:
    names = (argv if argv is not None else sys.argv[1:]) or available_robots()
    for name in names:
        for path in write_mjcf(load_robot(name)):
            print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
