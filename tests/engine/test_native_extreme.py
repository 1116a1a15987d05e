"""The native backward extreme trajectory against flow.backward.integrate_backward.

Differential tests: the same end reason, the end points |s_end − s_end_ref| <= 1e-9
(seen: <= 2e-11), and on a grid over the common range |y − y_ref| <= 1e-8 (1 + y) for
y = ṡ² (seen: <= 1e-9) and |ṡ − ṡ_ref| <= 1e-8 (1 + ṡ) where ṡ_ref >= 0.05 (seen:
<= 3.3e-9; next to a lower exit ṡ → 0 and a 1e-11 shift of the exit moves ṡ by
~u 1e-11 / ṡ: 4.6e-8 at ṡ = 0.01 on the xArm7_32 corpus spline). Both
engines integrate to rtol = atol = 1e-10 in y with different methods (the reference
mostly by exact frozen-row segments, the native engine by DOP853), so they agree to
the integration tolerance, not to rounding.
"""

from __future__ import annotations

import _thread
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import native_or_skip
from kinoreach import engine
from kinoreach.errors import IntegrationError, InvalidInputError
from kinoreach.flow.backward import integrate_backward
from kinoreach.flow.extreme import ExtremeTrajectory
from kinoreach.flow.options import IntegrationOptions

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import corpus

native_or_skip()

from kinoreach.engine.extreme import backward_extreme, supports  # noqa: E402

S_END_TOL = 1e-9
Y_RTOL = 1e-8
SD_RTOL = 1e-8
SD_FLOOR = 5e-2
#: the reference (integrate_backward picks the native engine by default)
PYTHON = IntegrationOptions(engine="python")



@pytest.fixture(scope="module")
def panda():
    """The corpus Panda spline: chord knots, joint velocity and acceleration limits."""
    return corpus.build(corpus.case_by_name("panda_20")).problem()


def _compare(problem, s0, sd0, lam, s_stop=0.0, tangents=None):
    """Both engines from (s0, sd0); returns the largest differences seen."""
    got = backward_extreme(problem, s0, sd0, lam, s_stop, tangents=tangents)
    ref = integrate_backward(problem, s0, sd0, lam, s_stop, PYTHON,
                             tangents=None if tangents is None else np.asarray(tangents))
    where = f"s0={s0!r}, sd0={sd0!r}, lam={lam}"
    assert got.end == ref.end, where
    assert abs(got.s_end - ref.s_end) <= S_END_TOL, where
    assert got.s_start == s0 and got.sd_start == sd0
    lo = max(got.s_end, ref.s_end)
    s = np.linspace(lo, s0, 1001)
    y, y_ref = got.solution(s)[0], ref.solution(s)[0]
    dy = float(np.max(np.abs(y - y_ref) / (1.0 + np.abs(y_ref))))
    assert dy <= Y_RTOL, where
    sd, sd_ref = ExtremeTrajectory(**got.fields()).sd(s), ref.sd(s)
    fast = sd_ref >= SD_FLOOR
    dsd = float(np.max(np.abs(sd - sd_ref)[fast] / (1.0 + sd_ref[fast]), initial=0.0))
    assert dsd <= SD_RTOL, where
    assert abs(got.sd_end - ref.sd_end) <= max(SD_RTOL * (1 + ref.sd_end), 1e-4), where
    return got, ref


# ------------------------------------------------------------------ the paper's line
@pytest.mark.parametrize("sd0", [2.0, 4.0])
@pytest.mark.parametrize("lam", [0.0, 1.0])
def test_paper_target_ends(paper, sd0, lam):
    """From the top and bottom of the target {s = 0.9, ṡ in [2, 4]} (Section VI)."""
    got, _ = _compare(paper, 0.9, sd0, lam)
    assert got.end in ("upper", "lower")
    assert got.s_steps[0] == 0.9 and got.s_steps[-1] == got.s_end
    assert np.all(np.diff(got.s_steps) < 0)


def test_paper_random_starts(paper):
    rng = np.random.default_rng(11)
    for _ in range(6):
        s0 = float(rng.uniform(0.1, 1.0))
        lo, up = paper.xset.bounds_sq_point(s0)
        sd0 = float(np.sqrt(lo + rng.uniform(0.02, 0.98) * (up - lo)))
        for lam in (0.0, 1.0, 0.4):
            _compare(paper, s0, sd0, lam)


def test_stop_and_tangents(paper):
    """s_stop > 0 ends at "stop" exactly there; tangent points are honoured."""
    got, _ = _compare(paper, 0.9, 3.0, 0.0, s_stop=0.85)
    assert got.end == "stop" and got.s_end == 0.85
    _compare(paper, 0.9, 2.0, 0.0, tangents=[0.5, 0.3, 0.7])


@pytest.mark.parametrize("lam", [0.0, 1.0])
def test_start_on_the_upper_boundary(paper, lam):
    """A start on V^u: leaves at once where the flow points out of X, as the reference."""
    s0 = 0.6
    sd0 = float(np.sqrt(paper.xset.bounds_sq_point(s0)[1]))
    got, ref = _compare(paper, s0, sd0, lam)
    if ref.s_end == s0:
        assert got.s_end == s0 and got.s_steps.size == 1
        assert ExtremeTrajectory(**got.fields()).sd(np.array([s0]))[0] == pytest.approx(
            sd0, rel=1e-12)


# ------------------------------------------------------------------ planner splines
def _random_starts(problem, lams, n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        s0 = float(rng.uniform(0.15, 1.0))
        lo, up = problem.xset.bounds_sq_point(s0)
        sd0 = float(np.sqrt(lo + rng.uniform(0.05, 0.95) * (up - lo)))
        for lam in lams:
            _compare(problem, s0, sd0, lam)


def test_acceleration_rows(xarm_accel):
    assert xarm_accel.rows.n_blocks == 1 and supports(xarm_accel)
    _random_starts(xarm_accel, (0.0, 1.0, 0.3), 5, 3)


def test_velocity_and_acceleration_limits(panda):
    assert panda.rows.n_blocks == 1 and len(panda.limits) == 1 and supports(panda)
    _random_starts(panda, (0.0, 1.0), 4, 5)


# ------------------------------------------------------------------ the result object
def test_result_is_an_extreme_trajectory(paper):
    got = backward_extreme(paper, 0.9, 3.0, 1.0)
    assert got.solution(0.5).shape == (1,)
    s = np.linspace(got.s_end, got.s_start, 7)
    assert got.solution(s).shape == (1, 7)
    as_ref = ExtremeTrajectory(**got.fields())  # what integrate_backward returns
    np.testing.assert_array_equal(as_ref.sd(s), np.sqrt(np.maximum(got.solution(s)[0], 0.0)))
    assert as_ref.knots().size == 4 * (got.s_steps.size - 1) + 1
    # y and dy/ds at the steps are those of the dense output and of 2u
    np.testing.assert_allclose(got.solution(got.s_steps)[0], got.y_steps, rtol=1e-13)
    D, A = paper.accel_bounds(got.s_steps[:-1], np.sqrt(np.maximum(got.y_steps[:-1], 0)))
    np.testing.assert_allclose(got.dy_steps[:-1], 2.0 * A, rtol=1e-9)


def test_options_are_read(paper):
    """A looser rtol takes fewer steps and still ends alike."""
    tight = backward_extreme(paper, 0.9, 2.0, 0.0)
    loose = backward_extreme(paper, 0.9, 2.0, 0.0, options=IntegrationOptions(rtol=1e-6,
                                                                                atol=1e-6))
    assert loose.end == tight.end
    assert loose.n_rhs < tight.n_rhs
    assert abs(loose.s_end - tight.s_end) < 1e-4


def test_threads(paper):
    """The GIL is released: trajectories in threads equal the serial ones."""
    starts = [(0.9, 2.0, 0.0), (0.9, 4.0, 1.0), (0.7, 1.0, 0.0)]
    want = [backward_extreme(paper, *x) for x in starts]
    out: dict[int, object] = {}
    threads = [threading.Thread(target=lambda k=k: out.__setitem__(
        k, backward_extreme(paper, *starts[k]))) for k in range(len(starts))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for k, w in enumerate(want):
        np.testing.assert_array_equal(out[k].s_steps, w.s_steps)  # type: ignore[attr-defined]


# ------------------------------------------------------------------ errors
def _raises(field: str, value: str, fn, *args, **kwargs) -> None:
    with pytest.raises(InvalidInputError) as info:
        fn(*args, **kwargs)
    assert info.value.field == field, str(info.value)
    assert str(info.value).startswith(f"{field}: ")
    assert value in str(info.value), str(info.value)


@pytest.mark.parametrize("args, field, value", [
    ((np.nan, 2.0, 0.0), "s0", "nan"),
    ((1.5, 2.0, 0.0), "s0", "1.5"),
    ((0.9, -1.0, 0.0), "sd0", "-1"),
    ((0.9, np.inf, 0.0), "sd0", "inf"),
    ((0.9, 2.0, 2.0), "lam", "2"),
    ((0.9, 2.0, np.nan), "lam", "nan"),
    ((0.9, 2.0, 0.0, 0.95), "s_stop", "0.95"),
    ((0.9, 2.0, 0.0, -0.5), "s_stop", "-0.5"),
    (("x", 2.0, 0.0), "s0", "'x'"),
])
def test_bad_arguments(paper, args, field, value):
    _raises(field, value, backward_extreme, paper, *args)


def test_bad_options(paper):
    class Opt:
        rtol, atol, max_step = -1.0, 1e-10, 0.05
    _raises("options.rtol", "-1", backward_extreme, paper, 0.9, 2.0, 0.0, options=Opt())
    Opt.rtol, Opt.max_step = 1e-10, 0.0
    _raises("options.max_step", "0", backward_extreme, paper, 0.9, 2.0, 0.0, options=Opt())
    _raises("tangents", "nan", backward_extreme, paper, 0.9, 2.0, 0.0, tangents=[np.nan])
    _raises("options.max_steps", "0", backward_extreme, paper, 0.9, 2.0, 0.0, max_steps=0)


def test_unsupported_problem():
    """A kinetic-energy cap is evaluated in Python: refused, naming the limit."""
    pb = corpus.build(corpus.case_by_name("planar2r_arc")).problem()
    assert not supports(pb)
    _raises("problem", "KineticEnergyLimit", backward_extreme, pb, 0.5, 0.1, 0.0)


def test_step_budget(paper):
    with pytest.raises(IntegrationError, match="more than 3 steps"):
        backward_extreme(paper, 0.9, 2.0, 0.0, max_steps=3)


def test_ctrl_c_interrupts_a_long_call(paper):
    """A pending SIGINT ends a long native call with KeyboardInterrupt within 0.1 s."""
    class Tiny:  # ~1e6 steps: seconds of work
        rtol, atol, max_step = 1e-10, 1e-10, 1e-6
    fired: list[float] = []

    def interrupt() -> None:
        time.sleep(0.2)
        fired.append(time.perf_counter())
        _thread.interrupt_main()

    t = threading.Thread(target=interrupt)
    t.start()
    with pytest.raises(KeyboardInterrupt):
        backward_extreme(paper, 1.0, 0.5, 0.0, options=Tiny(), max_steps=10**7)
        time.sleep(5.0)  # not reached when the native call answers
    latency = time.perf_counter() - fired[0]
    t.join()
    assert latency < 0.1, latency


def test_tolerances_are_the_reference_ones():
    from kinoreach import tolerances
    core = engine.native()
    assert core.MODE_TIE_RTOL == tolerances.MODE_TIE_RTOL
    assert core.SLOPE_STEP == tolerances.SLOPE_STEP
