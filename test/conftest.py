"""Shared fixtures. Every test run gets its own DDS domain and localhost-only discovery, set
before anything could initialise rclpy, so parallel runs never cross-talk."""

from __future__ import annotations

import os
import random

os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 200)))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
# single-threaded BLAS, as the CLI runs (faster for these matrix sizes; README "Speed")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import sys  # noqa: E402

import pytest  # noqa: E402

# as swimmer_node's main() does: worker threads (gait solver, executors) yield the GIL often
sys.setswitchinterval(5e-4)

from superhelix_ros.model import Gait, preset  # noqa: E402


@pytest.fixture(scope="session")
def culicoides_same() -> Gait:
    """Culicoides melleus preset, same chirality (model.md §6 converged reference case)."""
    return preset("culicoides_melleus", "same")

