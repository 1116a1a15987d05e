"""The vectorised bracketing root finder."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from kinoreach._util.roots import illinois


def counted(f):
    calls = []

    def g(x, k):
        calls.append(x.size)
        return f(x, k)
    return g, calls


def test_linear_roots_close_their_brackets_in_a_few_calls():
    """A secant step landing on the root must not be followed by ~35 bisections."""
    a, b = np.array([0.0, 0.2]), np.array([1.0, 0.9])
    slope = np.array([1e-4, 3.0])
    root = np.array([0.3141592653589793, 0.5])
    g, calls = counted(lambda x, k: slope[k] * (x - root[k]))
    out = illinois(g, a, b, slope * (a - root), slope * (b - root))
    np.testing.assert_allclose(out, root, atol=1e-13)
    assert len(calls) <= 4


@given(c=st.floats(0.05, 0.95), p=st.sampled_from([1, 3, 5]), scale=st.floats(1e-6, 1e6))
def test_roots_of_monotone_functions_to_xtol(c, p, scale):
    f = lambda x, k: scale * np.sign(x - c) * np.abs(x - c) ** p  # noqa: E731
    out = illinois(f, np.array([0.0]), np.array([1.0]), f(np.array([0.0]), 0),
                   f(np.array([1.0]), 0), xtol=1e-13)
    assert abs(out[0] - c) <= 2e-13 or abs(f(out, 0)[0]) == 0.0


@given(c=st.floats(0.05, 0.95), jump=st.sampled_from(["step", "pole", "uneven pole"]))
def test_jumps_and_poles_close_at_bisection_speed(c, jump):
    """A sign change that is no root (a step, or a pole such as S of condition (21) at a
    zero inertia) is found to xtol in about as many calls as bisection needs (44 from a
    bracket of 1; a pole is seen at once, a step after SLOW_TIMES slow rounds), not the
    60-120 of secant steps crawling towards one end (old code: step 59-119, pole 67-86,
    uneven pole 68-115 over 300 random c)."""
    f = {"step": lambda x, k: np.where(x < c, 291.4, -18081.5),
         "pole": lambda x, k: 1.0 / (c - x),
         "uneven pole": lambda x, k: np.where(x < c, 300.0 / (c - x), -3.0 / (x - c))}[jump]
    g, calls = counted(f)
    with np.errstate(divide="ignore"):  # a midpoint may land on the pole: ±inf there
        out = illinois(g, np.array([0.0]), np.array([1.0]), f(np.array([0.0]), 0),
                       f(np.array([1.0]), 0), xtol=1e-13)
    assert abs(out[0] - c) <= 1e-13
    assert len(calls) <= {"step": 80, "pole": 50, "uneven pole": 52}[jump]


@given(c=st.floats(0.05, 0.95))
def test_smooth_roots_stay_superlinear(c):
    """A flat cubic (slope 0.01 at the root) is not handed to bisection for good: about
    as few calls as regula falsi with the Illinois step needs (17 on average)."""
    f = lambda x, k: (x - c) ** 3 + 0.01 * (x - c)  # noqa: E731
    g, calls = counted(f)
    out = illinois(g, np.array([0.0]), np.array([1.0]), f(np.array([0.0]), 0),
                   f(np.array([1.0]), 0), xtol=1e-13)
    assert abs(out[0] - c) <= 1e-13
    assert len(calls) <= 30
