"""Built-in worlds shipped with the package (the demo's default course).

``s_curve.toml`` is a copy of ``examples/worlds/s_curve.toml`` (a test keeps them equal), so
``quadnav demo`` works from an installed package without the repository's examples folder.
"""

from __future__ import annotations

from pathlib import Path

BUILTIN = Path(__file__).resolve().parent


def builtin_world(name: str = "s_curve") -> Path:
    """Path of a built-in world file."""
    from quadnav.errors import InvalidInput

    p = BUILTIN / f"{name}.toml"
    if not p.is_file():
        raise InvalidInput(f"no built-in world {name!r}; have {sorted(q.stem for q in BUILTIN.glob('*.toml'))}")
    return p
