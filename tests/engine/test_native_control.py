"""Differential tests of the compiled controller and closed-loop kernels against the
NumPy reference (cpp/include/kinoreach/controller.hpp, closed_loop.hpp).

Both evaluate the same formulas with the same operations in the same order (the build
forbids fused multiply-adds), so λ, the inner boundaries, the rows' coefficients and
F, dF/dy, the mode, D and A are compared bit for bit (NaN where the reference has NaN),
and a closed loop run by either engine is the same run: the same samples and t_final.
"""

from __future__ import annotations

import _thread
import pickle
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import kinoreach as kr
from helpers import native_or_skip
from kinoreach.errors import InvalidInputError
from kinoreach.motion import _native
from kinoreach.motion._collocation_field import _Field
from kinoreach.motion._collocation_grid import _stages
from kinoreach.motion.control import ActuationController, ConstantController

native_or_skip()

#: the reference's t = (s − s_k) / h overflows at the states far outside (s = ±1e300)
pytestmark = pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import corpus  # noqa: E402

EPS = 1e-3
#: the random planner paths (seed, paths) of the closed-loop comparison
PLANNER = (2311, 4)


def _pair(ctrl: ActuationController) -> tuple[ActuationController, ActuationController]:
    """The same table on the reference and on the compiled engine."""
    kw = dict(s=ctrl.s, upper_sq=ctrl.upper_sq, lower_sq=ctrl.lower_sq, band=ctrl.band,
              upper_slope=ctrl.upper_slope, lower_slope=ctrl.lower_slope)
    return ActuationController(**kw, engine="python"), ActuationController(**kw, engine="native")


def _states(ctrl: ActuationController, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """States across R_ε and around it: in the table's range and past its ends, on
    and beyond both boundaries, at knots, and non-finite values of s and ṡ."""
    rng = np.random.default_rng(seed)
    lo, hi = float(ctrl.s[0]), float(ctrl.s[-1])
    s = rng.uniform(lo - 0.05, hi + 0.05, n)
    s[: n // 10] = rng.choice(ctrl.s, n // 10)  # exactly at knots
    zu, zl = ActuationController.inner_boundaries(ctrl, s)
    sd = zl + rng.uniform(-0.3, 1.3, n) * (zu - zl)
    sd[n // 10: n // 5] = rng.uniform(-1.0, 10.0, n // 10)
    odd = [np.nan, np.inf, -np.inf, 0.0, -0.0, 1e300, -1e300]
    s[-len(odd):] = odd
    sd[-2 * len(odd):-len(odd)] = odd
    return s, sd


@pytest.fixture(scope="module")
def ur10():
    built = corpus.build(corpus.case_by_name("ur10_uniform"))
    problem = built.problem()
    return problem, kr.reach_avoid_set(problem, built.target, EPS)


@pytest.fixture(scope="module")
def ur10_pair(ur10):
    return _pair(ur10[1].controller())


def test_auto_is_native_and_python_is_the_reference(ur10_pair, ur10):
    py, nat = ur10_pair
    assert py._native is None and nat._native is not None
    assert ur10[1].controller()._native is not None  # "auto" with the engine built
    with pytest.raises(InvalidInputError) as err:
        ActuationController(s=py.s, upper_sq=py.upper_sq, lower_sq=py.lower_sq,
                            band=py.band, engine="fast")
    assert err.value.field == "engine" and "fast" in str(err.value)


@pytest.mark.parametrize("seed", [0, 1])
def test_lambda_on_arrays_is_the_reference_bit_for_bit(ur10_pair, seed):
    py, nat = ur10_pair
    s, sd = _states(py, 20_000, seed)
    for order in (np.arange(s.size), np.argsort(s)):  # scattered and as a run asks
        a, b = py(s[order], sd[order]), nat(s[order], sd[order])
        np.testing.assert_array_equal(a, b)  # NaN where the reference has NaN
        zu, zl = py.inner_boundaries(s[order])
        zu_n, zl_n = nat.inner_boundaries(s[order])
        np.testing.assert_array_equal(zu, zu_n)
        np.testing.assert_array_equal(zl, zl_n)
    assert np.isnan(b).any() and (b == 0.0).any() and (b == 1.0).any()
    assert ((b > 0.0) & (b < 1.0)).sum() > 1000  # the blend, not only the clipped ends


def test_lambda_of_one_state_is_the_reference_bit_for_bit(ur10_pair):
    py, nat = ur10_pair
    s, sd = _states(py, 3000, 2)
    for x, v in zip(s.tolist(), sd.tolist()):
        a, b = py(x, v), nat(x, v)
        assert type(b) is float
        assert a == b or (np.isnan(a) and np.isnan(b)), (x, v, a, b)
    # ints and NumPy scalars take the one-state path too; 0-d arrays answer floats
    assert nat(0, 0) == py(0, 0) and nat(np.float64(0.5), 1) == py(np.float64(0.5), 1)
    assert type(nat(np.array(0.5), np.array(1.0))) is float


def test_shapes_and_bad_states_are_the_reference_ones(ur10_pair):
    py, nat = ur10_pair
    s = np.linspace(0.1, 0.9, 12).reshape(3, 4)
    for args in ((s, 0.5), (0.5, s), (s, s.T.reshape(3, 4)), (s[0], s), ([0.2, 0.3], [1.0, 2.0])):
        a, b = py(*args), nat(*args)
        assert np.shape(a) == np.shape(b)
        np.testing.assert_array_equal(a, b)
    for bad in ((s, np.ones(5)), ("x", 1.0), ([[0.1], [0.2, 0.3]], 1.0), (1j, 1.0)):
        with pytest.raises(InvalidInputError) as err:
            nat(*bad)
        assert err.value.field == "sd"
        with pytest.raises(InvalidInputError):
            py(*bad)


def test_a_pickled_controller_is_the_same_controller(ur10_pair):
    py, nat = ur10_pair
    back = pickle.loads(pickle.dumps(nat))
    assert back.engine == "native" and back._native is not None
    s, sd = _states(py, 2000, 3)
    np.testing.assert_array_equal(back(s, sd), py(s, sd))
    assert pickle.loads(pickle.dumps(py))._native is None


def test_the_native_table_checks_its_arguments():
    knots = np.array([0.0, 0.5, 1.0])
    coef = np.zeros((2, 10))
    inv_h = np.array([2.0, 2.0])
    for args, field in (((knots[::-1].copy(), coef, inv_h), "controller.s"),
                        ((knots[:1], coef[:0], inv_h[:0]), "controller.s"),
                        ((np.array([0.0, np.nan, 1.0]), coef, inv_h), "controller.s"),
                        ((knots, np.zeros((2, 9)), inv_h), "controller.coefficients"),
                        ((knots, np.full((2, 10), np.inf), inv_h), "controller.coefficients"),
                        ((knots, coef, np.array([2.0])), "controller.inv_h"),
                        ((knots, coef, np.array([2.0, -1.0])), "controller.inv_h")):
        with pytest.raises(InvalidInputError) as err:
            _native.controller_table(*args)
        assert err.value.field == field and str(err.value).startswith(field)
    table = _native.controller_table(knots, coef, inv_h)
    with pytest.raises(InvalidInputError) as err:
        _native._call(table.batch, np.zeros(3), np.zeros(2))
    assert err.value.field == "sd"


def test_batches_run_side_by_side_in_threads(ur10_pair):
    """The GIL is released in a batch: threads give each their own, correct, answer."""
    py, nat = ur10_pair
    inputs = [_states(py, 50_000, 10 + k) for k in range(4)]
    out: dict[int, np.ndarray] = {}

    def work(k: int) -> None:
        out[k] = nat(*inputs[k])

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for k in range(4):
        np.testing.assert_array_equal(out[k], py(*inputs[k]))


def test_ctrl_c_interrupts_a_long_batch(ur10_pair):
    """A pending SIGINT ends a long batch with KeyboardInterrupt within 0.1 s."""
    _, nat = ur10_pair
    rng = np.random.default_rng(5)
    s = rng.uniform(0.0, 1.0, 4_000_000)  # scattered: ~0.1 µs each, a few chunks per 0.1 s
    sd = rng.uniform(0.0, 1.0, s.size)
    fired: list[float] = []

    def interrupt() -> None:
        time.sleep(0.05)
        fired.append(time.perf_counter())
        _thread.interrupt_main()

    t = threading.Thread(target=interrupt)
    t.start()
    with pytest.raises(KeyboardInterrupt):
        for _ in range(100):  # seconds of work in all
            nat(s, sd)
        time.sleep(5.0)  # not reached when the batch answers
    latency = time.perf_counter() - fired[0]
    t.join()
    assert latency < 0.1, latency


def _field_pair(problem, ctrl):
    class Budget:
        evaluations, max_evaluations = 0, 10**12

    return (_Field(problem, ctrl, Budget(), native=False),
            _Field(problem, ctrl, Budget(), native=True))


def _assert_fields_equal(problem, ctrl, s_lo: float, s_hi: float, seed: int) -> None:
    py, nat = _field_pair(problem, ctrl)
    rng = np.random.default_rng(seed)
    grid = np.sort(np.concatenate([np.linspace(s_lo, s_hi, 4001),
                                   rng.uniform(s_lo, s_hi, 500)]))
    st = _stages(grid)
    r_py, r_nat = py.rows(st), nat.rows(st)
    for a, b in zip(r_py.fields(), r_nat.fields()):
        np.testing.assert_array_equal(a, b)
    scattered = rng.permutation(st)  # each point's own panel, not the last one's
    for a, b in zip(py.rows(scattered).fields(), nat.rows(scattered).fields()):
        np.testing.assert_array_equal(a, b)
    zu, zl = r_py.zu, r_py.zl
    Y = (zl + rng.uniform(-0.3, 1.3, st.size) * (zu - zl)) ** 2 if not py.constant \
        else rng.uniform(0.0, 4.0, st.size)
    Y[:7] = [0.0, -1e-3, np.nan, np.inf, 1e-300, 1e300, -0.0]
    for lo, hi in ((0, st.size), (101, 3003)):  # whole rows and slices (views) of them
        with np.errstate(all="ignore"):
            got = nat.evaluate(r_nat.slice(lo, hi), Y[lo:hi])
            want = py.evaluate(r_py.slice(lo, hi), Y[lo:hi])
        for a, b in zip(want, got):
            np.testing.assert_array_equal(a, b)


def test_the_collocation_field_is_the_reference_bit_for_bit(ur10):
    problem, ras = ur10
    _assert_fields_equal(problem, ras.controller(), ras.s_min, ras.target.s, 0)
    _assert_fields_equal(problem, ConstantController(0.25), 0.0, 1.0, 1)


def test_the_field_with_acceleration_rows_is_the_reference(xarm_accel):
    """Torque and joint acceleration rows (each group judged for zero inertia alone)."""
    _assert_fields_equal(xarm_accel, ConstantController(0.7), 0.0, 1.0, 2)
    _assert_fields_equal(xarm_accel, ConstantController(0.0), 0.0, 1.0, 3)


def _same_run(problem, ctrl, x0, target) -> kr.ClosedLoopTrajectory:
    ref = kr.simulate(problem, ctrl, x0, target, engine="python")
    got = kr.simulate(problem, ctrl, x0, target, engine="native")
    assert got.status == ref.status
    assert got.t_final == ref.t_final  # the same run, not one within a tolerance
    for name in ("t", "s", "sd", "sdd", "lam", "tau"):
        np.testing.assert_array_equal(getattr(got, name), getattr(ref, name))
    return got


def test_the_corpus_ur10_closed_loop_is_the_same_run(ur10):
    problem, ras = ur10
    run = _same_run(problem, ras.controller(), [0.0, 0.0], ras.target)
    assert run.status == "reached"


@pytest.mark.parametrize("name", ["ur5_line", "xarm7_8"])
def test_corpus_closed_loops_are_the_same_run(name):
    built = corpus.build(corpus.case_by_name(name))
    problem = built.problem()
    ras = kr.reach_avoid_set(problem, built.target, EPS)
    s0 = ras.s_min
    x0 = [s0, 0.5 * float(ras.upper([s0])[0] + ras.lower([s0])[0])]
    assert _same_run(problem, ras.controller(), x0, built.target).status == "reached"


def test_planner_path_closed_loops_are_the_same_run():
    import stress_planner_paths as spp

    seed, n = PLANNER
    seen: set[str] = set()
    runs = 0
    for case in spp.build_cases(seed, n, ("ur5", "ur10", "panda", "xarm7")):
        path = case.name.split("/target")[0]
        if case.problem is None or case.eps != EPS or path in seen:
            continue
        seen.add(path)
        ras = kr.reach_avoid_set(case.problem, case.target, case.eps)
        s0 = ras.s_min
        x0 = [s0, 0.5 * float(ras.upper([s0])[0] + ras.lower([s0])[0])]
        _same_run(case.problem, ras.controller(), x0, case.target)
        runs += 1
    assert runs >= 2


def test_the_engine_of_simulate_is_validated(ur10):
    problem, ras = ur10
    with pytest.raises(InvalidInputError) as err:
        kr.simulate(problem, ras.controller(), [0.0, 0.0], ras.target, engine="numba")
    assert err.value.field == "engine"


@pytest.mark.parametrize("guess_kind", ["band", "flat", "nan"])
def test_the_newton_solve_is_the_reference_bit_for_bit(ur10, guess_kind):
    """One window of the UR10 run from several first guesses: the same converged
    prefix (all of it, part of it or none) with the same stages, nodes and field."""
    from kinoreach.motion import _collocation as col
    from kinoreach.motion._collocation_grid import _grid

    problem, ras = ur10
    ctrl = ras.controller()
    py, nat = _field_pair(problem, ctrl)
    s = _grid(py, 0.3, 0.4)[:3001]
    st = _stages(s)
    rows = py.rows(st)
    y0 = float(ras.lower([0.3])[0] + 0.5 * (ras.upper([0.3])[0] - ras.lower([0.3])[0])) ** 2
    guess = {"band": col._band_guess(py, st.reshape(-1, 2), 0.3, y0, 0.0),
             "flat": np.full((s.size - 1, 2), 4.0 * y0),
             "nan": np.full((s.size - 1, 2), np.nan)}[guess_kind]
    with np.errstate(all="ignore"):
        want = col._newton(py, s, rows, y0, guess)
    got = col._newton(nat, s, rows, y0, guess)
    if guess_kind == "nan":
        assert want is None and got is None
        return
    assert want is not None and got is not None
    for name in ("s", "y", "Y", "F", "mode", "D", "A"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name))
    assert want.s.size > 100


def test_without_the_engine_auto_is_the_reference_and_native_is_refused(ur10, monkeypatch):
    from kinoreach import engine

    problem, ras = ur10
    table = ras.controller()
    monkeypatch.setattr(engine, "_CORE", None)  # as in a source checkout without a build
    kw = dict(s=table.s, upper_sq=table.upper_sq, lower_sq=table.lower_sq, band=table.band,
              upper_slope=table.upper_slope, lower_slope=table.lower_slope)
    assert ActuationController(**kw)._native is None
    with pytest.raises(InvalidInputError) as err:
        ActuationController(**kw, engine="native")
    assert err.value.field == "engine"
    ctrl = ActuationController(**kw, engine="python")
    with pytest.raises(InvalidInputError) as err:
        kr.simulate(problem, ctrl, [0.0, 0.0], ras.target, engine="native")
    assert err.value.field == "engine"
