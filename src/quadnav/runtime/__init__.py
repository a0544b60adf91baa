"""The runtime: the navigator that composes the stages, and its telemetry.

Exports are resolved lazily (PEP 562) so that ``import quadnav.runtime.telemetry`` (which the
web UI does) never pulls in the algorithm stages. Add new exports to ``_LAZY``.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

_LAZY: dict[str, str] = {
    "Telemetry": "quadnav.runtime.telemetry",
    "read_telemetry": "quadnav.runtime.telemetry",
    "follow_telemetry": "quadnav.runtime.telemetry",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'quadnav.runtime' has no attribute {name!r}")
