"""Reach-avoid sets with the compiled engine against the NumPy reference.

``reach_avoid_set`` with ``IntegrationOptions(engine="native")`` and with
``engine="python"`` on the benchmark corpus (benchmarks/corpus.py) and on random
planner paths (benchmarks/stress_planner_paths.py): the same situation of Fig. 2, the
same s_min, and Z_u, Z_l on 2001 points of [s_min, c] within
``|Z − Z_ref| <= SET_RTOL (1 + |Z_ref|)`` (SET_RTOL = 1e-8; seen: <= 2.3e-9 on the
corpus at ε = 1e-3, <= 1.2e-9 on the 16 planner-path sets). Both engines integrate
y = ṡ² to rtol = atol = 1e-10 with different methods (the reference mostly by exact
frozen-row segments, the native one by DOP853), so the sets agree to the integration
tolerance, not to rounding. Also the seam's rules: which engine "auto" picks, and that
it falls back to the reference only on the native engine's documented limits.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

import kinoreach as kr
from kinoreach import engine
from kinoreach.engine import extreme as native
from kinoreach.errors import IntegrationError, InvalidInputError
from kinoreach.flow.backward import integrate_backward
from kinoreach.flow.options import IntegrationOptions

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import corpus

_REQUIRED = "site-packages" in (kr.__file__ or "") or bool(os.environ.get("KINOREACH_REQUIRE_NATIVE"))
if not engine.available():
    if _REQUIRED:
        raise ImportError("kinoreach is installed but kinoreach._core does not import")
    pytest.skip("kinoreach._core is not built (source checkout)", allow_module_level=True)

SET_RTOL = 1e-8
S_MIN_TOL = 1e-9
POINTS = 2001
EPS = 1e-3
NATIVE = IntegrationOptions(engine="native")
PYTHON = IntegrationOptions(engine="python")
#: the random planner paths (seed, paths): ur5, ur10, panda, xarm7 in turn
PLANNER = (2311, 8)


def _compare(problem_fn, target: kr.Target, eps: float) -> None:
    """Assert the native set equals the reference's to the integration tolerance."""
    ref = kr.reach_avoid_set(problem_fn(), target, eps, options=PYTHON)
    got = kr.reach_avoid_set(problem_fn(), target, eps, options=NATIVE)
    assert got.situation == ref.situation
    assert abs(got.s_min - ref.s_min) <= S_MIN_TOL
    s = np.linspace(max(got.s_min, ref.s_min), target.s, POINTS)
    for side in ("upper", "lower"):
        z, z_ref = getattr(got, side)(s), getattr(ref, side)(s)
        np.testing.assert_array_equal(np.isnan(z), np.isnan(z_ref))
        ok = ~np.isnan(z_ref)
        err = np.abs(z[ok] - z_ref[ok]) / (1.0 + np.abs(z_ref[ok]))
        assert err.max(initial=0.0) <= SET_RTOL, (side, float(err.max()))


_CORPUS = [c for c in corpus.cases() if c.name != "planar2r_arc"]


@pytest.mark.parametrize("case", _CORPUS, ids=[c.name for c in _CORPUS])
def test_corpus_sets_agree(case):
    built = corpus.build(case)
    assert native.supports(built.problem())
    _compare(built.problem, built.target, EPS)


def _planner_cases():
    import stress_planner_paths as spp

    seed, n = PLANNER
    return [c for c in spp.build_cases(seed, n, ("ur5", "ur10", "panda", "xarm7"))
            if c.problem is not None and c.eps == EPS and native.supports(c.problem)]


def test_planner_path_sets_agree():
    cases = _planner_cases()
    assert len(cases) >= 8  # the paths the planner could not make are not counted
    for case in cases:
        problem = case.problem
        _compare(lambda problem=problem: problem, case.target, case.eps)


def test_auto_is_native_where_supported():
    built = corpus.build(corpus.case_by_name("ur5_line"))
    a = kr.reach_avoid_set(built.problem(), built.target, EPS)  # the default options
    b = kr.reach_avoid_set(built.problem(), built.target, EPS, options=NATIVE)
    c = kr.reach_avoid_set(built.problem(), built.target, EPS, options=PYTHON)
    s = np.linspace(a.s_min, built.target.s, POINTS)
    np.testing.assert_array_equal(a.upper(s), b.upper(s))  # the same code: bit for bit
    assert not np.array_equal(a.upper(s), c.upper(s))  # the other engine: rounding apart


def test_unsupported_problem_is_the_reference_in_auto_and_refused_by_native():
    built = corpus.build(corpus.case_by_name("planar2r_arc"))  # a kinetic-energy limit
    assert not native.supports(built.problem())
    a = kr.reach_avoid_set(built.problem(), built.target, EPS)
    c = kr.reach_avoid_set(built.problem(), built.target, EPS, options=PYTHON)
    s = np.linspace(a.s_min, built.target.s, POINTS)
    np.testing.assert_array_equal(a.upper(s), c.upper(s))
    with pytest.raises(InvalidInputError, match="KineticEnergyLimit") as exc:
        kr.reach_avoid_set(built.problem(), built.target, EPS, options=NATIVE)
    assert exc.value.field == "options.engine"


@pytest.fixture(scope="module")
def ur5():
    return corpus.build(corpus.case_by_name("ur5_line")).problem()


def test_another_method_is_the_reference_in_auto(ur5, monkeypatch):
    def boom(*args, **kwargs):
        raise AssertionError("the native engine was called")

    monkeypatch.setattr(native, "backward_extreme", boom)
    t = integrate_backward(ur5, 0.9, 2.0, 0.0, options=IntegrationOptions(method="RK45"))
    assert t.end in ("upper", "lower", "start")
    with pytest.raises(InvalidInputError, match="RK45") as exc:
        integrate_backward(ur5, 0.9, 2.0, 0.0,
                           options=IntegrationOptions(method="RK45", engine="native"))
    assert exc.value.field == "options.engine"


def test_a_stall_falls_back_only_in_auto(ur5, monkeypatch):
    def stalled(*args, **kwargs):
        raise native.NativeStalled("s0: stalled (a test)")

    monkeypatch.setattr(native, "backward_extreme", stalled)
    ref = integrate_backward(ur5, 0.9, 2.0, 0.0, options=PYTHON)
    auto = integrate_backward(ur5, 0.9, 2.0, 0.0)
    assert (auto.end, auto.s_end) == (ref.end, ref.s_end)
    with pytest.raises(IntegrationError, match="stalled"):
        integrate_backward(ur5, 0.9, 2.0, 0.0, options=NATIVE)


def test_other_native_failures_are_raised_in_auto(ur5, monkeypatch):
    def failed(*args, **kwargs):
        raise IntegrationError("integration from s = 0.9: more than 200000 steps")

    monkeypatch.setattr(native, "backward_extreme", failed)
    with pytest.raises(IntegrationError, match="200000 steps"):
        integrate_backward(ur5, 0.9, 2.0, 0.0)


def test_s0_at_s_stop_is_the_reference_error_on_both_engines(ur5):
    for options in (NATIVE, PYTHON):
        with pytest.raises(IntegrationError, match="s0 > s_stop"):
            integrate_backward(ur5, 0.5, 1.0, 0.0, s_stop=0.5, options=options)


def test_engine_is_validated():
    with pytest.raises(InvalidInputError, match="options.engine") as exc:
        IntegrationOptions(engine="fortran")
    assert exc.value.field == "options.engine"
    assert IntegrationOptions().engine == "auto"
