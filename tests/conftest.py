"""Shared fixtures: the paper's UR5 problem and hypothesis profiles."""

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
