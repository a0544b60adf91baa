"""Localisation beyond dead reckoning: scan-to-scan registration of obstacle points.

* :mod:`~quadnav.localization.registration` - :func:`obstacle_points`, :func:`register_points`.
"""

from quadnav.localization.registration import ScanMatch, obstacle_points, register_points, to_frame

__all__ = ["ScanMatch", "obstacle_points", "register_points", "to_frame"]
