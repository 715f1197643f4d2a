"""Shared fixtures. Every test run gets its own DDS domain and localhost-only discovery, set
before anything could initialise rclpy, so parallel runs never cross-talk."""

from __future__ import annotations

import os
import random

os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 200)))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import sys  # noqa: E402

import pytest  # noqa: E402

from superhelix_ros.compute_policy import use_compute_policy  # noqa: E402
from superhelix_ros.model import Gait, preset  # noqa: E402

# as the entry points do: one BLAS thread, and worker threads (gait solver, executors) that
# yield the GIL often (swimmer_node's main)
use_compute_policy()
sys.setswitchinterval(5e-4)


@pytest.fixture(scope="session")
def culicoides_same() -> Gait:
    """Culicoides melleus preset, same chirality (docs/model.md §6 converged reference case)."""
    return preset("culicoides_melleus", "same")

