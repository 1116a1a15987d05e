"""Algorithm 1 of the paper: the approximation R_ε(X_T) of the reach-avoid set.

Lines 3-6 integrate the extreme trajectories T_u* = T_b(x_u*, 0) and T_l* = T_b(x_l*, 1)
backward from the top and the bottom of X_T and find their leftmost points
x_d = Q(T_u*) and x_a = Q(T_l*). Where x_a and x_d lie decides which boundary is
extended along V^u or V^l by Algorithm 2 (lines 7-21): the six situations of Fig. 2,
listed in :class:`Situation` and dispatched in :func:`extend_boundaries`. Line 22 is
the result, :class:`~kinoreach.reachavoid.ReachAvoidSet`.

Each extreme trajectory ends on V^u, on V^l or at s = 0 ("start"). T_u* lies above T_l*
wherever both exist (they start ordered on the slice s = c and can meet at most once,
Lemmas 3-4, with the higher λ above to the right of a meeting point), so T_l* cannot
reach V^u unless T_u* has met V^u first, and T_u* cannot reach V^l unless T_l* has met
V^l first. Of the 3 x 3 pairs (x_a, x_d) this leaves six, the six panels of Fig. 2.

The text of the paper fixes panels a, b (lines 7 and 10) and f (Section VI: "Situation 6
... Figure 2f", both boundaries extended); panels c-e are not described one by one (the
figure is not in the text we have), so kinoreach numbers them by the branches of lines
13-21: c = only the x_a branch (line 14) extends, d = only the x_d branch (line 18),
e = neither, f = both (docs/paper_map.md, "Situations of Fig. 2" and departure 16).
"""

from __future__ import annotations

import logging
import time

import numpy as np

from .._util.validation import EPS_MIN, MAX_MAGNITUDE, N_SCAN_MAX, N_SCAN_MIN, as_int, as_scalar
from ..engine.sets import scope as engine_scope
from ..errors import InfeasibleError, IntegrationError, InvalidInputError
from ..flow.backward import integrate_backward
from ..flow.extreme import ExtremeTrajectory
from ..flow.options import IntegrationOptions
from ..xset.problem import SCAN_POINTS, Problem
from ..xset.target import Target
from .algorithm2 import Sweep, extend, unextended
from .set import ReachAvoidSet
from .situations import Situation, boundary_label

#: progress of long solves, on the "kinoreach" loggers (logging.basicConfig(level=INFO)
#: shows it; the command line's --verbose does)
_log = logging.getLogger(__name__)


def extend_boundaries(problem: Problem, case: Situation | None, t_u: ExtremeTrajectory,
                      t_l: ExtremeTrajectory, eps: float, options: IntegrationOptions,
                      n_scan: int) -> tuple[Sweep, Sweep]:
    """Algorithm 1, lines 7-21: ``(Z_u, Z_l)`` for the situation ``case``.

    Z_l is extended along V^l (λ = 1) and Z_u along V^u (λ = 0) with Algorithm 2
    (:func:`~kinoreach.reachavoid.algorithm2.extend`). An extension stops early where its
    trajectory meets the other boundary; in Situation 6 Z_u is then extended only down
    to where Z_l met V^u, left of which the set is empty (docs/paper_map.md,
    departure 6). ``case = None`` (a pair of end points outside Fig. 2, departure 7)
    extends nothing.
    """
    def along_lower(s_stop: float) -> Sweep:
        return extend(problem, "lower", t_l, s_stop, eps, options, n_scan)

    def along_upper(s_stop: float) -> Sweep:
        return extend(problem, "upper", t_u, s_stop, eps, options, n_scan)

    def where_meets_upper(z: Sweep) -> float:  # (x_end)_1 for Z_u: Z_l's end on V^u, or 0
        return z.s_end if z.end == "upper" else 0.0

    match case:
        case Situation.BOTH_ON_LOWER:  # Alg. 1, l. 7
            z_l = along_lower(t_u.s_end)  # l. 8: extend(V^l, [(x_d)_1, (x_a)_1], 1, ε)
            z_u = unextended(t_u, "upper")  # l. 9
        case Situation.BOTH_ON_UPPER:  # Alg. 1, l. 10
            z_l = unextended(t_l, "lower")  # l. 12
            # l. 11 writes [(x_d)_1, (x_a)_1], but (x_a)_1 < (x_d)_1 here: extend over
            # [(x_a)_1, (x_d)_1] (paper_map.md, typo 9); Z_l = T_l* ends on V^u at x_a
            z_u = along_upper(where_meets_upper(z_l))
        case Situation.LOWER_ONLY:  # Alg. 1, l. 13-14
            z_l = along_lower(0.0)  # l. 15: extend(V^l, [0, (x_a)_1], 1, ε)
            z_u = unextended(t_u, "upper")  # l. 21
        case Situation.UPPER_ONLY:  # Alg. 1, l. 13, 16-18
            z_l = unextended(t_l, "lower")  # l. 17
            z_u = along_upper(0.0)  # l. 19: extend(V^u, [0, (x_d)_1], 0, ε)
        case Situation.NEITHER:  # Alg. 1, l. 13, 16-17, 20-21
            z_l = unextended(t_l, "lower")  # l. 17
            z_u = unextended(t_u, "upper")  # l. 21
        case Situation.BOTH_EXTENDED:  # Alg. 1, l. 13-14, 18
            z_l = along_lower(0.0)  # l. 15: extend(V^l, [0, (x_a)_1], 1, ε)
            # l. 19: extend(V^u, [0, (x_d)_1], 0, ε), but only down to where Z_l met V^u
            # if its extension did (paper_map.md, departure 6)
            z_u = along_upper(where_meets_upper(z_l))
        case _:  # not a situation of Fig. 2 (Lemmas 3-4): nothing to extend
            z_l, z_u = unextended(t_l, "lower"), unextended(t_u, "upper")
    return z_u, z_l


def reach_avoid_set(problem: Problem, target: Target, eps: float = 0.01, *,
                    options: IntegrationOptions | None = None,
                    n_scan: int = SCAN_POINTS) -> ReachAvoidSet:
    """Compute R_ε(X_T) with Algorithm 1 and Algorithm 2 of the paper.

    Parameters
    ----------
    problem, target
        The planning problem and the target interval X_T (must lie in X).
    eps
        ε of Algorithm 2: the offset from V^u / V^l at the right end of each I_out
        stretch (reduced to half the slice width where X is thinner than 2ε).
        Smaller ε gives a set closer to the true reach-avoid set R(X_T).
    options
        Integrator tolerances (:class:`~kinoreach.flow.options.IntegrationOptions`).
    n_scan
        Density of the grid on which kinks and sign changes of S are looked for
        (points per unit of s; the default grid is the problem's boundary table, so it
        is evaluated once per problem).

    Returns
    -------
    ReachAvoidSet
        The set, its boundaries and the situation of Fig. 2 that applied.

    Raises
    ------
    InvalidInputError
        ``problem`` or ``target`` has the wrong type, or ``eps`` is not positive.
    InfeasibleError
        X_T is outside X, X is empty somewhere on [0, c], or R_ε is empty.
    IntegrationError
        An integration failed, or the internal check Z_l ≤ Z_u failed.
    """
    if not isinstance(problem, Problem):
        raise InvalidInputError(
            f"problem: expected a kinoreach.Problem, got {type(problem).__name__}",
            field="problem")
    if not isinstance(target, Target):
        raise InvalidInputError(
            f"target: expected a kinoreach.Target, got {type(target).__name__}",
            field="target")
    eps = as_scalar(eps, "eps", positive=True, max_abs=MAX_MAGNITUDE)
    if eps < EPS_MIN:
        raise InvalidInputError(f"eps: must be >= {EPS_MIN:g} (the integrator cannot resolve "
                                f"a smaller offset from the boundary), got {eps!r}", field="eps")
    if options is not None and not isinstance(options, IntegrationOptions):
        raise InvalidInputError(
            f"options: expected a kinoreach.IntegrationOptions, got {type(options).__name__} "
            f"{options!r:.60}", field="options")
    n_scan = as_int(n_scan, "n_scan", N_SCAN_MIN, N_SCAN_MAX)
    options = options or IntegrationOptions()
    # the set kernels (boundary table, kinks, condition (21)) follow options.engine too
    with engine_scope(options.engine):
        return _reach_avoid_set(problem, target, eps, options, n_scan)


def _reach_avoid_set(problem: Problem, target: Target, eps: float,
                     options: IntegrationOptions, n_scan: int) -> ReachAvoidSet:
    """:func:`reach_avoid_set` on checked arguments."""
    t0 = time.perf_counter()
    target.check_inside(problem)  # X_T ⊂ X (16)
    c = target.s
    grid, lo_sq, up_sq = problem.table().envelopes()  # X must be non-empty on [0, c]
    on = grid <= c
    problem.check_nonempty(grid[on], lo_sq[on], up_sq[on])
    _log.info("X on [0, %.6g]: %d table points, %.3f s", c, int(on.sum()),
              time.perf_counter() - t0)
    t_u = integrate_backward(problem, c, target.sd_max, 0.0, 0.0, options)  # l. 3-4: T_u*, x_d
    t_l = integrate_backward(problem, c, target.sd_min, 1.0, 0.0, options)  # l. 5-6: T_l*, x_a
    case = Situation.of(boundary_label(t_l.end), boundary_label(t_u.end))
    _log.info("T_u*, T_l* (lines 3-6): situation %s, %.3f s",
              case.number if case else None, time.perf_counter() - t0)
    upper, lower = extend_boundaries(problem, case, t_u, t_l, eps, options, n_scan)
    _log.info("Algorithm 2: %d + %d boundary pieces, %.3f s", len(upper.pieces),
              len(lower.pieces), time.perf_counter() - t0)
    # l. 22: R_ε = R_l(Z_u) ∩ R_u(Z_l), the states between Z_l and Z_u (paper_map.md,
    # typo 3); it is empty left of where Z_u meets V^l or Z_l meets V^u
    s_min = max(upper.s_end if upper.end == "lower" else 0.0,
                lower.s_end if lower.end == "upper" else 0.0)
    if not s_min < c:
        raise InfeasibleError("R_eps is empty: the extreme trajectories leave X at the target")
    result = ReachAvoidSet(problem=problem, target=target, eps=eps, s_min=float(s_min),
                           upper_sweep=upper, lower_sweep=lower, case=case,
                           compute_time=time.perf_counter() - t0,
                           n_evaluations=problem.n_evaluations)
    grid = np.linspace(s_min, c, 201)[1:-1]
    up, lo = result.upper(grid), result.lower(grid)
    if np.any(lo > up + 1e-9 * np.maximum(up, 1.0)):
        k = int(np.argmax(lo > up))
        raise IntegrationError(
            f"internal check failed: Z_l > Z_u at s = {grid[k]:.9g} ({lo[k]:.9g} > {up[k]:.9g})")
    return result


#: (x_a boundary, x_d boundary) -> situation label, for all six situations of Fig. 2
