"""Reading TOML files with errors that name the file (shared by every file loader)."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from quadnav.errors import QuadnavError


def read_toml(path: str | Path, *, missing: str, error: type[QuadnavError]) -> dict[str, Any]:
    """Parse a TOML file; a missing or malformed file raises ``error`` naming the path.

    ``missing`` ends the message for a missing file (e.g. ``"no such world file"``).
    """
    path = Path(path)
    if not path.is_file():
        raise error(f"{path}: {missing}")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise error(f"{path}: not valid TOML ({exc})") from None
