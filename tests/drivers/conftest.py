"""Fixtures for the driver tests."""

from __future__ import annotations

import pytest
from fakes_hw import ManualClock


@pytest.fixture
def clock():
    return ManualClock()
