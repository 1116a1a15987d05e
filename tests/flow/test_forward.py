"""integrate_forward, the forward flow (11) in time and in s, on a flow with a known
solution: s̈ = −s from (s, ṡ) = (0, 1) is s = sin t, ṡ² = 1 − s²."""

from __future__ import annotations

import math

import numpy as np
import pytest

import kinoreach as kr
from kinoreach.flow.forward import integrate_forward, terminal_event


def spring(s: float, v: float) -> float:
    return -s


def test_in_time_it_is_the_sine_and_stops_at_its_first_event():
    half = terminal_event(lambda t, x: x[0] - 0.5, 1.0)
    never = terminal_event(lambda t, x: x[0] - 2.0, 1.0)
    run = integrate_forward(spring, np.array([0.0, 1.0]), (0.0, 10.0), independent="time",
                            events=[never, half], rtol=1e-12, atol=1e-14)
    assert (run.reason, run.event) == ("event", 1)
    assert run.end == pytest.approx(math.pi / 6, abs=1e-11)
    t = np.linspace(0.0, run.end, 7)
    assert np.allclose(run.sol.sol(t)[0], np.sin(t), atol=1e-11)
    assert np.allclose(run.sol.sol(t)[1], np.cos(t), atol=1e-11)


def test_in_s_the_state_is_sd_squared_and_runs_to_the_end_of_the_span():
    seen = []

    def accel(s: float, y: float) -> float:
        seen.append(y)
        return spring(s, y)

    run = integrate_forward(accel, 1.0, (0.0, 0.8), independent="s", rtol=1e-12,
                            atol=1e-14, max_step=0.01)
    assert (run.reason, run.event, run.end) == ("end", None, 0.8)
    assert np.all(np.diff(run.sol.t) <= 0.01 + 1e-15)  # max_step is passed on
    s = np.linspace(0.0, 0.8, 9)
    assert np.allclose(run.sol.sol(s)[0], 1.0 - s * s, atol=1e-12)
    assert seen[0] == 1.0  # accel gets y = sd^2 itself


def test_the_same_motion_in_time_and_in_s():
    """Where the time run meets s = 0.5 its ṡ² is the s run's y(0.5)."""
    half = terminal_event(lambda t, x: x[0] - 0.5, 1.0)
    in_t = integrate_forward(spring, np.array([0.0, 1.0]), (0.0, 10.0), independent="time",
                             events=[half], rtol=1e-12, atol=1e-14)
    in_s = integrate_forward(spring, 1.0, (0.0, 0.5), rtol=1e-12, atol=1e-14)
    sd = float(in_t.sol.sol(in_t.end)[1])
    assert sd * sd == pytest.approx(float(in_s.sol.y[0, -1]), abs=1e-11)


def test_an_unknown_independent_variable_is_refused():
    with pytest.raises(kr.InvalidInputError, match="^independent:"):
        integrate_forward(spring, 1.0, (0.0, 1.0), independent="x",  # type: ignore[arg-type]
                          rtol=1e-9, atol=1e-9)
