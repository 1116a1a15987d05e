"""Closed-loop simulation of the path dynamics under an actuation-level controller.

The forward system (11), ẋ1 = x2, ẋ2 = D + λ(x)(A − D), is integrated in time with
an adaptive Runge–Kutta method (DOP853, :func:`kinoreach.flow.forward.integrate_forward`)
until the state is ``APPROACH_WIDTH`` short of the target slice s = c; the last
stretch is integrated in s with y = ṡ² as state, dy/ds = 2 (D + λ (A − D)), up to
s = c exactly, and the time is recovered as ∫ ds / ṡ. Coming to rest at s = c (a
target with sd_min = 0) takes finite time (along the deceleration boundary
ṡ ≈ √(2|D|(c − s)), s(t) is a parabola), but in time the float values of s next to c
cannot resolve it: a step that moves s by less than half an ulp leaves s unchanged,
so a run in time would stall a few ulps short of c with ṡ ≈ 1e-7. In s the
independent variable runs to c by construction and the state y → 0 is well resolved.

With ``method="collocation"`` the stretches before the last one where ṡ ≥ 0.02 are
integrated in s instead, by Gauss collocation on the Theorem 1 controller's own knots,
vectorised (:mod:`kinoreach.motion._collocation`); the run switches between that and the
time integration as ṡ crosses 0.01 / 0.02, and keeps the last stretch above.

A run ends at the target slice, when the state leaves X, at ``t_max``, or raises:
every run is bounded by ``max_evaluations`` right-hand-side evaluations (the
tolerances of "leaves" and "reached": docs/paper_map.md, departure 14).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._util.rows import row_all, row_max, row_min
from .._util.validation import as_scalar, as_vector
from ..errors import InfeasibleError, IntegrationError, InvalidInputError
from ..flow.forward import integrate_forward, terminal_event
from ..tolerances import (
    APPROACH_WIDTH,
    ARC_ATOL_SCALE,
    LAMBDA_ROUNDING,
    MAX_EVALUATIONS,
    TORQUE_CHECK_RTOL,
    TRAJECTORY_CHECK_RTOL,
)
from ..xset.blend import blend_field
from ..xset.problem import Problem
from ..xset.rows import row_values
from ..xset.target import Target
from . import _collocation, _dop853
from ._native import use_native
from .control import Controller
from .path_trajectory import PathTrajectory

Array = NDArray[np.float64]

#: every status a run can end with
STATUSES = ("reached", "missed", "left_upper", "left_lower", "torque_limit", "timeout")

#: the integration methods of :func:`simulate`
METHODS = ("time", "collocation")

#: output samples one run may produce (t_max / dt), so the sampling is bounded too
MAX_SAMPLES = 10_000_000

#: the last stretch's steps are split this often for t = ∫ ds / ṡ (the UR5 rest
#: approach: t_final within ~4e-11 s, against 6e-10 s with 8)
_ARC_SPLIT = 32

#: relative and absolute slack of the target check on ṡ at s = c
_TARGET_RTOL, _TARGET_ATOL = 1e-6, 1e-9

#: switches between the time integration and the s-integration of one run
_MAX_SWITCHES = 64


@dataclass(frozen=True)
class ClosedLoopTrajectory:
    """A closed-loop run sampled in time.

    Arrays: ``t`` (n,), ``s``, ``sd``, ``sdd``, ``lam`` (n,), ``q``, ``dq``, ``ddq``,
    ``tau`` (n, nv). ``reached`` is True exactly when ``status == "reached"``: s = c was
    reached with ṡ in [sd_min, sd_max] of the target and the run never left X (checked
    by the integrator's events and again on every sample: C_l ≤ ṡ ≤ C_u and
    τ_min ≤ τ ≤ τ_max, with the tolerances of :func:`simulate`). ``status`` says why
    the run ended: ``"reached"``, ``"missed"`` (s = c with ṡ outside the target),
    ``"left_upper"``, ``"left_lower"`` (the state left X), ``"torque_limit"`` (a sample
    inside X needs torque outside the limits) or ``"timeout"`` (``t_max`` passed);
    after a ``"left_*"`` or ``"torque_limit"`` the arrays end at the first offending
    sample.

    :meth:`path_trajectory` gives the run as a :class:`~kinoreach.PathTrajectory`
    (the one trajectory type of the fastest and fixed-duration trajectories): the same
    states at the same times, q(t) at any time and the ROS export. The two types stay
    apart because ``s``, ``sd``, ``sdd`` are the sampled arrays here and functions of
    time there.
    """

    t: Array
    s: Array
    sd: Array
    sdd: Array
    lam: Array
    q: Array
    dq: Array
    ddq: Array
    tau: Array
    tau_min: Array
    tau_max: Array
    reached: bool
    status: str
    t_final: float
    joint_names: tuple[str, ...] = field(default=())
    problem: Problem | None = field(default=None, repr=False, compare=False)

    def path_trajectory(self) -> PathTrajectory:
        """The run as a :class:`~kinoreach.PathTrajectory` through its samples (t, s,
        ṡ, s̈): the quintic Hermite s(t) of :meth:`PathTrajectory.from_samples` is C²
        and passes through every sample with its ṡ and s̈, so q, q̇, q̈ and τ at the
        run's own times are the sampled ones (to rounding).

        Raises
        ------
        InvalidInputError
            ``problem`` is not known (a run not made by :func:`simulate`), or the run
            is no motion along the path: fewer than two samples, or s decreasing
            (a run that left X below C_l = 0).
        """
        if self.problem is None:
            raise InvalidInputError("problem: this run does not know its Problem; build it "
                                    "with kinoreach.motion.closed_loop", field="problem")
        if self.t.size < 2:
            raise InvalidInputError(f"t: the run has {self.t.size} sample(s) (status "
                                    f"{self.status!r}); a trajectory needs two", field="t")
        return PathTrajectory.from_samples(self.problem, self.t, self.s, self.sd, self.sdd)

    def max_torque_violation(self) -> float:
        """Largest τ outside [τ_min, τ_max] along the run (N·m; 0 if none)."""
        over = np.maximum(self.tau - self.tau_max, 0.0)
        under = np.maximum(self.tau_min - self.tau, 0.0)
        return float(max(over.max(initial=0.0), under.max(initial=0.0)))


def _checked_lambda(value: object, s: float, sd: float) -> float:
    """λ from a controller as a float in [0, 1]; rounding outside is clipped, the rest
    (NaN, ±inf, a clear excursion, not a number) raises naming ``controller``."""
    try:
        lam = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"controller: returned {value!r} at (s, sd) = ({s!r}, {sd!r}); "
                                "expected a number lambda in [0, 1]", field="controller") from exc
    if not -LAMBDA_ROUNDING <= lam <= 1.0 + LAMBDA_ROUNDING:  # also False for NaN
        raise InvalidInputError(f"controller: returned lambda = {lam!r} at (s, sd) = ({s!r}, "
                                f"{sd!r}); lambda must be in [0, 1]", field="controller")
    return min(max(lam, 0.0), 1.0)


def _checked_lambdas(value: object, s: Array, sd: Array) -> Array:
    """:func:`_checked_lambda` for the controller's answer on arrays of states."""
    try:
        lam = np.asarray(value, dtype=float) * np.ones_like(s)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"controller: returned {value!r} on arrays of states; expected "
                                "numbers lambda in [0, 1]", field="controller") from exc
    bad = ~((lam >= -LAMBDA_ROUNDING) & (lam <= 1.0 + LAMBDA_ROUNDING))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise InvalidInputError(f"controller: returned lambda = {float(lam[k])!r} at (s, sd) = "
                                f"({float(s[k])!r}, {float(sd[k])!r}); lambda must be in [0, 1]",
                                field="controller")
    return np.clip(lam, 0.0, 1.0)


class _ClosedLoop:
    """u(s, ṡ) = D + λ (A − D) with its checks and the evaluation budget."""

    def __init__(self, problem: Problem, controller: Controller, max_evaluations: int) -> None:
        self.problem = problem
        self.controller = controller
        self.max_evaluations = max_evaluations
        self.evaluations = 0
        #: the last trial state of an integrator step where u was not finite
        self.rejected: tuple[float, float] | None = None

    def trial_accel(self, s: float, sd: float) -> float:
        """:meth:`accel` at a stage of an integrator step: ``nan`` where u is not finite
        (the step is rejected and shortened), so a trial step that overshoots far out
        of the path's domain does not end the run; the state is kept in ``rejected``."""
        try:
            with np.errstate(over="ignore", invalid="ignore"):
                return self.accel(s, sd)
        except IntegrationError as exc:
            if not str(exc).startswith("state:"):
                raise
            self.rejected = (float(s), float(sd))
            return math.nan

    def accel(self, s: float, sd: float) -> float:
        s, sd = float(s), float(sd)
        self.evaluations += 1
        if self.evaluations > self.max_evaluations:
            raise IntegrationError(
                f"max_evaluations: the closed loop needed more than {self.max_evaluations} "
                f"right-hand-side evaluations (last state s = {s!r}, sd = {sd!r}); the run "
                "stalls or the controller chatters")
        if not (math.isfinite(s) and math.isfinite(sd)):
            raise IntegrationError(f"state: the closed loop reached a non-finite state "
                                   f"(s, sd) = ({s!r}, {sd!r})")
        D, A = self.problem.xset.accel_point(s, sd)
        lam = _checked_lambda(self.controller(s, sd), s, sd)
        u = blend_field(lam, D, A)
        if not math.isfinite(u):
            raise IntegrationError(f"state: the acceleration at (s, sd) = ({s!r}, {sd!r}) is "
                                   f"{u!r} (D = {D!r}, A = {A!r}, lambda = {lam!r})")
        return u

    def upper(self, s: float) -> float:
        """C_u(s)."""
        return math.sqrt(max(self.problem.xset.boundary_sq_point("upper", s), 0.0))

    def lower(self, s: float) -> float:
        """C_l(s)."""
        return math.sqrt(max(self.problem.xset.boundary_sq_point("lower", s), 0.0))


def _crossing_in_last_step(sol, level: float) -> float | None:
    """First time s = level inside the last step if s overshot it and turned back there
    (both ends below, so the terminal event did not see it)."""
    if sol.t.size < 2 or sol.t_events[0].size:
        return None
    ts = np.linspace(sol.t[-2], sol.t[-1], 257)
    s = sol.sol(ts)[0]
    over = np.flatnonzero(s >= level)
    if over.size == 0:
        return None
    k = int(over[0])
    if k == 0:
        return float(ts[0])
    from scipy.optimize import brentq

    return float(brentq(lambda t: sol.sol(t)[0] - level, ts[k - 1], ts[k], xtol=1e-14))


def _check_solution(sol, phase: str, rejected: tuple[float, float] | None = None) -> None:
    if sol.status < 0:
        why = "" if rejected is None else (f"; the acceleration was not finite at the trial "
                                           f"state (s, sd) = {rejected!r}")
        raise IntegrationError(f"closed-loop integration failed ({phase}): {sol.message}{why}")
    if not np.all(np.isfinite(sol.y)):  # accepted steps only: never from a rejected trial
        raise IntegrationError(f"state: the closed loop ({phase}) reached a non-finite state")


@dataclass(frozen=True)
class _TimePhase:
    """The run in time up to t_end; ``state(t)`` gives (s, ṡ) for t in [0, t_end]."""

    sol: object
    t_end: float

    def state(self, t: Array) -> tuple[Array, Array]:
        xs = self.sol.sol(t)  # type: ignore[attr-defined]
        return xs[0], np.maximum(xs[1], 0.0)


@dataclass(frozen=True)
class _ArcPhase:
    """The last stretch, integrated in s: y = ṡ²(s) (``dense``, vectorised) on a grid of
    s with the times ``t`` = t_a + ∫ ds / ṡ (exact for piecewise-constant acceleration)."""

    dense: Callable[[Array], Array]
    s: Array
    sd: Array
    t: Array

    @property
    def t_end(self) -> float:
        return float(self.t[-1])

    def state(self, t: Array) -> tuple[Array, Array]:
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.t.size - 2)
        h = self.t[k + 1] - self.t[k]
        tau = np.clip(t - self.t[k], 0.0, h)
        with np.errstate(invalid="ignore", divide="ignore"):
            a = np.where(h > 0, (self.sd[k + 1] - self.sd[k]) / h, 0.0)
        s = np.clip(self.s[k] + self.sd[k] * tau + 0.5 * a * tau * tau, self.s[k], self.s[k + 1])
        sd = np.sqrt(np.maximum(self.dense(s), 0.0))
        end = t >= self.t[-1]  # the end state exactly (s = c when the target is reached)
        s[end], sd[end] = self.s[-1], self.sd[-1]
        return s, sd


def _arc_times(s: Array, sd: Array, t0: float) -> Array:
    """t along a grid of s from t0: Δt = 2 Δs / (ṡ_a + ṡ_b), exact when the
    acceleration is constant over the interval (also from or to rest)."""
    with np.errstate(divide="ignore"):
        dt = np.where(sd[1:] + sd[:-1] > 0, 2.0 * np.diff(s) / (sd[1:] + sd[:-1]), np.inf)
    return t0 + np.concatenate([[0.0], np.cumsum(dt)])


def _validate(problem: object, controller: object, target: object, dt: float, t_max: float,
              rtol: float, atol: float, leave_tol: float, max_step: float,
              max_evaluations: object) -> tuple[float, float, float, float, float, float, int]:
    if not isinstance(problem, Problem):
        raise InvalidInputError(f"problem: expected a kinoreach.Problem, got {problem!r}",
                                field="problem")
    if not callable(controller):
        raise InvalidInputError(f"controller: expected a callable lambda(s, sd), got "
                                f"{controller!r}", field="controller")
    if not isinstance(target, Target):
        raise InvalidInputError(f"target: expected a kinoreach.Target, got {target!r}",
                                field="target")
    dt = as_scalar(dt, "dt", positive=True)
    t_max = as_scalar(t_max, "t_max", positive=True)
    rtol = as_scalar(rtol, "rtol", positive=True)
    atol = as_scalar(atol, "atol", positive=True)
    leave_tol = as_scalar(leave_tol, "leave_tol", nonnegative=True)
    max_step = as_scalar(max_step, "max_step", positive=True)
    if isinstance(max_evaluations, bool) or not isinstance(max_evaluations, (int, np.integer)) \
            or max_evaluations < 1:
        raise InvalidInputError(f"max_evaluations: must be a positive integer, got "
                                f"{max_evaluations!r}", field="max_evaluations")
    if t_max / dt > MAX_SAMPLES:
        raise InvalidInputError(f"dt: t_max / dt = {t_max / dt:.3g} output samples is more than "
                                f"{MAX_SAMPLES}; raise dt = {dt!r} or lower t_max", field="dt")
    return dt, t_max, rtol, atol, leave_tol, max_step, int(max_evaluations)


def _check_start(loop: _ClosedLoop, x0: Array, c: float, leave_tol: float) -> None:
    s0, sd0 = float(x0[0]), float(x0[1])
    if not 0.0 <= s0 < c:
        raise InvalidInputError(f"x0: s0 = {s0} must be in [0, target.s = {c})", field="x0")
    if sd0 < 0:
        raise InvalidInputError(f"x0: sd0 = {sd0} must be >= 0", field="x0")
    cu, cl = loop.upper(s0), loop.lower(s0)
    if sd0 > cu * (1.0 + leave_tol):
        raise InfeasibleError(f"x0: sd0 = {sd0!r} is above the velocity limit C_u({s0!r}) = "
                              f"{cu:.9g}; the start is outside X")
    if sd0 < cl - leave_tol * max(cu, 1.0):
        raise InfeasibleError(f"x0: sd0 = {sd0!r} is below the lower limit C_l({s0!r}) = "
                              f"{cl:.9g}; the start is outside X")


def simulate(problem: Problem, controller: Controller, x0: ArrayLike, target: Target, *,
             dt: float = 1e-3, t_max: float = 60.0, rtol: float = 1e-10, atol: float = 1e-12,
             leave_tol: float = 1e-6, max_step: float = 0.02,
             max_evaluations: int = MAX_EVALUATIONS, method: str = "collocation",
             engine: str = "auto") -> ClosedLoopTrajectory:
    """Run the closed loop from ``x0 = (s0, sd0)`` towards the target.

    Parameters
    ----------
    problem, target
        The path problem and the target slice s = c, [sd_min, sd_max]; sd_min = sd_max = 0
        asks to come to rest at c, which the last stretch in s (module docstring)
        resolves. ṡ at c counts as in [sd_min, sd_max] within 1e-6 relative + 1e-9, or
        with ṡ² within ``atol`` of [sd_min², sd_max²] when the last stretch was
        integrated in s (ṡ² is its state): at rest, ṡ(c) ≤ √atol = 1e-6 by default.
    controller
        λ(s, sd) ∈ [0, 1], e.g. ``ras.controller()``. Values within 1e-12 of [0, 1]
        are clipped; anything else (NaN, inf, 1.5, not a number) raises
        :class:`InvalidInputError` naming ``controller`` and the state.
    x0
        Start state, 0 ≤ s0 < c, ṡ0 ≥ 0, inside X: a start above C_u(s0)(1 + leave_tol)
        or below C_l(s0) − leave_tol·max(C_u, 1) raises :class:`InfeasibleError`
        naming ``x0`` and the limit.
    dt
        Output sampling period in seconds (> 0, at most 1e7 samples up to t_max).
    t_max
        Largest simulated time in seconds (> 0); status ``"timeout"`` after it.
    max_step
        Largest integrator step in seconds (> 0).
    rtol, atol
        Tolerances of the adaptive integrator (DOP853), > 0. Near zero-inertia points
        D(x) changes over a few 1e-5 of s; a looser RK45 steps over such features and
        lets the closed loop drift off the boundary it should follow. On the last
        stretch (in s, state ṡ²) the absolute tolerance is ``ARC_ATOL_SCALE · atol``.
        With ``method="collocation"`` they apply to the stretches integrated by DOP853
        (slow ones and the last); the s-integration's accuracy is its own (below).
    leave_tol
        The state counts as having left X when ṡ > C_u(s)(1 + leave_tol) or
        ṡ < C_l(s) − leave_tol·max(C_u, 1) (≥ 0).
    max_evaluations
        Bound on right-hand-side evaluations (controller calls) of the whole run, so a
        run ends in bounded wall time; exceeding it raises :class:`IntegrationError`
        naming ``max_evaluations``. The README's UR5 run takes about 8 400. With
        ``method="collocation"`` an evaluation is one state at which the rows'
        coefficients and λ's table were evaluated (each Newton sweep reuses them).
    method
        ``"time"``: adaptive DOP853 in time, as described above.
        ``"collocation"`` (default): for the Theorem 1 controller
        (:class:`~kinoreach.ActuationController`) on constant torque limits with a
        dynamics cache, the stretches with ṡ ≥ 0.02 are integrated in s by Gauss
        collocation on the controller's own knots, vectorised
        (:mod:`kinoreach.motion._collocation`): its cost does not depend on the controller's
        kinks meeting a step-size control (on a planner spline about ten times
        faster than ``"time"``).
        The rest of the run (slow stretches, the last ``APPROACH_WIDTH``, other
        controllers and problems) is integrated as with ``"time"``; the statuses, the
        events (checked at every stage) and the checks of every sample are the same.
        It agrees with DOP853 at rtol 1e-13 to ~6e-13 in t_final on the README's UR5
        run (and to ~1e-10 relative on the corpus's planner splines), where ``"time"``
        at its default rtol is ~5e-9 off.
    engine
        Who evaluates the collocation's right-hand side (the rows' coefficients from
        the dynamics cache, F, dF/dy and the mode) and runs its Newton solve: ``"auto"`` (the compiled engine,
        cpp/include/kinoreach/closed_loop.hpp, where ``kinoreach._core`` imports),
        ``"native"`` or ``"python"`` (the NumPy reference). Both give the same values
        bit for bit, so the run is the same.

    Returns
    -------
    ClosedLoopTrajectory
        ``status`` one of :data:`STATUSES`; ``reached`` only when s = c was reached in
        X_T and every sample is in X within the torque limits.

    Raises
    ------
    InvalidInputError
        A bad argument (named) or a controller output outside [0, 1].
    InfeasibleError
        ``x0`` outside X.
    IntegrationError
        The integrator failed, the dynamics became non-finite, or ``max_evaluations``
        was exceeded.
    """
    dt, t_max, rtol, atol, leave_tol, max_step, max_evaluations = _validate(
        problem, controller, target, dt, t_max, rtol, atol, leave_tol, max_step, max_evaluations)
    native = use_native(engine)
    x0 = as_vector(x0, "x0", 2)
    c = target.s
    loop = _ClosedLoop(problem, controller, max_evaluations)
    _check_start(loop, x0, c, leave_tol)
    s_arc = c - APPROACH_WIDTH

    def above_sd(s: float, sd: float) -> float:
        return sd - loop.upper(s) * (1.0 + leave_tol)

    def below_sd(s: float, sd: float) -> float:
        return sd - (loop.lower(s) - leave_tol * max(loop.upper(s), 1.0))

    phases: list = []
    phase: _collocation.SPhase | _TimePhase | _ArcPhase | None
    end_state: tuple[float, float, float] | None
    status = ""
    arc_start: tuple[float, float, float] | None = None
    if method not in METHODS:
        raise InvalidInputError(f"method: expected one of {', '.join(METHODS)}, got "
                                f"{method!r}", field="method")
    fast = method == "collocation" and _collocation.applies(problem, controller)
    t0, s0, sd0 = 0.0, float(x0[0]), float(x0[1])
    # a time phase that ended at ṡ = 2 SD_FLOOR hands over to s even where its event
    # located the crossing a rounding below that (else the next time phase stops at once)
    handed_over = False
    for _ in range(_MAX_SWITCHES):
        if s0 >= s_arc:
            arc_start = (t0, s0, sd0)
            break
        if fast and (handed_over or sd0 >= 2.0 * _collocation.SD_FLOOR):
            handed_over = False
            phase, end = _collocation.run(problem, controller, loop, t0, s0, sd0, s_arc,
                                          t_max, leave_tol, native)
            if phase is not None:
                phases.append(phase)
            t0, s0, sd0 = end.t, end.s, end.sd
            if end.reason == "arc":
                arc_start = (t0, s_arc, sd0)
                break
            if end.reason in ("left_upper", "left_lower", "timeout"):
                status = end.reason
                break
            fast = end.reason == "slow"  # "failed": in time from here on
            continue
        phase, end_state, status = _time_phase(loop, t0, (s0, sd0), s_arc, t_max, rtol, atol,
                                               max_step, above_sd, below_sd,
                                               _collocation.SD_FLOOR * 2.0 if fast else None)
        phases.append(phase)
        if status == "arc":
            arc_start, status = end_state, ""
            break
        if status != "fast" or end_state is None:
            break
        t0, s0, sd0 = end_state
        handed_over = True
    else:  # switched back and forth too often: the rest in time
        phase, end_state, status = _time_phase(loop, t0, (s0, sd0), s_arc, t_max, rtol, atol,
                                               max_step, above_sd, below_sd, None)
        phases.append(phase)
        if status == "arc":
            arc_start, status = end_state, ""
    if arc_start is not None:
        phase, status = _arc(loop, arc_start, c, target, t_max, rtol, atol, above_sd, below_sd)
        phases.append(phase)
    return _sampled(problem, controller, phases, status, dt, leave_tol)


def _time_phase(loop: _ClosedLoop, t0: float, x0: tuple[float, float], s_arc: float,
                t_max: float, rtol: float, atol: float, max_step: float, above_sd: Callable,
                below_sd: Callable, sd_fast: float | None
                ) -> tuple[_TimePhase, tuple[float, float, float] | None, str]:
    """The run in time from (t0, x0) with DOP853 until s = s_arc (status ``"arc"`` and
    the state there), X is left, t_max passes or, with ``sd_fast``, ṡ rises to it
    (status ``"fast"``: the caller continues in s)."""
    def accel(s: float, sd: float) -> float:
        # a trial stage where u is not finite gets nan: DOP853 rejects the step
        # (a first step of max_step at |D| ~ 1e5 overshoots to s ~ 1e49 otherwise)
        return loop.trial_accel(s, max(sd, 0.0))

    events = [terminal_event(lambda t, x: x[0] - s_arc, 1.0),
              terminal_event(lambda t, x: above_sd(x[0], x[1]), 1.0),
              terminal_event(lambda t, x: below_sd(x[0], x[1]), -1.0)]
    if sd_fast is not None:
        events.append(terminal_event(lambda t, x: x[1] - sd_fast, 1.0))
    sol = integrate_forward(accel, np.array(x0, dtype=float), (t0, t_max), independent="time",
                            events=events, rtol=rtol, atol=atol, max_step=max_step).sol
    _check_solution(sol, "in time", loop.rejected)
    t_end = float(sol.t[-1])
    t_cross = _crossing_in_last_step(sol, s_arc)
    if t_cross is not None:  # s passed s_arc and came back within one step
        sol.t_events[0] = np.array([t_cross])
        t_end = t_cross
    phase = _TimePhase(sol, t_end)
    x_end = sol.sol(t_end)
    if sol.t_events[0].size:
        return phase, (t_end, s_arc, float(max(x_end[1], 0.0))), "arc"
    if sol.t_events[1].size:
        return phase, None, "left_upper"
    if sol.t_events[2].size:
        return phase, None, "left_lower"
    if sd_fast is not None and sol.t_events[3].size:
        return phase, (t_end, float(x_end[0]), float(x_end[1])), "fast"
    return phase, None, "timeout"


def _arc(loop: _ClosedLoop, start: tuple[float, float, float], c: float, target: Target,
         t_max: float, rtol: float, atol: float, above_sd: Callable, below_sd: Callable
         ) -> tuple[_ArcPhase, str]:
    """The last stretch [s_a, c] in s with y = ṡ²: dy/ds = 2 (D + λ (A − D)) (from (11))."""
    t_a, s_a, sd_a = start

    def sd_of(y: float) -> float:  # signed: y < 0 means the run stopped and turns back
        return math.copysign(math.sqrt(abs(y)), y)

    def accel(s: float, y: float) -> float:
        return loop.accel(s, math.sqrt(max(y, 0.0)))

    def rhs(s: float, y: float) -> float:
        return 2.0 * accel(s, y)

    # leaving above Z_u, or below Z_l (a rising root of its negative): scipy's DOP853 on
    # floats (kinoreach.motion._dop853), which does not load scipy.integrate
    events = (lambda s, y: above_sd(s, sd_of(y[0])), lambda s, y: -below_sd(s, sd_of(y[0])))
    for scale in (ARC_ATOL_SCALE, 1.0):  # if the tight atol_y cannot be met, once with atol
        atol_y = scale * atol
        run = _dop853.integrate(rhs, sd_a * sd_a, (s_a, c), events=events, rtol=rtol,
                                atol=atol_y)
        if run.reason != "failed":
            break
    if run.reason == "failed":
        raise IntegrationError(f"closed-loop integration failed (in s): {run.message}")
    knots = run.dense.ts
    if not np.all(np.isfinite(run.dense(knots))):
        raise IntegrationError("state: the closed loop (in s) reached a non-finite state")
    s_end = run.s_end
    # a grid of s: every step split in _ARC_SPLIT, for t = ∫ ds / ṡ
    frac = np.linspace(0.0, 1.0, _ARC_SPLIT + 1)[:-1]
    s = np.append((knots[:-1, None] + np.diff(knots)[:, None] * frac).ravel(), s_end)
    y = run.dense(s)
    y[-1] = float(run.dense(np.array([s_end]))[0])
    sd = np.sqrt(np.maximum(y, 0.0))
    # |y|: where y dips below 0 by the integrator's error the run is at rest to that
    # accuracy, not stopped for good
    t = _arc_times(s, np.sqrt(np.abs(y)), t_a)
    if run.event == 0:
        status = "left_upper"
    elif run.event == 1:
        status = "left_lower"
    else:
        sd_c, y_c = float(sd[-1]), float(y[-1])
        # ṡ² at c is known to about atol_y: that slack too (ṡ ≲ 1e-6 when coming to rest)
        y_off = y_c - min(max(y_c, target.sd_min ** 2), target.sd_max ** 2)
        ok = (target.sd_min * (1 - _TARGET_RTOL) - _TARGET_ATOL <= sd_c
              <= target.sd_max * (1 + _TARGET_RTOL) + _TARGET_ATOL) or abs(y_off) <= atol
        status = "reached" if ok else "missed"
    if t[-1] > t_max:  # at rest too long (or slowly) on the last stretch
        k = int(np.searchsorted(t, t_max, side="right"))
        s, sd, t = s[:k + 1], sd[:k + 1], t[:k + 1]
        phase = _ArcPhase(run.dense, s, sd, t)
        s_t, sd_t = phase.state(np.array([t_max]))
        s[-1], sd[-1], t[-1] = s_t[0], sd_t[0], t_max
        status = "timeout"
    return _ArcPhase(run.dense, s, sd, t), status


def _inside_by_rows(problem: Problem, smp, sd: Array, D_i: Array, A_i: Array
                    ) -> NDArray[np.bool_]:
    """Samples that the rows alone show inside X (``D_i``, ``A_i``: the candidates of
    eqs. (2)–(3), −inf / inf on rows without inertia). For constant torque limits X(s)
    is an interval of ṡ² (every row and pair is affine in ṡ², eqs. (2)–(7)), so a state
    lies in it where ṡ ≥ 0, D, A are finite and D is below A by more than 1e-6 of their
    size, each row without inertia holds its own bound with that margin (its M_i s̈ for
    s̈ ∈ [D, A] included) and no state limit is within 1e-6 of its bound."""
    if not problem.xset.closed_form:
        return np.zeros(sd.size, dtype=bool)
    D, A = row_max(D_i), row_min(A_i)  # eqs. (3), (2)
    with np.errstate(invalid="ignore"):
        inside = (D < A - 1e-6 * (np.abs(D) + np.abs(A) + 1.0)) & (sd >= 0.0)
        zero = np.isneginf(D_i)
        if zero.any():  # lo ≤ M_i s̈ + C_i ṡ² + g_i ≤ hi with M_i s̈ negligible
            rows = problem.rows
            rs = rows.sample(smp)
            lo, hi = rows.tau_min, rows.tau_max
            rest = rs.C * (sd * sd)[:, None] + rs.g
            reach = np.abs(rs.M) * np.maximum(np.abs(D), np.abs(A))[:, None]
            margin = 1e-6 * (np.abs(lo) + np.abs(hi) + np.abs(rest)) + reach
            holds = (rest >= lo + margin) & (rest <= hi - margin)
            inside &= row_all(holds | ~zero)
    if problem.limits:
        inside &= ~_collocation.near_state_limits(problem, smp, sd * sd)
    return inside


def _first_violation(problem: Problem, smp, s: Array, sd: Array, tau: Array, tau_min: Array,
                     tau_max: Array, leave_tol: float,
                     candidates: tuple[Array, Array] | None = None) -> tuple[int, str] | None:
    """The first sample outside X (as the integrator's events define it; C_l, C_u are
    evaluated where the rows do not already show the state inside, see
    :func:`_inside_by_rows`) or with a torque outside the limits, and the status it
    means; None if there is none. ``candidates``: the rows' (D_i, A_i) at the samples,
    if the caller has them."""
    D_i, A_i = problem.accel_candidates_at(smp, sd) if candidates is None else candidates
    inside = _inside_by_rows(problem, smp, sd, D_i, A_i)
    c_l, c_u = np.zeros(s.size), np.full(s.size, np.inf)
    check = np.flatnonzero(~inside)
    if check.size:
        c_l[check], c_u[check] = problem.constraint_bounds(s[check])
    slack = TRAJECTORY_CHECK_RTOL * np.maximum(c_u, 1.0)
    up = sd > c_u * (1.0 + leave_tol) + slack
    low = sd < c_l - leave_tol * np.maximum(c_u, 1.0) - slack
    scale = max(float(np.abs(tau_min).max(initial=0.0)), float(np.abs(tau_max).max(initial=0.0)))
    tol = TORQUE_CHECK_RTOL * max(scale, 1.0)
    torque = ((tau > tau_max + tol) | (tau < tau_min - tol)).any(axis=1)
    bad = up | low | torque
    if not bad.any():
        return None
    k = int(np.flatnonzero(bad)[0])
    return k, "left_upper" if up[k] else "left_lower" if low[k] else "torque_limit"


def _sampled(problem: Problem, controller: Controller, phases: list, status: str, dt: float,
             leave_tol: float) -> ClosedLoopTrajectory:
    """Sample the phases every dt (and at the end), then check every sample."""
    t_end = phases[-1].t_end
    t = np.arange(0.0, t_end, dt)
    t = np.append(t, t_end) if t.size == 0 or t[-1] < t_end else t
    s, sd = np.empty_like(t), np.empty_like(t)
    lo = 0.0
    for i, ph in enumerate(phases):
        last = i == len(phases) - 1
        m = (t >= lo) & ((t <= ph.t_end) if last else (t < ph.t_end))
        if m.any():
            s[m], sd[m] = ph.state(t[m])
        lo = ph.t_end
    smp = problem.sample(s)
    D_i, A_i = problem.accel_candidates_at(smp, sd)
    D, A = row_max(D_i), row_min(A_i)  # accel_bounds_at's, from the candidates the check uses
    lam = _checked_lambdas(controller(s, sd), s, sd)
    sdd = blend_field(lam, D, A)
    tau = problem.torques(smp, sd, sdd)
    tau_min, tau_max = problem.torque.bounds(smp.q, smp.dq * sd[:, None])
    tau_min, tau_max = np.array(tau_min, dtype=float), np.array(tau_max, dtype=float)
    tau_min, tau_max = np.broadcast_to(tau_min, tau.shape), np.broadcast_to(tau_max, tau.shape)
    checked = (tau, tau_min, tau_max)
    n_torque = problem.rows.n_torque
    if n_torque > tau.shape[1]:  # a payload mass range: the torques of both ends
        value, lo_all, hi_all = row_values(problem.rows, smp, sd, sdd)
        checked = (value[:, :n_torque], lo_all[:, :n_torque], hi_all[:, :n_torque])
    bad = _first_violation(problem, smp, s, sd, *checked, leave_tol, (D_i, A_i))
    n = t.size
    if bad is not None and not (bad[0] == n - 1 and status.startswith("left_")):
        n, status = bad[0] + 1, bad[1]
    q, dq = smp.q[:n], smp.dq[:n] * sd[:n, None]
    ddq = smp.dq[:n] * sdd[:n, None] + smp.ddq[:n] * (sd[:n] * sd[:n])[:, None]
    return ClosedLoopTrajectory(
        t=t[:n], s=s[:n], sd=sd[:n], sdd=sdd[:n], lam=lam[:n], q=q, dq=dq, ddq=ddq,
        tau=tau[:n], tau_min=np.array(tau_min[:n]), tau_max=np.array(tau_max[:n]),
        reached=status == "reached", status=status, t_final=float(t[n - 1]),
        joint_names=problem.robot.joint_names, problem=problem)
