"""The native kernels against the NumPy reference (differential tests), and their errors.

The reference is the code the rest of kinoreach runs: DynamicsCache.values /
derivatives, and the array functions of kinoreach.xset.candidates on the rows of
AffineRows. The native kernels perform the same floating-point operations in the
same order (no fused multiply-add), so they agree to the last bit on the machines
measured; the tolerances asserted here (1e-13 for the cache, 1e-12 for D, A and the
envelope) leave room for a compiler that rounds otherwise, and no more.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from helpers import native_or_skip
from kinoreach import engine, tolerances
from kinoreach.errors import InvalidInputError
from kinoreach.model.dynamics import DynamicsCache
from kinoreach.model.limits import ConstantTorqueLimit, JointAccelerationLimit, JointVelocityLimit
from kinoreach.xset.candidates import (
    AffineRows,
    accel_bounds,
    accel_candidates,
    torque_sq_envelope,
)

native_or_skip()

VALUES_RTOL = 1e-13
BOUNDS_RTOL = 1e-12


@pytest.fixture(params=["paper", "xarm_accel"])
def problem(request):
    return request.getfixturevalue(request.param)


def _points(cache: DynamicsCache, rng: np.random.Generator, n: int = 400) -> np.ndarray:
    """Random s in [0, 1], every panel start inside it, 0, 1 and the cache's ends."""
    starts = cache.starts[(cache.starts >= 0.0) & (cache.starts <= 1.0)]
    return np.concatenate([rng.uniform(0.0, 1.0, n), starts, [0.0, 1.0, cache.s_lo, cache.s_hi]])


def _scaled_error(a: np.ndarray, b: np.ndarray) -> float:
    """Largest |a − b| per column relative to the column's largest magnitude."""
    scale = np.maximum(np.abs(b).max(axis=0), 1e-300)
    return float((np.abs(a - b) / scale).max())


def _same(native: np.ndarray, ref: np.ndarray, rtol: float) -> None:
    assert native.shape == ref.shape
    assert np.array_equal(np.isinf(native), np.isinf(ref))
    assert np.array_equal(np.signbit(native[np.isinf(native)]), np.signbit(ref[np.isinf(ref)]))
    assert not np.isnan(native).any()
    fin = np.isfinite(ref)
    np.testing.assert_allclose(native[fin], ref[fin], rtol=rtol, atol=0.0)


# ------------------------------------------------------------------ real problems
@pytest.mark.parametrize("side", ["right", "left"])
def test_cache_values_and_derivatives(problem, side):
    cache = problem.dynamics_cache
    assert cache is not None
    dyn = engine.load_dynamics(cache)
    assert dyn.nv == problem.robot.nv
    s = _points(cache, np.random.default_rng(0))
    got = dyn.values(s, side)
    want = cache.values(s, side)
    assert _scaled_error(got, want) <= VALUES_RTOL
    d = cache.derivatives(s, side)
    got_d = dyn.derivatives(s, side)
    assert _scaled_error(got_d, np.concatenate([d.M, d.C, d.g], axis=1)) <= VALUES_RTOL


def test_one_sided_slopes_differ_at_a_breakpoint(xarm_accel):
    """At a knot of a cubic spline the third derivative of q jumps, and with it dC/ds
    (C = M_L q'' + ...): "left" and "right" give the two one-sided slopes, as the
    reference does (a kernel that ignored the side would give one of them twice)."""
    cache = xarm_accel.dynamics_cache
    knot = float(np.asarray(xarm_accel.path.breakpoints())[1])
    dyn = engine.load_dynamics(cache)
    nv = dyn.nv
    left, right = dyn.derivatives([knot], "left"), dyn.derivatives([knot], "right")
    assert np.abs(left[0, nv:2 * nv] - right[0, nv:2 * nv]).max() > 1e-3 * np.abs(right).max()
    for side, got in (("left", left), ("right", right)):
        d = cache.derivatives(np.array([knot]), side)
        assert _scaled_error(got, np.concatenate([d.M, d.C, d.g], axis=1)) <= VALUES_RTOL


def _reference_rows(problem, s, sd=None):
    rows = problem.rows
    return rows, rows.sample(problem.dynamics_cache.sample(s))


def test_accel_bounds_and_candidates(problem):
    cache = problem.dynamics_cache
    dyn = engine.load_dynamics(cache)
    rng = np.random.default_rng(1)
    s = _points(cache, rng)
    sd = rng.uniform(0.0, 4.0, s.size)
    sd[:5] = 0.0
    rows, rsmp = _reference_rows(problem, s)
    n_blocks = rows.n_blocks
    D, A = engine.accel_bounds(dyn, s, sd, rows.tau_min, rows.tau_max, n_blocks)
    D_ref, A_ref = accel_bounds(rsmp, sd, rows)
    _same(D, D_ref, BOUNDS_RTOL)
    _same(A, A_ref, BOUNDS_RTOL)
    Di, Ai = engine.accel_candidates(dyn, s, sd, rows.tau_min, rows.tau_max, n_blocks)
    Di_ref, Ai_ref = accel_candidates(rsmp, sd, rows)
    _same(Di, Di_ref, BOUNDS_RTOL)
    _same(Ai, Ai_ref, BOUNDS_RTOL)
    assert Di.shape == (s.size, rows.n_rows)


def test_zero_inertia_rows_match(paper):
    """Near a zero of some M_i the row leaves D and A in both engines alike."""
    cache = paper.dynamics_cache
    dyn = engine.load_dynamics(cache)
    s = np.linspace(0.0, 1.0, 20001)
    M = cache.values(s)[:, 18:24]
    k = np.flatnonzero(np.diff(np.sign(M), axis=0).any(axis=1))
    assert k.size, "the paper's line has zero-inertia points"
    # bisect one sign change of one M_i down to the zero-inertia band
    i = int(np.flatnonzero(np.diff(np.sign(M[k[0]:k[0] + 2]), axis=0)[0])[0])
    a, b = s[k[0]], s[k[0] + 1]
    for _ in range(80):
        mid = 0.5 * (a + b)
        if np.sign(cache.values(np.array([mid]))[0, 18 + i]) == np.sign(M[k[0], i]):
            a = mid
        else:
            b = mid
    pts = np.array([a, b])
    rows, rsmp = _reference_rows(paper, pts)
    Di, Ai = engine.accel_candidates(dyn, pts, [1.0, 1.0], rows.tau_min, rows.tau_max)
    Di_ref, Ai_ref = accel_candidates(rsmp, np.ones(2), rows)
    assert np.isinf(Di_ref[:, i]).all()  # the test reaches the rule
    _same(Di, Di_ref, BOUNDS_RTOL)
    _same(Ai, Ai_ref, BOUNDS_RTOL)


def test_torque_sq_envelope(problem):
    cache = problem.dynamics_cache
    dyn = engine.load_dynamics(cache)
    s = _points(cache, np.random.default_rng(2))
    rows, rsmp = _reference_rows(problem, s)
    beta_floor = problem.beta_floor
    lo, up = engine.torque_sq_envelope(dyn, s, rows.tau_min, rows.tau_max, rows.n_blocks,
                                       beta_floor)
    lo_ref, up_ref = torque_sq_envelope(rsmp, rows.tau_min, rows.tau_max, beta_floor)
    _same(lo, lo_ref, BOUNDS_RTOL)
    _same(up, up_ref, BOUNDS_RTOL)
    assert np.isfinite(up).all() and (lo <= up).all()


def test_joint_velocity_columns(problem):
    cache = problem.dynamics_cache
    dyn = engine.load_dynamics(cache)
    s = _points(cache, np.random.default_rng(3))
    v = np.linspace(0.5, 2.0, dyn.nv)
    v[-1] = np.inf
    got = engine.joint_velocity_sq(dyn, s, v)
    want = JointVelocityLimit(v).upper_sq(None, None, cache.sample(s))
    _same(got, want, BOUNDS_RTOL)


def test_threads_share_a_cache(paper):
    """The GIL is released in the loop: threads on one cache give the serial result."""
    dyn = engine.load_dynamics(paper.dynamics_cache)
    rows = paper.rows
    s = np.random.default_rng(4).uniform(0.0, 1.0, 20000)
    sd = np.full(s.size, 0.5)
    want = engine.accel_bounds(dyn, s, sd, rows.tau_min, rows.tau_max)
    out: list[tuple[np.ndarray, np.ndarray]] = []
    threads = [threading.Thread(target=lambda: out.append(
        engine.accel_bounds(dyn, s, sd, rows.tau_min, rows.tau_max))) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(out) == 3
    for D, A in out:
        assert np.array_equal(D, want[0]) and np.array_equal(A, want[1])


# ------------------------------------------------------------------ synthetic caches
def _synthetic_cache(coef: np.ndarray, widths: np.ndarray, s0: float) -> DynamicsCache:
    """A DynamicsCache on given polynomials, without a robot (the evaluation methods
    read only these attributes)."""
    cache = object.__new__(DynamicsCache)
    cache.degree = coef.shape[0] - 1
    cache.nv = coef.shape[2] // 6
    cache.coef = np.ascontiguousarray(coef)
    cache.starts = s0 + np.concatenate([[0.0], np.cumsum(widths)[:-1]])
    cache.half = widths / 2
    cache.centres = cache.starts + cache.half
    cache.s_lo = float(cache.starts[0])
    cache.s_hi = float(cache.starts[-1] + widths[-1])
    cache._dcoef = None
    return cache


@st.composite
def synthetic(draw):
    nv = draw(st.integers(1, 3))
    degree = draw(st.integers(1, 6))
    n_panels = draw(st.integers(1, 5))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    coef = rng.normal(0.0, 3.0, (degree + 1, n_panels, 6 * nv))
    if draw(st.booleans()):  # an exact zero of some M_i: a zero-inertia row
        coef[:, rng.integers(n_panels), 3 * nv + rng.integers(nv)] = 0.0
    widths = rng.uniform(0.05, 0.6, n_panels)
    cache = _synthetic_cache(coef, widths, float(rng.uniform(-1.0, 0.5)))
    n_blocks = draw(st.integers(0, 2))
    tau = rng.uniform(0.5, 20.0, nv)
    accel = [JointAccelerationLimit(rng.uniform(0.5, 5.0, nv), -rng.uniform(0.5, 5.0, nv))
             for _ in range(n_blocks)]
    rows = AffineRows(ConstantTorqueLimit(-tau, tau * rng.uniform(0.5, 1.5, nv)), accel, nv)
    s = np.concatenate([rng.uniform(cache.s_lo, cache.s_hi, 40), cache.starts, [cache.s_hi]])
    sd = rng.uniform(0.0, 3.0, s.size)
    return cache, rows, s, sd


@given(synthetic())
def test_synthetic_caches(case):
    cache, rows, s, sd = case
    dyn = engine.load_dynamics(cache)
    for side in ("right", "left"):
        assert _scaled_error(dyn.values(s, side), cache.values(s, side)) <= VALUES_RTOL
        d = cache.derivatives(s, side)
        assert _scaled_error(dyn.derivatives(s, side),
                             np.concatenate([d.M, d.C, d.g], axis=1)) <= VALUES_RTOL
    rsmp = rows.sample(cache.sample(s))
    D, A = engine.accel_bounds(dyn, s, sd, rows.tau_min, rows.tau_max, rows.n_blocks)
    D_ref, A_ref = accel_bounds(rsmp, sd, rows)
    _same(D, D_ref, BOUNDS_RTOL)
    _same(A, A_ref, BOUNDS_RTOL)
    lo, up = engine.torque_sq_envelope(dyn, s, rows.tau_min, rows.tau_max, rows.n_blocks)
    lo_ref, up_ref = torque_sq_envelope(rsmp, rows.tau_min, rows.tau_max)
    _same(lo, lo_ref, BOUNDS_RTOL)
    _same(up, up_ref, BOUNDS_RTOL)


# ------------------------------------------------------------------ errors
@pytest.fixture(scope="module")
def small():
    rng = np.random.default_rng(5)
    cache = _synthetic_cache(rng.normal(size=(4, 3, 12)), np.array([0.3, 0.3, 0.4]), 0.0)
    return cache, engine.load_dynamics(cache)


def _raises(field: str, value: str, fn, *args, **kwargs) -> InvalidInputError:
    with pytest.raises(InvalidInputError) as info:
        fn(*args, **kwargs)
    assert info.value.field == field, str(info.value)
    assert str(info.value).startswith(f"{field}: ")
    assert value in str(info.value), str(info.value)
    return info.value


TAU = (np.array([-1.0, -2.0]), np.array([1.0, 2.0]))


@pytest.mark.parametrize("s, sd, field, value", [
    ([0.5, np.nan], [1.0, 1.0], "s", "nan"),
    ([0.5, np.inf], [1.0, 1.0], "s", "inf"),
    ([], [], "s", "empty"),
    ([0.5, 1.5], [1.0, 1.0], "s", "1.5"),
    ([-0.25], [1.0], "s", "-0.25"),
    ([[0.5]], [1.0], "s", "2 dimensions"),
    ([0.5, 0.6], [1.0], "sd", "got 1"),
    ([0.5], [np.nan], "sd", "nan"),
    ([0.5], [1e200], "sd", "overflows"),
    (["a"], [1.0], "s", "numbers"),
])
def test_bad_states(small, s, sd, field, value):
    _, dyn = small
    _raises(field, value, engine.accel_bounds, dyn, s, sd, *TAU)


def test_bad_limits_and_options(small):
    _, dyn = small
    s, sd = [0.5], [1.0]
    _raises("tau_min", "got 3", engine.accel_bounds, dyn, s, sd, [-1.0, -1.0, -1.0], TAU[1])
    _raises("tau_min", "row 1", engine.accel_bounds, dyn, s, sd, [-1.0, 3.0], TAU[1])
    _raises("tau_max", "nan", engine.accel_bounds, dyn, s, sd, TAU[0], [1.0, np.nan])
    _raises("tau_min", "got 2", engine.accel_bounds, dyn, s, sd, *TAU, n_blocks=1)
    _raises("n_blocks", "-1", engine.accel_bounds, dyn, s, sd, *TAU, n_blocks=-1)
    _raises("beta_floor", "-1", engine.torque_sq_envelope, dyn, s, *TAU, beta_floor=-1.0)
    _raises("v_max", "-2", engine.joint_velocity_sq, dyn, s, [1.0, -2.0])
    _raises("v_max", "got 3", engine.joint_velocity_sq, dyn, s, [1.0, 1.0, 1.0])
    _raises("side", "'up'", dyn.values, s, "up")
    _raises("s", "1.5", dyn.derivatives, [1.5])


@pytest.mark.parametrize("attr, edit, field, value", [
    ("coef", lambda c: c.__setitem__((0, 1, 2), np.nan), "cache.coef", "nan"),
    ("coef", lambda c: c[:, :2], "cache.starts", "expected 2"),
    ("coef", lambda c: c[0], "cache.coef", "3-d"),
    ("starts", lambda a: a[::-1].copy(), "cache.starts", "increase"),
    ("half", lambda a: -a, "cache.half", "> 0"),
    ("centres", lambda a: a[:2], "cache.centres", "expected 3"),
])
def test_bad_caches(small, attr, edit, field, value):
    cache, _ = small
    bad = _synthetic_cache(cache.coef.copy(), 2 * cache.half, 0.0)
    arr = getattr(bad, attr)
    result = edit(arr)
    if result is not None:
        setattr(bad, attr, result)
    _raises(field, value, engine.load_dynamics, bad)


# ------------------------------------------------------------------ the seam
def test_choose():
    assert engine.choose() == "native"
    assert engine.choose("python") == "python"
    assert engine.choose("native") == "native"
    _raises("engine", "'numba'", engine.choose, "numba")


def test_tolerances_are_the_reference_ones():
    core = engine.native()
    assert core.ZERO_INERTIA_RTOL == tolerances.ZERO_INERTIA_RTOL
    assert core.BETA_SAMPLE_RTOL == tolerances.BETA_SAMPLE_RTOL
    assert core.ALPHA_RTOL == tolerances.ALPHA_RTOL
