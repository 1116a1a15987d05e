"""The native set kernels (kinoreach.engine.sets, cpp/bind_sets.cpp) against the NumPy
reference, bit for bit.

The boundary table, the kink search, condition (21) (S with known and with general
candidates), the one-sided slopes of C_u and C_l and the slice bounds of Algorithm 2
are evaluated by the same operations in the same order in both engines (the build
forbids fused multiply-adds), so on closed-form problems (the corpus, random planner
paths, a problem with joint acceleration rows, the paper's UR5 line) their values are
equal, not close: any reordering of a sum or a different tie rule breaks these tests.
Whole sets computed with the native kernels and with the reference kernels (the same
native trajectories) are equal too; the sets of the two engines (kernels and
trajectories) are compared to the integration tolerance in test_native_sets.py.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import kinoreach as kr
from helpers import native_or_skip
from kinoreach import engine
from kinoreach.engine import sets
from kinoreach.errors import InvalidInputError
from kinoreach.reachavoid import algorithm2, condition
from kinoreach.xset import kinks, table

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import corpus

native_or_skip()

EPS = 1e-3
_CASES = [c.name for c in corpus.cases() if c.name != "planar2r_arc"]
#: the modules that take the native kernels (columns_for), for the reference runs
_USERS = (table, kinks, condition, algorithm2)


def _problems():
    """(name, fresh-problem factory, target) of the corpus and four random planner paths
    (UR5 and Panda, benchmarks/stress_planner_paths.py)."""
    import stress_planner_paths as spp

    out = []
    for name in _CASES:
        built = corpus.build(corpus.case_by_name(name))
        out.append((name, built.problem, built.target))
    seen: set[int] = set()
    for case in spp.build_cases(2311, 8, ("ur5", "panda")):
        if case.problem is None or case.eps != EPS or id(case.problem.path) in seen:
            continue
        seen.add(id(case.problem.path))
        robot, path = case.problem.robot, case.problem.path
        out.append((case.name.split("/target")[0],
                    lambda r=robot, p=path: kr.Problem(r, p, joint_velocity_limits=None),
                    case.target))
        if len(seen) == 4:
            break
    return out


PROBLEMS = _problems()
IDS = [p[0] for p in PROBLEMS]


def _reference(monkeypatch) -> None:
    """The reference kernels for the rest of the test (the same native trajectories)."""
    for mod in _USERS:
        monkeypatch.setattr(mod, "columns_for", lambda xset: None)


@pytest.mark.parametrize("entry", PROBLEMS, ids=IDS)
def test_table_and_kinks_are_the_reference_bit_for_bit(entry):
    _, make, _ = entry
    problem = make()
    if sets.columns_for(problem.xset) is None:
        pytest.skip("not a closed-form problem")
    got = problem.table()
    assert got.native is not None
    with sets.scope("python"):  # the reference's table and kink search on the same X
        ref = table.BoundaryTable(problem.xset, got.n)
        assert ref.native is None
        ref_kinks = [kinks.find_kinks(problem.xset, ref, problem.limits, side, 0.0, 1.0)
                     for side in ("upper", "lower")]
        ref_slopes = [ref.with_slope(side)[1:] for side in ("upper", "lower")]
    for a, b in zip(got.envelopes(), ref.envelopes()):
        np.testing.assert_array_equal(a, b)
    for name in ("q", "dq", "ddq", "M", "C", "g"):
        np.testing.assert_array_equal(getattr(got.sample, name), getattr(ref.sample, name))
    for k, side in enumerate(("upper", "lower")):
        np.testing.assert_array_equal(got.columns.side(side), ref.columns.side(side))
        np.testing.assert_array_equal(got.active(side), ref.active(side))
        np.testing.assert_array_equal(problem.kinks(side), ref_kinks[k])
        for a, b in zip(got.with_slope(side)[1:], ref_slopes[k]):
            np.testing.assert_array_equal(a, b)


def _points(problem, side):
    rng = np.random.default_rng(5)
    s = np.concatenate([rng.uniform(0.01, 0.99, 200),
                        np.asarray(problem.path.breakpoints(), dtype=float),
                        problem.kinks(side)])
    return np.sort(s[(s > 1e-4) & (s < 1.0 - 1e-4)])


@pytest.mark.parametrize("entry", PROBLEMS, ids=IDS)
def test_condition_and_slopes_are_the_reference_bit_for_bit(entry):
    _, make, _ = entry
    problem = make()
    nat = sets.columns_for(problem.xset)
    if nat is None:
        pytest.skip("not a closed-form problem")
    for side in ("upper", "lower"):
        s = _points(problem, side)
        for direction in ("right", "left"):
            smp, c, m = problem.xset.boundary_with_slope(side, s, direction)
            c_nat, m_nat = nat.boundary_slopes(s, side, direction)
            np.testing.assert_array_equal(c_nat, c)
            np.testing.assert_array_equal(m_nat, m)
            S = condition._condition(problem, side, smp, c, m)
            np.testing.assert_array_equal(nat.condition_s(s, side, direction), S)
            cols = problem.xset.candidates.side(side, problem.sample(s))
            cand = cols.argmin(axis=1) if side == "upper" else cols.argmax(axis=1)
            known = problem.layout.is_pair(side, cand) if side == "upper" else cand == 0
            if known.any():
                ref = condition._condition(problem, side, *problem.xset.known_candidate_with_slope(
                    side, s[known], cand[known], direction))
                got = nat.condition_known(s[known], cand[known], side, direction)
                np.testing.assert_array_equal(got, ref)
        lo, up = problem.bounds_sq_at(problem.xset.one_sided_sample(s, "left"), check=False)
        lo_n, up_n = nat.bounds_sq(s, "left")
        np.testing.assert_array_equal(lo_n, lo)
        np.testing.assert_array_equal(up_n, up)


@pytest.mark.parametrize("entry", PROBLEMS, ids=IDS)
def test_sets_with_native_kernels_are_the_reference_kernels_sets(entry, monkeypatch):
    _, make, target = entry
    got = kr.reach_avoid_set(make(), target, EPS)
    _reference(monkeypatch)
    ref = kr.reach_avoid_set(make(), target, EPS)
    assert got.situation == ref.situation
    assert got.s_min == ref.s_min
    assert got.interval_counts() == ref.interval_counts()
    for side in ("upper", "lower"):
        assert [(iv.s_lo, iv.s_hi, iv.kind) for iv in got.intervals[side]] == \
            [(iv.s_lo, iv.s_hi, iv.kind) for iv in ref.intervals[side]]
    s = np.linspace(got.s_min, target.s, 2001)
    np.testing.assert_array_equal(got.upper(s), ref.upper(s))
    np.testing.assert_array_equal(got.lower(s), ref.lower(s))


def test_acceleration_rows_and_the_paper_line_agree(paper, xarm_accel):
    for problem in (paper, xarm_accel):
        nat = sets.columns_for(problem.xset)
        assert nat is not None
        for side in ("upper", "lower"):
            s = _points(problem, side)
            smp, c, m = problem.xset.boundary_with_slope(side, s, "right")
            np.testing.assert_array_equal(nat.boundary_slopes(s, side)[1], m)
            np.testing.assert_array_equal(nat.condition_s(s, side),
                                          condition._condition(problem, side, smp, c, m))
            cols = problem.xset.candidates.side(side, problem.sample(s))
            np.testing.assert_array_equal(nat.columns(s, side), cols)
            np.testing.assert_array_equal(nat.active(s, side),
                                          cols.argmin(1) if side == "upper" else cols.argmax(1))


def test_python_scope_and_unsupported_problems_run_the_reference():
    built = corpus.build(corpus.case_by_name("ur5_line"))
    problem = built.problem()
    with sets.scope("python"):
        assert sets.columns_for(problem.xset) is None
    assert sets.columns_for(problem.xset) is not None
    arc = corpus.build(corpus.case_by_name("planar2r_arc")).problem()  # an energy cap
    assert sets.columns_for(arc.xset) is None
    assert arc.table().native is None
    ref = kr.reach_avoid_set(built.problem(), built.target, EPS,
                             options=kr.IntegrationOptions(engine="python"))
    assert ref.problem.table().native is None


def test_bad_input_is_an_invalid_input_error_naming_the_field():
    built = corpus.build(corpus.case_by_name("ur5_line"))
    nat = sets.columns_for(built.problem().xset)
    assert nat is not None
    cases = [
        (lambda: nat.columns(np.array([0.5, 1.5]), "upper"), "s"),
        (lambda: nat.columns(np.array([np.nan]), "upper"), "s"),
        (lambda: nat.columns(np.array([0.5]), "middle"), "side"),
        (lambda: nat.pair_difference(np.array([0.5]), np.array([36]), np.array([0])), "ka"),
        (lambda: nat.row_inertia(np.array([0.5]), np.array([-1])), "rows"),
        (lambda: nat.condition_known(np.array([0.5]), np.array([1]), "lower", "right"),
         "cand"),
        (lambda: nat.condition_s(np.array([0.5]), "upper", "up"), "direction"),
        (lambda: nat.boundary_slopes(np.array([nat.s_hi - 1e-6]), "upper", "right"), "s"),
        (lambda: nat.pair_difference_roots(np.array([0.1]), np.array([0.2, 0.3]),
                                           np.array([1.0]), np.array([-1.0]),
                                           np.array([0]), np.array([1]), 1e-14), "b"),
        (lambda: nat.row_inertia_roots(np.array([0.1]), np.array([0.2]), np.array([1.0]),
                                       np.array([-1.0]), np.array([0]), 0.0), "xtol"),
    ]
    for call, field in cases:
        with pytest.raises(InvalidInputError) as exc:
            call()
        assert exc.value.field == field, (field, str(exc.value))
    assert engine.available()


def test_other_row_layouts_run_the_reference():
    from types import SimpleNamespace

    from kinoreach.engine import extreme

    problem = corpus.build(corpus.case_by_name("panda_20")).problem()  # acceleration rows
    rows = problem.rows
    assert sets.row_layout_supported(rows)
    # a second block of torque rows (say, another payload's) beside the acceleration rows
    extra = SimpleNamespace(nv=rows.nv, n_blocks=rows.n_blocks, accel=rows.accel,
                            n_rows=rows.n_rows + rows.nv, is_constant=True,
                            tau_min=np.concatenate([rows.tau_min, rows.tau_min[:rows.nv]]))
    assert not sets.row_layout_supported(extra)
    xset = SimpleNamespace(closed_form=True, cache=problem.dynamics_cache,
                           candidates=SimpleNamespace(rows=extra, limits=()))
    assert sets.columns_for(xset) is None
    fake = SimpleNamespace(xset=xset, dynamics_cache=problem.dynamics_cache, rows=extra,
                           limits=())
    assert "torque rows" in extreme.refusal(fake, 0.9, 0.0)


def test_tolerances_are_the_reference_ones():
    from kinoreach import tolerances
    from kinoreach._util import roots

    core = engine.native()
    assert core.TIE_RTOL == tolerances.TIE_RTOL
    assert core.TIE_FLOOR == tolerances.TIE_FLOOR
    assert core.SLOPE_SPREAD_RTOL == tolerances.SLOPE_SPREAD_RTOL
    assert core.SLOPE_STEP == tolerances.SLOPE_STEP == sets._SLOPE_STEP
    assert core.ROOT_SLOW_ITERATIONS == roots.SLOW_ITERATIONS
    assert core.ROOT_SLOW_TIMES == roots.SLOW_TIMES
