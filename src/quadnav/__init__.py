"""quadnav: vision-based autonomy for low-cost 12-servo quadruped robots."""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
