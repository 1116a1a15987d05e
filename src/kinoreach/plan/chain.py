"""Chains of path segments and roadmaps: backward composition of reach-avoid sets.

The paper's future work (Section VII) is the composition of sets along a sequence of
paths. A robot follows segments q_0, …, q_{n−1}, each with s in [0, 1], that join end
to start (q_k(1) = q_{k+1}(0)). The sets are computed backward: the last segment's
target is the final target; segment k's target is the slice of segment k+1's set at
its start, {Z_l(0) ≤ ṡ_{k+1} ≤ Z_u(0)} of R_ε,k+1, carried across the junction by the
continuity of the joint velocity q̇ = q' ṡ:

* smooth junction (q'_k(1) ∥ q'_{k+1}(0), same direction): ṡ_k = r ṡ_{k+1} with
  r = ‖q'_{k+1}(0)‖ / ‖q'_k(1)‖, so the window at s = 1 of segment k is
  r [Z_l(0), Z_u(0)] ∩ [C_l^k(1), C_u^k(1)];
* corner (tangents not parallel): q̇ can only be continuous at rest, the window is
  {0} (and 0 must lie in the next set's start slice).

Every state of segment 0's set then reaches the final target across all junctions:
segment k's closed loop ends in its window, which maps into R_ε,k+1 at s = 0.

:class:`Roadmap` does the same on a graph whose edges are paths: from the goal
backward along every route (edge sequence) to the goal.

Only the public API is used (problems, targets, sets, :func:`~kinoreach.motion.closed_loop`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._util.validation import as_scalar, as_vector
from ..errors import InfeasibleError, InvalidInputError
from ..flow.options import IntegrationOptions
from ..model.path import Path
from ..model.robot import Robot
from ..motion import joint_trajectory as _jt
from ..motion.closed_loop import ClosedLoopTrajectory, simulate
from ..motion.path_trajectory import PathTrajectory
from ..reachavoid import ReachAvoidSet, reach_avoid_set
from ..tolerances import JUNCTION_POSITION_ATOL, JUNCTION_SPEED_RTOL, TANGENT_PARALLEL_ATOL
from ..xset.problem import Problem
from ..xset.target import Target

__all__ = ["ChainController", "ChainRun", "ChainSet", "ChainTrajectory", "Junction",
           "Roadmap", "RoadmapPlan", "Route", "RouteReport", "chain", "simulate_chain"]

Array = NDArray[np.float64]
Kind = Literal["smooth", "corner"]


# =================================================================== junctions
@dataclass(frozen=True)
class Junction:
    """Where segment k (at s = 1) meets segment k+1 (at s = 0).

    ``kind`` is ``"smooth"`` (parallel tangents) or ``"corner"``; ``ratio`` is
    r = ‖q'_{k+1}(0)‖ / ‖q'_k(1)‖ (ṡ_k = r ṡ_{k+1}; 0 at a corner, where only rest
    passes); ``next_slice`` is (Z_l(0), Z_u(0)) of segment k+1's set and ``window``
    the target (sd_min, sd_max) of segment k at s = 1: r · next_slice clipped to
    [C_l^k(1), C_u^k(1)] ({0} at a corner).
    """

    index: int
    kind: Kind
    ratio: float
    next_slice: tuple[float, float]
    window: tuple[float, float]

    def to_next(self, sd: float) -> float:
        """ṡ of segment k at s = 1 → ṡ of segment k+1 at s = 0 (q̇ continuous)."""
        return sd / self.ratio if self.kind == "smooth" else 0.0


def _end_tangent(path: Path, s: float) -> tuple[Array, Array]:
    q, dq, _ = path.evaluate(np.array([s]))
    return q[0], dq[0]


def _junction_geometry(before: Path, after: Path, name: str) -> tuple[Kind, float]:
    """(kind, r) of the junction of ``before`` (s = 1) and ``after`` (s = 0); raises
    :class:`InvalidInputError` naming ``name`` if the positions do not meet."""
    q1, t1 = _end_tangent(before, 1.0)
    q0, t0 = _end_tangent(after, 0.0)
    gap = float(np.linalg.norm(q1 - q0))
    if not gap <= JUNCTION_POSITION_ATOL * max(1.0, float(np.linalg.norm(q0))):
        raise InvalidInputError(
            f"{name}: the path ends at q(1) = {np.round(q1, 9).tolist()} but the next one "
            f"starts at q(0) = {np.round(q0, 9).tolist()} (|gap| = {gap:.3g}); segments must "
            "join end to start", field=name)
    n1, n0 = float(np.linalg.norm(t1)), float(np.linalg.norm(t0))
    if np.linalg.norm(t1 / n1 - t0 / n0) <= TANGENT_PARALLEL_ATOL:  # q̇ = q' ṡ continuous
        return "smooth", n0 / n1
    return "corner", 0.0


def _link(problem: Problem, kind: Kind, ratio: float, nxt: ReachAvoidSet, index: int,
          name: str) -> tuple[Junction, Target]:
    """The junction window of ``problem`` (s = 1) onto the start slice of ``nxt``."""
    if nxt.s_min > 0.0:
        raise InfeasibleError(
            f"{name}: the set of the next segment is empty at its start (s_min = "
            f"{nxt.s_min:.9g} > 0); no state at the junction continues")
    z_l, z_u = float(nxt.lower(0.0)[0]), float(nxt.upper(0.0)[0])
    c_l, c_u = (float(v[0]) for v in problem.constraint_bounds([1.0]))
    if kind == "smooth":
        lo, hi = max(ratio * z_l, c_l), min(ratio * z_u, c_u)  # X on both sides
    else:  # a corner: q̇ = 0 on both sides
        lo, hi = (0.0, 0.0) if z_l <= JUNCTION_SPEED_RTOL * max(z_u, 1.0) else (1.0, 0.0)
        lo = max(lo, c_l)
    if not lo <= hi:
        raise InfeasibleError(
            f"{name}: the junction window is empty ({kind}; next start slice [{z_l:.9g}, "
            f"{z_u:.9g}], ratio {ratio:.9g}, this segment's X at s = 1: [{c_l:.9g}, "
            f"{c_u:.9g}])")
    junction = Junction(index, kind, ratio, (z_l, z_u), (lo, hi))
    return junction, Target(1.0, lo, hi)


def _into_next(junction: Junction, nxt: ReachAvoidSet, sd: float, name: str) -> float:
    """ṡ at s = 0 of the next segment from the end speed ``sd``, clipped into the start
    slice within :data:`~kinoreach.tolerances.JUNCTION_SPEED_RTOL`."""
    v = junction.to_next(sd)
    z_l, z_u = junction.next_slice
    slack = JUNCTION_SPEED_RTOL * max(z_u, 1.0)
    if not z_l - slack <= v <= z_u + slack:
        raise InfeasibleError(
            f"{name}: end speed {sd:.9g} maps to sd = {v:.9g} at the next start, outside "
            f"its set's slice [{z_l:.9g}, {z_u:.9g}]")
    return min(max(v, z_l), z_u)


# =================================================================== chains
@dataclass(frozen=True)
class ChainController:
    """The chained controller: segment k's Theorem 1 controller λ_k(s, ṡ).

    ``controller(k, s, sd)`` is λ on segment k; ``segment(k)`` the callable of
    :func:`~kinoreach.motion.closed_loop`; ``to_next(k, sd)`` the speed map of junction k.
    """

    controllers: tuple[Callable, ...]
    junctions: tuple[Junction, ...]

    def segment(self, k: int) -> Callable:
        return self.controllers[k]

    def __call__(self, k: int, s: ArrayLike, sd: ArrayLike) -> Array | float:
        return self.controllers[k](s, sd)

    def to_next(self, k: int, sd: float) -> float:
        return self.junctions[k].to_next(sd)


@dataclass(frozen=True)
class ChainTrajectory(_jt.Exportable):
    """Per-segment :class:`~kinoreach.PathTrajectory` objects played one after the
    other: ``segments[k]`` starts at ``offsets[k]`` seconds.

    Used as one trajectory: q, q̇, q̈ (``traj(t, order)``) and τ (:meth:`torque`) at
    any chain time, :meth:`sample`, and the JointTrajectory export
    (:meth:`to_joint_trajectory`, :meth:`write_json`, :meth:`write_yaml`), as a
    PathTrajectory. ``chainset`` is the :class:`ChainSet` it came from, if any (the
    set of every segment).
    """

    segments: tuple[PathTrajectory, ...]
    chainset: ChainSet | None = field(default=None, repr=False, compare=False)

    @property
    def durations(self) -> Array:
        return np.array([tr.duration for tr in self.segments])

    @property
    def offsets(self) -> Array:
        return np.concatenate([[0.0], np.cumsum(self.durations)[:-1]])

    @property
    def duration(self) -> float:
        return float(self.durations.sum())

    @property
    def nv(self) -> int:
        return self.segments[0].nv

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.segments[0].joint_names

    def _segment_of(self, t: ArrayLike) -> tuple[Array, NDArray[np.intp]]:
        """Chain times ``t`` (checked in [0, duration]) and each one's segment; at a
        junction time the later segment."""
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        tol = 1e-12 * max(1.0, self.duration)
        if tt.ndim != 1 or not np.all(np.isfinite(tt)) or np.any(tt < -tol) or \
                np.any(tt > self.duration + tol):
            raise InvalidInputError(f"t: expected finite times in [0, duration = "
                                    f"{self.duration:.12g}]", field="t")
        k = np.clip(np.searchsorted(self.offsets, tt, "right") - 1, 0, len(self.segments) - 1)
        return tt, k

    def _per_segment(self, t: ArrayLike, fn: Callable[[PathTrajectory, Array], Array]
                     ) -> Array:
        tt, k = self._segment_of(t)
        off = self.offsets
        out = np.empty((tt.size, self.nv))
        for j in np.unique(k).tolist():
            m = k == j
            seg = self.segments[j]
            out[m] = fn(seg, np.clip(tt[m] - off[j], 0.0, seg.duration))
        return out

    def __call__(self, t: ArrayLike, order: int = 0) -> Array:
        """q (``order=0``), q̇ or q̈ at chain times ``t`` (``(len(t), nv)``); at a
        junction time the later segment's value."""
        return self._per_segment(t, lambda seg, tl: seg(tl, order))

    def torque(self, t: ArrayLike) -> Array:
        """τ at chain times ``t``, ``(len(t), nv)``."""
        return self._per_segment(t, lambda seg, tl: seg.torque(tl))

    def sample(self, dt: float) -> dict[str, Array]:
        """Uniform samples every ``dt`` seconds plus the final time, as
        :meth:`PathTrajectory.sample <kinoreach.PathTrajectory.sample>` gives them
        (``t``, ``s``, ``sd``, ``sdd``, ``lam``, ``q``, ``qd``, ``qdd``, ``tau``), with
        ``segment`` (n,): the segment of each sample, whose own s, ṡ, s̈ are given."""
        dt = as_scalar(dt, "dt", positive=True)
        t = np.arange(0.0, self.duration, dt)
        if self.duration - t[-1] > 1e-9:
            t = np.append(t, self.duration)
        else:
            t[-1] = self.duration
        tt, k = self._segment_of(t)
        off = self.offsets
        parts: list[dict[str, Array]] = []
        for j in np.unique(k).tolist():
            seg = self.segments[j]
            tl = np.clip(tt[k == j] - off[j], 0.0, seg.duration)
            parts.append(_samples_at(seg, tl))
        out = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
        out["t"] = tt
        out["segment"] = k
        return out


def _samples_at(seg: PathTrajectory, t: Array) -> dict[str, Array]:
    """The samples of :meth:`PathTrajectory.sample` at the segment's times ``t``."""
    s, sd, sdd = seg.s(t), seg.sd(t), seg.sdd(t)
    problem = seg.problem
    smp = problem.sample(s)
    D, A = problem.accel_bounds_at(smp, sd)
    width = A - D
    ok = np.isfinite(width) & (width > 0)
    lam = np.where(ok, (sdd - np.where(ok, D, 0.0)) / np.where(ok, width, 1.0), 0.0)
    return {"t": t, "s": s, "sd": sd, "sdd": sdd, "lam": np.clip(lam, 0.0, 1.0),
            "q": smp.q, "qd": smp.dq * sd[:, None],
            "qdd": smp.dq * sdd[:, None] + smp.ddq * (sd * sd)[:, None],
            "tau": problem.torques(smp, sd, sdd)}


@dataclass(frozen=True)
class ChainRun:
    """A closed-loop run across a chain: ``runs[k]`` on segment k (its own time from
    0), ``status`` ``"reached"`` or ``"segment <k>: <status>"`` of the first run that
    failed, ``junction_speeds[k]`` the start speed of segment k+1."""

    runs: tuple[ClosedLoopTrajectory, ...]
    status: str
    junction_speeds: tuple[float, ...]

    @property
    def reached(self) -> bool:
        return self.status == "reached"

    @property
    def t_final(self) -> float:
        return float(sum(r.t_final for r in self.runs))


@dataclass(frozen=True)
class ChainSet:
    """The reach-avoid sets of a chain of segments (:func:`chain`).

    ``sets[k]`` is R_ε of segment k toward its target (the final target for the last
    one, the window of ``junctions[k]`` otherwise); ``windows`` and ``kinds`` list
    the junctions' targets and kinds.
    """

    problems: tuple[Problem, ...] = field(repr=False)
    sets: tuple[ReachAvoidSet, ...] = field(repr=False)
    junctions: tuple[Junction, ...]
    final_target: Target
    eps: float

    @property
    def windows(self) -> tuple[tuple[float, float], ...]:
        return tuple(j.window for j in self.junctions)

    @property
    def kinds(self) -> tuple[Kind, ...]:
        return tuple(j.kind for j in self.junctions)

    def contains(self, x0: ArrayLike) -> bool:
        """Whether ``x0 = (s, ṡ)`` on segment 0 lies in its set (then the whole chain
        is traversed)."""
        x = as_vector(x0, "x0", 2)
        return bool(self.sets[0].contains(x[0], x[1])[0])

    def controller(self) -> ChainController:
        """The chained Theorem 1 controller."""
        return ChainController(tuple(r.controller() for r in self.sets), self.junctions)

    def fastest(self, x0: ArrayLike, *, options: IntegrationOptions | None = None
                ) -> ChainTrajectory:
        """The fastest trajectory of every segment, from ``x0`` on segment 0, the end
        speed of segment k mapped into segment k+1's start speed.

        Raises
        ------
        InfeasibleError
            ``x0`` is not in segment 0's set.
        """
        x = as_vector(x0, "x0", 2)
        out = []
        for k, ras in enumerate(self.sets):
            tr = ras.fastest(x, options=options)
            out.append(tr)
            if k < len(self.junctions):
                sd = float(tr.sd([tr.duration])[0])
                x = np.array([0.0, _into_next(self.junctions[k], self.sets[k + 1], sd,
                                              f"junctions[{k}]")])
        return ChainTrajectory(tuple(out), self)


def _as_problems(problems: object) -> tuple[Problem, ...]:
    if isinstance(problems, Problem) or not isinstance(problems, Sequence) or not problems:
        raise InvalidInputError(f"problems: expected a non-empty list of kinoreach.Problem, "
                                f"got {problems!r}", field="problems")
    for k, p in enumerate(problems):
        if not isinstance(p, Problem):
            raise InvalidInputError(f"problems[{k}]: expected a kinoreach.Problem, got "
                                    f"{type(p).__name__}", field=f"problems[{k}]")
    return tuple(problems)


def chain(problems: Sequence[Problem], final_target: Target, eps: float = 0.01, *,
          options: IntegrationOptions | None = None) -> ChainSet:
    """Compose the reach-avoid sets of segments that join end to start, backward.

    Parameters
    ----------
    problems
        One :class:`~kinoreach.Problem` per segment (one robot), q_k(1) = q_{k+1}(0).
    final_target
        X_T of the last segment.
    eps
        ε of Algorithm 2 for every segment.

    Returns
    -------
    ChainSet
        Every segment's set, the junction windows and kinds.

    Raises
    ------
    InvalidInputError
        ``problems[k]`` does not end where ``problems[k+1]`` starts, or the robots differ.
    InfeasibleError
        A set is empty, or a junction window is empty (the message names
        ``junctions[k]``).
    """
    probs = _as_problems(problems)
    if not isinstance(final_target, Target):
        raise InvalidInputError(f"final_target: expected a kinoreach.Target, got "
                                f"{final_target!r}", field="final_target")
    eps = as_scalar(eps, "eps", positive=True)
    for k, p in enumerate(probs[1:], 1):
        if p.robot.model.nv != probs[0].robot.model.nv or p.robot.name != probs[0].robot.name:
            raise InvalidInputError(f"problems[{k}]: robot {p.robot.name!r} differs from "
                                    f"problems[0]'s {probs[0].robot.name!r}",
                                    field=f"problems[{k}]")
    geometry = [_junction_geometry(probs[k].path, probs[k + 1].path, f"problems[{k}]")
                for k in range(len(probs) - 1)]
    sets: list[ReachAvoidSet] = [reach_avoid_set(probs[-1], final_target, eps, options=options)]
    junctions: list[Junction] = []
    for k in range(len(probs) - 2, -1, -1):
        kind, ratio = geometry[k]
        junction, target = _link(probs[k], kind, ratio, sets[0], k, f"junctions[{k}]")
        junctions.insert(0, junction)
        sets.insert(0, reach_avoid_set(probs[k], target, eps, options=options))
    return ChainSet(probs, tuple(sets), tuple(junctions), final_target, eps)


def simulate_chain(chainset: ChainSet, x0: ArrayLike, **kwargs: object) -> ChainRun:
    """Closed loop across the chain from ``x0 = (s0, ṡ0)`` on segment 0.

    Segment k runs under its Theorem 1 controller to its target slice (s = 1 and the
    junction window, or the final target); its end state (1, ṡ) is mapped to
    (0, ṡ / r) of segment k+1 (0 after a corner), clipped into the next set's start
    slice within :data:`~kinoreach.tolerances.JUNCTION_SPEED_RTOL`. ``kwargs`` go to
    :func:`~kinoreach.motion.closed_loop`. The run stops at the first segment that does not
    reach its target.
    """
    if not isinstance(chainset, ChainSet):
        raise InvalidInputError(f"chainset: expected a ChainSet, got {chainset!r}",
                                field="chainset")
    x = as_vector(x0, "x0", 2)
    ctrl = chainset.controller()
    runs: list[ClosedLoopTrajectory] = []
    speeds: list[float] = []
    status = "reached"
    for k, (problem, ras) in enumerate(zip(chainset.problems, chainset.sets)):
        run = simulate(problem, ctrl.segment(k), x, ras.target, **kwargs)  # type: ignore
        runs.append(run)
        if not run.reached:
            status = f"segment {k}: {run.status}"
            break
        if k < len(chainset.junctions):
            try:
                v = _into_next(chainset.junctions[k], chainset.sets[k + 1], float(run.sd[-1]),
                               f"junctions[{k}]")
            except InfeasibleError:
                status = f"segment {k}: missed"
                break
            speeds.append(v)
            x = np.array([0.0, v])
    return ChainRun(tuple(runs), status, tuple(speeds))


# =================================================================== roadmaps
@dataclass(frozen=True)
class Route:
    """A route to the goal: node names, edge indices, its chain and fastest duration."""

    nodes: tuple[str, ...]
    edges: tuple[int, ...]
    chainset: ChainSet = field(repr=False)
    duration: float = math.nan


@dataclass(frozen=True)
class RouteReport:
    """:meth:`RoadmapPlan.routes`: the reachable routes, fastest first, and the
    excluded ones with the reason."""

    routes: tuple[Route, ...]
    excluded: tuple[tuple[tuple[int, ...], str], ...]

    @property
    def fastest(self) -> Route:
        if not self.routes:
            raise InfeasibleError("routes: no route to the goal is reachable from x0")
        return self.routes[0]


@dataclass(frozen=True)
class Roadmap:
    """A graph of configurations (named nodes) joined by paths.

    ``nodes`` maps names to configurations q; ``edges`` are ``(from, to, path)`` with
    path.q(0) = nodes[from] and path.q(1) = nodes[to]. :meth:`plan` propagates sets
    backward from a goal node; the edges that lead to the goal must form a DAG.
    """

    nodes: Mapping[str, ArrayLike]
    edges: Sequence[tuple[str, str, Path]]

    def __post_init__(self) -> None:
        if not isinstance(self.nodes, Mapping):
            raise InvalidInputError(f"nodes: expected a mapping name -> configuration, got "
                                    f"{type(self.nodes).__name__}", field="nodes")
        if isinstance(self.edges, (str, bytes, Mapping)) or not isinstance(self.edges, Sequence):
            raise InvalidInputError(f"edges: expected a list of (from, to, Path), got "
                                    f"{type(self.edges).__name__}", field="edges")
        nodes = {}
        for name, q in dict(self.nodes).items():
            nodes[str(name)] = as_vector(q, f"nodes[{name!r}]")
        for i, e in enumerate(self.edges):
            fld = f"edges[{i}]"
            if not (isinstance(e, tuple) and len(e) == 3 and isinstance(e[2], Path)):
                raise InvalidInputError(f"{fld}: expected (from, to, Path), got {e!r}", field=fld)
            a, b, path = e
            for end, s in ((a, 0.0), (b, 1.0)):
                if end not in nodes:
                    raise InvalidInputError(f"{fld}: unknown node {end!r}", field=fld)
                q = _end_tangent(path, s)[0]
                if q.shape != nodes[end].shape or np.linalg.norm(q - nodes[end]) > \
                        JUNCTION_POSITION_ATOL * max(1.0, float(np.linalg.norm(q))):
                    raise InvalidInputError(
                        f"{fld}: q({s:g}) = {np.round(q, 9).tolist()} is not node {end!r} = "
                        f"{nodes[end].tolist()}", field=fld)
        object.__setattr__(self, "nodes", nodes)
        object.__setattr__(self, "edges", tuple(self.edges))

    def suffixes(self, goal: str) -> dict[int, list[tuple[int, ...]]]:
        """Per edge, its routes to ``goal`` (edge tuples starting with it); edges from
        which the goal cannot be reached, and edges out of the goal, are left out.

        Raises
        ------
        InvalidInputError
            ``goal`` is unknown, or the edges toward it contain a cycle.
        """
        if goal not in self.nodes:
            raise InvalidInputError(f"goal: unknown node {goal!r}", field="goal")
        leads = {goal}  # nodes with a path to the goal (edges out of the goal ignored)
        grew = True
        while grew:
            grew = False
            for a, b, _ in self.edges:
                if b in leads and a not in leads:
                    leads.add(a)
                    grew = True
        toward = [i for i, (a, b, _) in enumerate(self.edges) if b in leads and a != goal]
        out: dict[int, list[tuple[int, ...]]] = {}
        state: dict[int, int] = {}

        def visit(i: int, stack: tuple[int, ...]) -> list[tuple[int, ...]]:
            if state.get(i) == 1:
                cyc = " -> ".join(self.edges[j][0] for j in stack[stack.index(i):])
                raise InvalidInputError(f"edges: the edges toward {goal!r} contain a cycle "
                                        f"{cyc} -> {self.edges[i][0]}", field="edges")
            if i in out:
                return out[i]
            state[i] = 1
            head = self.edges[i][1]
            routes: list[tuple[int, ...]] = [(i,)] if head == goal else []
            for j in toward:
                if self.edges[j][0] == head:
                    routes += [(i, *r) for r in visit(j, (*stack, i))]
            state[i] = 2
            out[i] = routes
            return routes

        for i in toward:
            visit(i, ())
        return {i: r for i, r in out.items() if r}

    def plan(self, problem: Robot | Callable[[Path], Problem], goal: str, target: Target,
             eps: float = 0.01, *, options: IntegrationOptions | None = None,
             max_routes: int = 1000) -> RoadmapPlan:
        """Sets of every edge for every route to ``goal``, propagated backward.

        ``problem`` is a :class:`~kinoreach.Robot` (``kr.Problem(robot, path)``) or a
        callable path → Problem. An edge into the goal has ``target`` (ṡ of that edge
        at s = 1); an edge into node n has, per route continuing with edge e' out of
        n, the junction window of e' (smooth or corner, as in :func:`chain`). Routes
        whose sets are empty are kept with the reason (:attr:`RoadmapPlan.failed`).
        """
        if not isinstance(target, Target):
            raise InvalidInputError(f"target: expected a kinoreach.Target, got {target!r}",
                                    field="target")
        eps = as_scalar(eps, "eps", positive=True)
        make = (lambda p: Problem(problem, p)) if isinstance(problem, Robot) else problem
        if not callable(make):
            raise InvalidInputError(f"problem: expected a Robot or a callable, got {problem!r}",
                                    field="problem")
        suffixes = self.suffixes(goal)
        n_routes = sum(len(r) for r in suffixes.values())
        if n_routes > max_routes:
            raise InvalidInputError(f"max_routes: the roadmap has {n_routes} edge routes to "
                                    f"{goal!r}, more than {max_routes}", field="max_routes")
        problems: dict[int, Problem] = {}
        sets: dict[tuple[int, ...], ReachAvoidSet] = {}
        junctions: dict[tuple[int, ...], Junction] = {}
        failed: dict[tuple[int, ...], str] = {}

        def prob(i: int) -> Problem:
            if i not in problems:
                p = make(self.edges[i][2])
                if not isinstance(p, Problem):
                    raise InvalidInputError(f"problem: returned {p!r} for edges[{i}], not a "
                                            "kinoreach.Problem", field="problem")
                problems[i] = p
            return problems[i]

        for route in sorted({r for rs in suffixes.values() for r in rs}, key=len):
            i, rest = route[0], route[1:]
            try:
                if not rest:
                    sets[route] = reach_avoid_set(prob(i), target, eps, options=options)
                    continue
                if rest in failed:
                    failed[route] = failed[rest]
                    continue
                kind, ratio = _junction_geometry(self.edges[i][2], self.edges[rest[0]][2],
                                                 f"edges[{i}]")
                junction, tgt = _link(prob(i), kind, ratio, sets[rest], 0,
                                      f"junction {self.edges[i][1]!r} (edges[{i}] -> "
                                      f"edges[{rest[0]}])")
                junctions[route] = junction
                sets[route] = reach_avoid_set(prob(i), tgt, eps, options=options)
            except InfeasibleError as exc:
                failed[route] = f"edges[{i}]: {exc}"
        return RoadmapPlan(self, goal, target, eps, problems, sets, junctions, failed)


@dataclass(frozen=True)
class RoadmapPlan:
    """The sets of a :class:`Roadmap` toward ``goal``: ``sets[route]`` is the set of
    ``route[0]`` when the robot continues along ``route[1:]`` (so per edge and per
    successor edge, and the successor's own continuation); ``failed[route]`` the
    reason a route has no set."""

    roadmap: Roadmap
    goal: str
    target: Target
    eps: float
    problems: Mapping[int, Problem] = field(repr=False)
    sets: Mapping[tuple[int, ...], ReachAvoidSet] = field(repr=False)
    junctions: Mapping[tuple[int, ...], Junction] = field(repr=False)
    failed: Mapping[tuple[int, ...], str]

    def chainset(self, route: tuple[int, ...]) -> ChainSet:
        """The :class:`ChainSet` of a route (edge indices)."""
        if route not in self.sets:
            raise InfeasibleError(f"route: {route} has no set: "
                                  f"{self.failed.get(route, 'not a route to the goal')}")
        subs = [route[k:] for k in range(len(route))]
        return ChainSet(tuple(self.problems[r[0]] for r in subs),
                        tuple(self.sets[r] for r in subs),
                        tuple(replace(self.junctions[r], index=k)
                              for k, r in enumerate(subs[:-1])), self.target, self.eps)

    def routes(self, start: str, x0: ArrayLike = (0.0, 0.0)) -> RouteReport:
        """The routes from node ``start`` to the goal that x0 = (s, ṡ) on their first
        edge reaches (x0 in that edge's set for that continuation), fastest first,
        each with its fastest duration (:meth:`ChainSet.fastest`); the others in
        ``excluded`` with the reason."""
        if start not in self.roadmap.nodes:
            raise InvalidInputError(f"start: unknown node {start!r}", field="start")
        x = as_vector(x0, "x0", 2)
        ok: list[Route] = []
        excluded: list[tuple[tuple[int, ...], str]] = []
        candidates = sorted(r for r in {*self.sets, *self.failed}
                            if self.roadmap.edges[r[0]][0] == start)
        for route in candidates:
            if route in self.failed:
                excluded.append((route, self.failed[route]))
                continue
            cs = self.chainset(route)
            if not cs.contains(x):
                ras = cs.sets[0]
                excluded.append((route, f"x0 = {x.tolist()} is not in the first edge's set "
                                        f"(Z_l = {float(ras.lower(x[0])[0]):.6g}, Z_u = "
                                        f"{float(ras.upper(x[0])[0]):.6g})"))
                continue
            nodes = (start, *(self.roadmap.edges[i][1] for i in route))
            ok.append(Route(nodes, route, cs, cs.fastest(x).duration))
        ok.sort(key=lambda r: r.duration)
        return RouteReport(tuple(ok), tuple(excluded))
