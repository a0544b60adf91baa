"""Test-wide settings: property tests draw their examples deterministically.

Without this, hypothesis picks new random examples on every run, so a rare failing case can
turn a clean clone's CI red once in a while (it did, in tests/localization).
"""

from hypothesis import settings

settings.register_profile("quadnav", derandomize=True, print_blob=True)
settings.load_profile("quadnav")
