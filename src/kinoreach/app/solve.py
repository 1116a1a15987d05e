"""``kinoreach solve`` and ``kinoreach demo``: a problem file's set, its trajectory and
the outputs (result.json, trajectory.csv, the JointTrajectory files, the figures,
report.html and, on request, the C controller)."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path as FsPath
from typing import Any

from ..errors import InfeasibleError, InvalidInputError
from ._phases import Phases

EXIT_OK, EXIT_NOT_REACHED = 0, 4


def unenforced_velocity(problem: Any, trajectory: Any) -> list[dict[str, Any]]:
    """The robot's (URDF) joint velocity limits the problem did not enforce and the
    trajectory exceeds: joint, limit, peak |q̇| (rad/s or m/s) and the excess in %."""
    import numpy as np

    from ..model.limits import JointVelocityLimit

    v = problem.robot.velocity_limits
    if any(isinstance(lim, JointVelocityLimit) for lim in problem.limits) \
            or not np.isfinite(v).any():
        return []
    # the peak from the path's nodes (PathTrajectory.peak_joint_speeds), or a run's own
    # samples: never a time grid, whose size grows with the duration (1/sqrt(limit))
    peak = (trajectory.peak_joint_speeds() if hasattr(trajectory, "peak_joint_speeds")
            else np.abs(trajectory.dq).max(axis=0))
    return [{"joint": name, "limit": float(vi), "peak": float(pi),
             "excess_percent": 100.0 * (pi / vi - 1.0)}
            for name, vi, pi in zip(problem.robot.joint_names, v, peak) if pi > vi]


def joint_jerk(trajectory: Any, dt: float) -> dict[str, float]:
    """Peak |d q̈/dt| per joint (rad/s³; m/s³ for a prismatic joint) of ``trajectory``
    sampled every ``dt`` seconds, as it is exported (:func:`kinoreach.io.joint_limits.
    peak_jerk` on the exported samples)."""
    from ..io.joint_limits import peak_jerk

    smp = trajectory.sample(dt)
    return {name: float(v) for name, v in
            zip(trajectory.joint_names, peak_jerk(smp["t"], smp["qdd"]))}


def solve_command(spec: Any, out: FsPath, args: Any, with_fastest: bool = False) -> int:
    """Solve ``spec`` into ``out`` (``with_fastest``: the demo's outputs); the exit code."""
    from ..io.figures import FigureProcess
    from ..io.outputs import check_output_folder
    from ..io.problem_file import build

    check_output_folder(out)  # before any work: e.g. --out naming the problem file
    _check_export_c(getattr(args, "export_c", None), out)
    phases = Phases(args.quiet, getattr(args, "verbose", False))
    # the dynamics cache is built with the problem (its closed form needs it)
    phases.step("building the problem and its dynamics cache")
    built = build(spec)
    phases.note(f"the dynamics cache: {built.problem.n_evaluations} path points evaluated "
                "(RNEA)")
    drawer = None
    if not getattr(args, "no_figures", False) and (os.cpu_count() or 1) > 1:
        # the figures' child imports matplotlib while this process computes (two cores);
        # plot (no matplotlib) makes the figures' data here and draws them there
        from ..io import plot  # noqa: F401

        drawer = FigureProcess.start(three_d=built.problem.robot.nv != 2)
    try:
        return _solve_built(spec, built, out, args, phases, with_fastest, drawer)
    finally:
        if drawer is not None:
            drawer.stop()


def _solve_built(spec: Any, built: Any, out: FsPath, args: Any, phases: Phases,
                 with_fastest: bool, drawer: Any) -> int:
    from ..io.outputs import write_outputs
    from ..io.results import json_safe
    from ..reachavoid import reach_avoid_set

    phases.step("computing the reach-avoid set")
    ras = reach_avoid_set(built.problem, built.target, built.eps, options=built.options,
                          n_scan=built.n_scan)
    plan = built.trajectory
    closed_loop = chosen = fastest = None
    info: dict[str, Any] | None = None
    if plan is not None:
        closed_loop, chosen, info = _trajectory(built, ras, plan, phases)
    exported_from = None
    if with_fastest and plan is not None:
        exported_from = _urdf_limited(built, ras, plan, phases)
        if exported_from is not None:  # the demo's exports hold the URDF limits
            chosen, fastest, limited = exported_from
            info = {**(info or {}), "exported_with_urdf_velocity_limits": limited}
        else:
            phases.step("computing the fastest trajectory")
            fastest = ras.fastest(plan.x0)
        _check_samples(fastest.duration, plan.dt, plan.dt_field)
        info = {**(info or {}), "fastest_duration_s": fastest.duration}
    info = _checks(built, closed_loop, chosen, fastest, plan, info)
    export_c = _controller_header(ras, args, out, phases)
    phases.step(f"writing outputs to {out}")
    times = phases.times
    timings = {"build": times["building the problem and its dynamics cache"],
               "reach_avoid_set": times["computing the reach-avoid set"],
               "simulate": sum(v for k, v in times.items()
                               if k.startswith(("computing the", "simulating"))
                               and k != "computing the reach-avoid set")}
    write_outputs(out, ras, closed_loop, {**spec.echo(), "file_sha256": spec.file_hashes()},
                  timings,
                  figures=not getattr(args, "no_figures", False), chosen=chosen,
                  dt=plan.dt if plan is not None else 1e-3, info=info, fastest=fastest,
                  figure_processes=min(os.cpu_count() or 1, 2), figure_process=drawer,
                  extra=export_c[1] if export_c is not None and export_c[1] else None,
                  fastest_label="fastest (URDF velocity limits)" if exported_from
                  else "fastest")
    if export_c is not None and export_c[2] is not None:  # at FILE, once the outputs are
        from .._util.files import atomic_write, out_errors

        with out_errors(export_c[0], field="export_c"):
            atomic_write(FsPath(export_c[0]), export_c[2])
    phases.done()
    summary = _summary(ras, closed_loop, timings, out, info)
    if export_c is not None:
        summary["controller_header"] = export_c[0]
    if args.json:
        print(json.dumps(json_safe(summary), indent=1, allow_nan=False))
    elif not args.quiet:
        _print_summary(summary)
    if closed_loop is not None and closed_loop.status != "reached":
        print(f"kinoreach: closed loop: {closed_loop.status} (the target was not reached; "
              f"outputs written to {out})", file=sys.stderr)
        return EXIT_NOT_REACHED
    return EXIT_OK


def _trajectory(built: Any, ras: Any, plan: Any, phases: Phases
                ) -> tuple[Any, Any, dict[str, Any]]:
    """The closed loop (Theorem 1) or the path trajectory ``plan`` asks for: (closed
    loop or None, the trajectory to export or None, result.json's entry)."""
    _check_start(ras, plan)
    closed_loop = None
    if plan.kind == "theorem1":
        phases.step("simulating the closed loop")
        from ..motion.closed_loop import simulate

        closed_loop = simulate(built.problem, ras.controller(), plan.x0, built.target,
                               dt=1.0 / built.rate, t_max=built.t_max, method="collocation")
        # exported only when it reaches the target: a run that left X or missed
        # X_T is no trajectory to send to a robot (trajectory.csv still has it)
        chosen = closed_loop.path_trajectory() if closed_loop.reached else None
        duration = closed_loop.t_final
    else:
        phases.step(f"computing the {plan.kind} trajectory")
        chosen = _path_trajectory(ras, plan)
        duration = chosen.duration
    _check_samples(duration, plan.dt, plan.dt_field)
    info = {"kind": plan.kind, "x0": plan.x0, "x0_from": "default (rest at s = 0)"
            if plan.x0_default else plan.x0_field, "duration_s": duration,
            "dt_s": plan.dt, "exported": chosen is not None}
    if plan.kind == "duration":
        info["requested_duration_s"] = plan.duration
    return closed_loop, chosen, info


def _checks(built: Any, closed_loop: Any, chosen: Any, fastest: Any, plan: Any,
            info: dict[str, Any] | None) -> dict[str, Any] | None:
    """Add to ``info`` the URDF velocity limits the trajectories exceed unenforced and
    the peak joint jerk of each exported trajectory."""
    checked = {"trajectory": chosen, "fastest trajectory": fastest}
    if closed_loop is not None and (chosen is None or chosen.problem is not built.problem):
        checked["closed loop"] = closed_loop.path_trajectory()
    excess = {k: unenforced_velocity(tr.problem, tr) for k, tr in checked.items()
              if tr is not None}
    excess = {k: v for k, v in excess.items() if v}
    if excess:
        info = {**(info or {}), "unenforced_velocity_limits": excess}
    if chosen is not None:
        info = {**(info or {}), "peak_jerk": joint_jerk(chosen, plan.dt)}
    if fastest is not None:
        info = {**(info or {}), "fastest_peak_jerk": joint_jerk(fastest, plan.dt)}
    return info


def _urdf_limited(built: Any, ras: Any, plan: Any, phases: Phases
                  ) -> tuple[Any, Any, dict[str, Any]] | None:
    """The demo's exported trajectories when its problem leaves the robot's own (URDF)
    joint velocity limits off (the paper's torque-only setting): the same path with
    them on, a second set, its closed loop from x0 and its fastest trajectory, so that
    no JointTrajectory file the demo writes breaks them. None when the problem
    enforces them already (nothing to redo).

    The target is the paper's intersected with X there (all of X(c) where they do not
    meet: the limits lower C_u below the paper's window); x0 is the paper's, moved
    down to Z_u(s0) if it lies above the second set."""
    import numpy as np

    from ..model.limits import JointVelocityLimit
    from ..motion.closed_loop import simulate
    from ..reachavoid import reach_avoid_set
    from ..xset.problem import Problem
    from ..xset.target import Target

    problem = built.problem
    if any(isinstance(lim, JointVelocityLimit) for lim in problem.limits) \
            or not np.isfinite(problem.robot.velocity_limits).any():
        return None
    phases.step("computing the set with the URDF velocity limits")
    limited = Problem(problem.robot, problem.path, torque_limits=problem.torque,
                      joint_velocity_limits="robot",
                      extra_limits=[*problem.limits, *problem.accel_limits])
    tg = built.target
    c_l, c_u = (float(v[0]) for v in limited.constraint_bounds([tg.s]))
    lo, hi = max(tg.sd_min, c_l), min(tg.sd_max, c_u)
    target = Target(tg.s, lo, hi) if lo < hi else Target(tg.s, c_l, c_u)
    ras2 = reach_avoid_set(limited, target, built.eps, options=built.options,
                           n_scan=built.n_scan)
    s0, sd0 = plan.x0
    up, low = float(ras2.upper([s0])[0]), float(ras2.lower([s0])[0])
    x0 = [s0, min(max(sd0, low), up * (1.0 - 1e-6))]
    phases.step("computing the exported trajectories")
    run = simulate(limited, ras2.controller(), x0, target, dt=1.0 / built.rate,
                   t_max=built.t_max, method="collocation")
    if not run.reached:
        raise InfeasibleError(f"simulate.x0: the closed loop with the URDF velocity limits "
                              f"from {x0} did not reach its target: {run.status}")
    fastest = ras2.fastest(x0)
    entry = {"target": {"s": target.s, "sd_min": target.sd_min, "sd_max": target.sd_max},
             "x0": x0, "closed_loop_duration_s": run.t_final,
             "fastest_duration_s": fastest.duration,
             "velocity_limits": dict(zip(limited.robot.joint_names,
                                         map(float, limited.robot.velocity_limits)))}
    return run.path_trajectory(), fastest, entry


def _controller_header(ras: Any, args: Any, out: FsPath, phases: Phases
                       ) -> tuple[str, dict[str, bytes | str], bytes | None] | None:
    """``--export-c [FILE]``: the controller as a C99 header, ``controller.h`` among the
    outputs or at FILE: (where it goes, the files to write among the outputs, the
    bytes to write at FILE)."""
    target = getattr(args, "export_c", None)
    if target is None:
        return None
    import tempfile

    from ..io.export_c import export_c

    phases.step("exporting the C controller")
    with tempfile.TemporaryDirectory(prefix="kinoreach-c-") as tmp:
        try:
            export_c(ras, FsPath(tmp) / "controller.h")
        except InvalidInputError as exc:
            message = str(exc)
            if exc.field and message.startswith(f"{exc.field}: "):
                message = message[len(exc.field) + 2:]
            raise InvalidInputError(f"export_c: {message}", field="export_c") from exc
        data = (FsPath(tmp) / "controller.h").read_bytes()
    if target == "":  # --export-c alone: among the outputs
        return str(out / "controller.h"), {"controller.h": data}, None
    return target, {}, data


def _check_export_c(target: str | None, out: FsPath) -> None:
    """Refuse an ``--export-c FILE`` that cannot be written, before any work (FILE may
    be in the output folder the run is about to make)."""
    if not target:
        return
    path = FsPath(target)
    in_out = path.parent.resolve() == FsPath(out).resolve()
    if path.is_dir() or not (path.parent.is_dir() or in_out):
        what = "is a folder" if path.is_dir() else f"is in {str(path.parent)!r}, not a folder"
        raise InvalidInputError(f"export_c: {target!r} {what}; give a file name for the C "
                                "header", field="export_c")


def _check_start(ras: Any, plan: Any) -> None:
    """x0 in R_ε, or exit 3 naming the field x0 came from."""
    if not ras.contains([plan.x0[0]], [plan.x0[1]])[0]:
        what = " (rest at s = 0, the default)" if plan.x0_default else ""
        reach = ("no admissible controller reaches the target from it" if plan.kind ==
                 "theorem1" else "no trajectory reaches the target from it inside the set")
        raise _infeasible(plan.x0_field, f"{plan.x0}{what} is outside R_eps; {reach}")


def _infeasible(field: str, message: str) -> InfeasibleError:
    """An InfeasibleError whose ``field`` is ``field`` (kept as data for ``--json``)."""
    exc = InfeasibleError(f"{field}: {message}")
    exc.field = field  # type: ignore[attr-defined]
    return exc


def _path_trajectory(ras: Any, plan: Any) -> Any:
    """The fastest trajectory, or the one of ``plan.duration`` (an infeasible duration
    is exit 3 naming trajectory.duration and the range the set allows)."""
    if plan.kind == "fastest":
        return ras.fastest(plan.x0)
    try:
        return ras.trajectory(plan.x0, duration=plan.duration)
    except InfeasibleError as exc:
        message = str(exc)
        if message.startswith("duration: "):
            message = message[len("duration: "):]
        raise _infeasible("trajectory.duration", message) from exc


def _check_samples(duration: float, dt: float, field: str) -> None:
    """At most MAX_SAMPLES rows in an export (duration / dt)."""
    from ..io.problem_file import MAX_SAMPLES

    if duration / dt > MAX_SAMPLES:
        raise InvalidInputError(
            f"{field}: {duration:.6g} s every {dt:g} s is {duration / dt:.3g} samples, more "
            f"than {MAX_SAMPLES}; use a larger step", field=field)


def _summary(ras: Any, trajectory: Any, timings: dict[str, float], out: FsPath,
             info: dict[str, Any] | None = None) -> dict[str, Any]:
    import numpy as np

    s = np.unique(np.clip([0.0, 0.25, 0.5, 0.75, ras.target.s], ras.s_min, ras.target.s))
    summary: dict[str, Any] = {
        "robot": ras.problem.robot.name, "situation": ras.situation,
        "x_a": ras.x_a.tolist(), "x_a_boundary": ras.x_a_boundary,
        "x_d": ras.x_d.tolist(), "x_d_boundary": ras.x_d_boundary,
        "interval_counts": ras.interval_counts(), "lower_boundary_valid": ras.lower_boundary_valid,
        "s_min": ras.s_min,
        "set": [{"s": float(si), "sd_min": float(lo), "sd_max": float(up)}
                for si, lo, up in zip(s, ras.lower(s), ras.upper(s))],
        "compute_time_s": timings["reach_avoid_set"], "output": str(out)}
    payload = ras.problem.robot.payload
    if payload is not None:  # a mass range: which end binds, whose torques are shown
        summary["payload"] = {**payload.describe(), "binding": ras.payload_binding(),
                              "torques_shown_at": payload.labels()[0]}
    if trajectory is not None:
        summary["closed_loop"] = {"status": trajectory.status,
                                  "time_to_target_s": trajectory.t_final}
    if info is not None:
        summary["trajectory"] = info
    return summary


def _payload_line(pl: dict[str, Any]) -> str:
    """The summary's line of a payload mass range."""
    lo, hi = pl["mass"]
    shares = "; ".join(f"{side} by " + ", ".join(f"{end} {100 * v:.0f} %" for end, v in b.items())
                       for side, b in pl["binding"].items())
    return (f"  payload         {lo:g}-{hi:g} kg at {pl['frame']}, every mass held (bound: "
            f"{shares}); torques shown at {pl['torques_shown_at']}")


def _print_summary(sm: dict[str, Any]) -> None:
    c = sm["interval_counts"]
    print(f"kinoreach: {sm['robot']}")
    print(f"  situation       {sm['situation']}")
    print(f"  x_a             ({sm['x_a'][0]:.6f}, {sm['x_a'][1]:.6f}) on {sm['x_a_boundary']}")
    print(f"  x_d             ({sm['x_d'][0]:.6f}, {sm['x_d'][1]:.6f}) on {sm['x_d_boundary']}")
    print(f"  intervals       upper: {c['upper']['in']} in / {c['upper']['out']} out; "
          f"lower: {c['lower']['in']} in / {c['lower']['out']} out "
          f"({'whole lower boundary valid' if sm['lower_boundary_valid'] else 'lower extended'})")
    print("  R_eps           " + "; ".join(f"s={r['s']:.2f}: [{r['sd_min']:.4f}, {r['sd_max']:.4f}]"
                                         for r in sm["set"]))
    if "payload" in sm:
        print(_payload_line(sm["payload"]))
    if "closed_loop" in sm:
        cl = sm["closed_loop"]
        print(f"  closed loop     {cl['status']} in {cl['time_to_target_s']:.4f} s")
    tr = sm.get("trajectory") or {}
    if "kind" in tr:
        x0 = ", ".join(f"{v:g}" for v in tr["x0"])
        note = "" if tr["exported"] else " (not exported: the target was not reached)"
        print(f"  trajectory      {tr['kind']} from ({x0}): {tr['duration_s']:.4f} s{note}")
    for which, rows in (tr.get("unenforced_velocity_limits") or {}).items():
        worst = ", ".join(f"{r['joint']} {r['peak']:.4g} > {r['limit']:.4g} "
                          f"(+{r['excess_percent']:.0f} %)" for r in rows)
        print(f"  warning         the {which} exceeds URDF joint velocity limits that this "
              f"problem does not enforce (limits.joint_velocity = \"none\"): {worst}")
    limited = tr.get("exported_with_urdf_velocity_limits")
    if limited is not None:
        t = limited["target"]
        print("  exported        the JointTrajectory files come from the same path with the "
              "URDF joint velocity limits on (a second set, target s = "
              f"{t['s']:g}, sd in [{t['sd_min']:.4g}, {t['sd_max']:.4g}]; closed loop "
              f"{limited['closed_loop_duration_s']:.4f} s); the figures and trajectory.csv "
              "show the paper's torque-only set")
    if "fastest_duration_s" in tr:
        start = "the same x0" if limited is None else \
            "(" + ", ".join(f"{v:.6g}" for v in limited["x0"]) + ") with the URDF velocity limits"
        print(f"  fastest         {tr['fastest_duration_s']:.4f} s from {start} "
              "(fastest.csv, fastest_joint_trajectory.json)")
    if "peak_jerk" in tr:
        print("  peak jerk       " + ", ".join(f"{j} {v:.4g}" for j, v in tr["peak_jerk"].items())
              + " rad/s³ (exported samples)")
    if "controller_header" in sm:
        print(f"  C controller    {sm['controller_header']}")
    print(f"  compute time    {sm['compute_time_s']:.3f} s")
    print(f"  outputs         {sm['output']}/")
