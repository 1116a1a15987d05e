"""``kinoreach check``: validate a problem file and print what was understood, with
every limit the solver will enforce by the name a user knows it by and its values."""

from __future__ import annotations

import json
from typing import Any

#: user-facing names of the limit kinds of :meth:`kinoreach.Problem.describe`
#: (torque limits are described by their class: mapped here, never shown)
LIMIT_NAMES = {
    "ConstantTorqueLimit": "torque",
    "TorqueSpeedCurve": "torque (torque-speed curve, at rest)",
    "CallableTorqueLimit": "torque (user function, at rest)",
    "joint_velocity": "joint velocity",
    "joint_acceleration": "joint acceleration",
    "kinetic_energy": "kinetic energy",
    "ee_speed": "tool speed",
    "velocity_curve": "velocity curve",
}

#: units of each kind's values
_UNITS = {"joint_velocity": "rad/s", "joint_acceleration": "rad/s²", "kinetic_energy": "J",
          "ee_speed": "m/s"}


def limit_entries(description: dict[str, Any], joints: list[str]) -> list[dict[str, Any]]:
    """The limits of ``Problem.describe()``, each as ``{"limit": user-facing name,
    ...values}``: per-joint ``min`` / ``max`` as ``{joint: value}``, scalars as given.
    No internal class name is kept (a torque limit of a class not known here is
    ``"torque (custom)"``)."""
    out = []
    for raw in [description["torque_limits"], *description["limits"]]:
        kind = str(raw.get("kind"))
        torque = raw is description["torque_limits"]
        name = LIMIT_NAMES.get(kind, "torque (custom)" if torque else kind.replace("_", " "))
        entry: dict[str, Any] = {"limit": name}
        if kind == "velocity_curve":
            entry["side"] = raw.get("side", "upper")
            entry["limit"] = "lower velocity curve" if entry["side"] == "lower" \
                else "velocity curve"
            if "table" in raw:
                entry["points"] = len(raw["table"])
        if kind == "ee_speed":
            entry["frame"] = raw.get("frame")
        for key in ("min", "max"):
            if key in raw:
                v = raw[key]
                entry[key] = dict(zip(joints, v)) if isinstance(v, list) and \
                    len(v) == len(joints) else v
        unit = "N·m" if torque else _UNITS.get(kind)
        if unit is not None:
            entry["unit"] = unit
        out.append(entry)
    return out


def _unenforced(problem: Any, limits: list[dict[str, Any]], joints: list[str]
                ) -> list[dict[str, Any]]:
    """The robot's own (URDF) joint velocity limits when the problem leaves them off."""
    import numpy as np

    v = np.asarray(problem.robot.velocity_limits, dtype=float)
    if any(e["limit"] == "joint velocity" for e in limits) or not np.isfinite(v).any():
        return []
    return [{"limit": "joint velocity", "max": dict(zip(joints, v.tolist())), "unit": "rad/s",
             "because": 'limits.joint_velocity = "none"'}]


def _values(entry: dict[str, Any]) -> str:
    """One line of a limit's values: per joint ``name [min, max]`` or ``≤ max``."""
    unit = f" {entry['unit']}" if "unit" in entry else ""
    lo, hi = entry.get("min"), entry.get("max")
    if isinstance(hi, dict):
        if isinstance(lo, dict):
            cells = [f"{j} [{lo[j]:g}, {hi[j]:g}]" for j in hi]
        else:
            cells = [f"{j} {hi[j]:g}" for j in hi]
        return ", ".join(cells) + unit
    parts = []
    if "frame" in entry:
        parts.append(f"frame {entry['frame']}")
    if hi is not None:
        parts.append(f"max {hi:g}{unit}")
    if "side" in entry:
        parts.append(f"{'ṡ ≥' if entry['side'] == 'lower' else 'ṡ ≤'} a curve"
                     + (f" of {entry['points']} points" if "points" in entry else ""))
    return ", ".join(parts) or "(no values)"


def run_check(spec: Any, as_json: bool, quiet: bool) -> int:
    """Build ``spec``, check its target and print the summary; returns 0."""
    from ..io.problem_file import build
    from ..io.results import json_safe

    built = build(spec)
    problem = built.problem
    c_l, c_u = problem.constraint_bounds([built.target.s])
    built.target.check_inside(problem)
    joints = list(problem.robot.joint_names)
    limits = limit_entries(problem.describe(), joints)
    off = _unenforced(problem, limits, joints)
    summary = {"file": spec.source, "valid": True, "understood": spec.echo(),
               "robot": problem.robot.name, "joints": joints, "limits": limits,
               "not_enforced": off,
               "velocity_limit_at_target": float(c_u[0]),
               "lower_limit_at_target": float(c_l[0])}
    pl = problem.robot.payload
    if pl is not None:
        summary["payload"] = pl.describe()
    if as_json:  # inf (no limit binds) is written as null
        print(json.dumps(json_safe(summary), indent=1, allow_nan=False))
    elif not quiet:
        print(f"{spec.source}: valid")
        print(f"  robot   {problem.robot.name} ({problem.robot.nv} joints: "
              f"{', '.join(joints)})")
        if pl is not None:
            print(f"  payload {pl.mass[0]:g}-{pl.mass[1]:g} kg at {pl.frame} (centre of mass "
                  f"{pl.com.tolist()} m): every limit held for every mass in the range")
        print(f"  path    {spec.path.kind}")
        print("  limits  (every one is enforced)")
        width = max(len(e["limit"]) for e in limits)
        for e in limits:
            print(f"    {e['limit']:<{width}}  {_values(e)}")
        for e in off:
            print(f"  not enforced: the robot's own {e['limit']} limits ({_values(e)}; "
                  f"{e['because']})")
        t = spec.target
        print(f"  target  s = {t.s}, sd in [{t.sd_min}, {t.sd_max}] "
              f"(X there: [{c_l[0]:.6g}, {c_u[0]:.6g}])")
        print(f"  solver  eps = {spec.solver.eps}")
        if spec.simulate.x0 is not None:
            print(f"  x0      {spec.simulate.x0}")
        if built.trajectory is not None:
            print(f"  traj    {describe_plan(built.trajectory)}")
    return 0


def describe_plan(plan: Any) -> str:
    """One line for a TrajectoryPlan: kind, duration, x0 and where it came from."""
    what = plan.kind + (f" ({plan.duration:g} s)" if plan.duration is not None else "")
    origin = "rest at s = 0, the default" if plan.x0_default else plan.x0_field
    return f"{what} from x0 = {plan.x0} ({origin}), exported every {plan.dt:g} s"
