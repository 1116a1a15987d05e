"""One job, in any process: solving a problem table into a JSON-ready record, and
the cache of built problems a worker keeps between jobs."""

from __future__ import annotations

import json
import math
import os
import time
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any

import numpy as np

from ...errors import InfeasibleError, InvalidInputError
from ...flow.options import IntegrationOptions
from ...io.problem_file import build, parse_problem
from ...reachavoid import reach_avoid_set
from ...xset.target import Target
from .store import TRAJECTORY_TEXT

if TYPE_CHECKING:
    from ...reachavoid import ReachAvoidSet
    from ...xset.problem import Problem

#: built problems a worker keeps (a UR5 problem holds a few MB of tables)
MODEL_CACHE_SIZE = 8


class ModelCache:
    """Built problems by the job's ``robot``, ``path`` and ``limits`` tables (LRU).

    Parameters
    ----------
    size
        How many problems to keep; the least recently used is dropped first.
    """

    def __init__(self, size: int = MODEL_CACHE_SIZE) -> None:
        self.size = size
        self._items: OrderedDict[str, Problem] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def get(self, key: str) -> Problem | None:
        problem = self._items.get(key)
        if problem is None:
            self.misses += 1
        else:
            self.hits += 1
            self._items.move_to_end(key)
        return problem

    def put(self, key: str, problem: Problem) -> None:
        self._items[key] = problem
        self._items.move_to_end(key)
        while len(self._items) > self.size:
            self._items.popitem(last=False)


def _model_key(echo: Mapping[str, Any], base_dir: str | None) -> str:
    doc = {k: echo[k] for k in ("robot", "path", "limits")}
    if "urdf" in doc["robot"]:
        doc["base_dir"] = str(FsPath(base_dir or ".").resolve())
    return json.dumps(doc, sort_keys=True, default=repr)


def _settings(echo: Mapping[str, Any]) -> tuple[Target, float, IntegrationOptions, int]:
    """The per-job part of a validated table (defaults filled in by ``parse_problem``):
    the target, ε, the integrator options and n_scan, as ``build`` makes them."""
    tg, sv = echo["target"], echo["solver"]
    return (Target(tg["s"], tg["sd_min"], tg["sd_max"]), float(sv["eps"]),
            IntegrationOptions(rtol=sv["rtol"], atol=sv["atol"]), int(sv["n_scan"]))


def solve_table(table: Mapping[str, Any], *, source: str = "<job>",
                base_dir: str | os.PathLike[str] | None = None,
                cache: ModelCache | None = None) -> dict[str, Any]:
    """Solve one problem table; never raises for a problem's own error.

    Returns a JSON-ready record: ``status`` (``ok``, ``infeasible``, ``bad_input`` or
    ``failed``), ``error`` (``type``, ``field``, ``message``) or ``None``,
    ``result`` (see :func:`set_document`) or ``None``, ``timings_s`` and ``cached``
    (whether the problem came from ``cache``).
    """
    t0 = time.perf_counter()
    timings = {"build": 0.0, "reach_avoid_set": 0.0}
    cached = False
    text: str | None = None
    try:
        kw: dict[str, Any] = {} if base_dir is None else {"base_dir": FsPath(base_dir)}
        spec = parse_problem(dict(table), source, **kw)
        echo = spec.echo()
        key = _model_key(echo, None if base_dir is None else str(base_dir))
        problem = cache.get(key) if cache is not None else None
        cached = problem is not None
        if problem is None:
            problem = build(spec).problem
            if cache is not None:
                cache.put(key, problem)
        target, eps, options, n_scan = _settings(echo)
        t1 = time.perf_counter()
        timings["build"] = t1 - t0
        ras = reach_avoid_set(problem, target, eps, options=options, n_scan=n_scan)
        t2 = time.perf_counter()
        timings["reach_avoid_set"] = t2 - t1
        result = set_document(ras, echo["simulate"].get("x0"))
        if spec.trajectory.kind is not None:  # [trajectory]: retime the path too
            result["trajectory"], text = _trajectory(spec, ras)
            timings["trajectory"] = time.perf_counter() - t2
        status, error = "ok", None
    except Exception as exc:
        status, error, result = _status_of(exc), _error_record(exc), None
        text = None
    timings["total"] = time.perf_counter() - t0
    record = {"status": status, "error": error, "result": result, "timings_s": timings,
              "cached": cached}
    if text is not None:  # written by the client as OUT/trajectories/<job-id>.yaml
        record[TRAJECTORY_TEXT] = text
    return record


def _trajectory(spec: Any, ras: ReachAvoidSet) -> tuple[dict[str, Any], str | None]:
    """The ``[trajectory]`` a job asks for on its set: its entry in the job's result
    (kind, x0, duration, peak joint jerk) and the JointTrajectory YAML text (None for
    a closed loop that did not reach the target: nothing to send to a robot)."""
    from ...io.problem_file import trajectory_plan
    from ...motion.joint_trajectory import path_joint_trajectory_texts
    from ..solve import _check_samples, _check_start, _path_trajectory, joint_jerk

    plan = trajectory_plan(spec)
    assert plan is not None
    _check_start(ras, plan)
    if plan.kind == "theorem1":
        from ...motion.closed_loop import simulate

        sm = spec.simulate
        run = simulate(ras.problem, ras.controller(), plan.x0, ras.target, dt=1.0 / sm.rate,
                       t_max=sm.t_max, method="collocation")
        chosen = run.path_trajectory() if run.reached else None
        duration = run.t_final
    else:
        chosen = _path_trajectory(ras, plan)
        duration = chosen.duration
    _check_samples(duration, plan.dt, plan.dt_field)
    entry: dict[str, Any] = {"kind": plan.kind, "x0": plan.x0, "duration_s": duration,
                             "dt_s": plan.dt, "exported": chosen is not None}
    if chosen is None:
        return entry, None
    entry["peak_jerk"] = joint_jerk(chosen, plan.dt)
    return _jsonable(entry), path_joint_trajectory_texts(chosen, plan.dt)[1]


def _status_of(exc: BaseException) -> str:
    if isinstance(exc, InfeasibleError):
        return "infeasible"
    if isinstance(exc, InvalidInputError):
        return "bad_input"
    return "failed"


def _error_record(exc: BaseException) -> dict[str, Any]:
    from .._fields import error_field

    return {"type": type(exc).__name__, "field": error_field(exc),
            "message": str(exc) or repr(exc)}


def set_document(ras: ReachAvoidSet, x0: Sequence[float] | None = None) -> dict[str, Any]:
    """The compact JSON record of a reach-avoid set: the summary (situation, x_a,
    x_d, intervals, ...), the windows ``[Z_l(s), Z_u(s)]`` at s_min (0 when the set
    reaches the start) and at the target c, both boundaries as polylines
    (:meth:`~kinoreach.ReachAvoidSet.polylines`) and, when the table gives
    ``simulate.x0``, whether x0 lies in the set.

    ``n_dynamics_evaluations`` counts the evaluations this job made: on a problem
    reused from the cache it leaves out those the problem had already made.
    """
    poly = ras.polylines()
    s_w = np.array([ras.s_min, ras.target.s])
    lo, up = ras.lower(s_w), ras.upper(s_w)
    doc: dict[str, Any] = dict(ras.summary())
    doc["windows"] = {name: {"s": float(s_w[k]), "sd_min": float(lo[k]), "sd_max": float(up[k])}
                      for k, name in enumerate(("start", "target"))}
    doc["boundaries"] = {"s": poly["s"], "upper": poly["upper"], "lower": poly["lower"]}
    if x0 is not None:
        doc["x0"] = list(x0)
        doc["x0_inside"] = bool(ras.contains([x0[0]], [x0[1]])[0])
    return _jsonable(doc)


def _jsonable(obj: Any) -> Any:
    """JSON-safe copy: arrays to lists, numpy scalars to Python, non-finite floats
    to None."""
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind == "f" and np.isfinite(obj).all():
            return obj.tolist()  # Python floats already: no walk over the elements
        return _jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None
    return obj
