"""Fixtures of the format tests."""
from __future__ import annotations

import pytest

from formats.session_factory import make_session


@pytest.fixture
def session():
    """The standard synthetic session (240 frames at 120 Hz, occlusions, force with gaps)."""
    return make_session()
