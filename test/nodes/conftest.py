"""Real rclpy over real DDS: one context per test."""
from __future__ import annotations

import pytest

rclpy = pytest.importorskip('rclpy')


@pytest.fixture
def ros():
    """An initialised rclpy context, shut down after the test (nodes destroyed first)."""
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    context.try_shutdown()


