"""Shared fixtures: the paper's UR5 problem and hypothesis profiles.

The folders under tests/ mirror src/kinoreach's subpackages. Each holds an empty
``__init__.py``, so pytest imports its files as ``<folder>.test_x`` with tests/ on
``sys.path`` (``from helpers import ...`` works, and equal file names in two folders do
not clash), except tests/io/: a package named ``io`` would be the standard library's,
so its files are imported by their own names, which must be unique under tests/.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

import kinoreach as kr

settings.register_profile("ci", max_examples=40, deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", max_examples=30, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

UR5_Q0 = [np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3]


@pytest.fixture(scope="session")
def ur5():
    return kr.robots.ur5()


@pytest.fixture(scope="session")
def ur5_problem(ur5):
    return kr.Problem(ur5, kr.JointLine(UR5_Q0, np.zeros(6)), joint_velocity_limits=None)
