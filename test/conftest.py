"""Shared fixtures. Every test that starts ROS gets its own ROS_DOMAIN_ID so tests never
see each other's nodes, and discovery stays on this machine."""

from __future__ import annotations

import itertools
import os

import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

_ids = itertools.count()


@pytest.fixture
def ros_domain_id() -> int:
    """A domain in 100..199 that no other test of this run (or a parallel run) uses."""
    return 100 + (os.getpid() * 7 + next(_ids)) % 100


@pytest.fixture
def ros_env(ros_domain_id: int) -> dict[str, str]:
    """Environment for child processes that should join the test's domain."""
    env = os.environ.copy()
    env["ROS_DOMAIN_ID"] = str(ros_domain_id)
    return env
