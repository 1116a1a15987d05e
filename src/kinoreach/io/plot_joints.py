"""The joint-space figure: q, q̇, q̈ and the jerk of every joint over time, each against
the limits the problem enforces (red, dashed) and the robot's own limits it does not
(grey, dotted), one row per joint. The data step (:func:`joint_histories_data`) needs
no matplotlib; :func:`draw_joint_histories` draws it."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .._util.polyline import decimate
from .joint_limits import joint_limit_table

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: samples of a PathTrajectory drawn
SAMPLES = 2000
#: pixel columns of one Axes (polylines are decimated to about four points a column)
COLUMNS = 300

_COLUMNS = (("q", "q", "rad"), ("qd", r"$\dot q$", "rad/s"), ("qdd", r"$\ddot q$", "rad/s²"),
            ("jerk", r"$\dddot q$", "rad/s³"))


def joint_histories_data(trajectory: Any, title: str | None = None) -> dict[str, Any]:
    """The series and limits :func:`draw_joint_histories` draws, for a
    :class:`~kinoreach.PathTrajectory` (sampled at :data:`SAMPLES` times) or a
    :class:`~kinoreach.ClosedLoopTrajectory` (its own samples)."""
    problem = trajectory.problem
    if hasattr(trajectory, "sample"):
        smp = trajectory.sample(trajectory.duration / SAMPLES)
        t, q, qd, qdd = smp["t"], smp["q"], smp["qd"], smp["qdd"]
        title = title or f"joints: trajectory of {trajectory.duration:.3f} s"
    else:
        t, q, qd, qdd = trajectory.t, trajectory.q, trajectory.dq, trajectory.ddq
        title = title or f"joints: closed loop, {trajectory.status} after {trajectory.t_final:.3f} s"
    dt = np.diff(t)
    ok = dt > 0
    jerk = np.diff(qdd, axis=0)[ok] / dt[ok, None]
    t_mid = (0.5 * (t[1:] + t[:-1]))[ok]
    lim = joint_limit_table(problem)
    inf = np.full(q.shape[1], np.inf)
    bounds = {"q": lim.position, "qd": (-lim.velocity, lim.velocity),
              "qdd": lim.acceleration, "jerk": (-inf, inf)}
    unenforced = lim.unenforced_velocity
    return {"t": t, "t_mid": t_mid, "series": {"q": q, "qd": qd, "qdd": qdd, "jerk": jerk},
            "bounds": bounds, "robot_velocity": unenforced, "names": lim.names,
            "peak_jerk": np.abs(jerk).max(axis=0) if jerk.size else np.zeros(q.shape[1]),
            "title": title}


def draw_joint_histories(d: dict[str, Any], dpi: float | None = None) -> Figure:
    """The figure of :func:`joint_histories_data`'s ``d``."""
    from matplotlib.figure import Figure


    names = d["names"]
    nv = len(names)
    height = 0.9 + 1.35 * nv
    fig = Figure(figsize=(13, height), dpi=dpi)
    fig.subplots_adjust(left=0.07, right=0.99, bottom=0.5 / height, top=1 - 0.55 / height,
                        hspace=0.15, wspace=0.32)
    axes = np.atleast_2d(fig.subplots(nv, 4, sharex=True))
    for c, (key, symbol, unit) in enumerate(_COLUMNS):
        t = d["t_mid"] if key == "jerk" else d["t"]
        y = d["series"][key]
        lo, hi = d["bounds"][key]
        for j in range(nv):
            ax = axes[j, c]
            ax.plot(*decimate(t, y[:, j], COLUMNS), color="k", lw=1.0)
            shown = [y[:, j]]
            for b in (lo[j], hi[j]):
                if np.isfinite(b):
                    ax.axhline(b, color="#d62728", lw=0.9, ls="--")
                    shown.append(np.array([b]))
            if key == "qd" and np.isfinite(d["robot_velocity"][j]):
                v = d["robot_velocity"][j]
                for b in (-v, v):
                    ax.axhline(b, color="0.5", lw=0.9, ls=":")
            values = np.concatenate([np.ravel(v) for v in shown])
            values = values[np.isfinite(values)]
            if values.size:  # limits in view, with a margin; a flat line gets some height
                span = max(float(np.ptp(values)), 1e-9, 1e-6 * float(np.abs(values).max()))
                ax.set_ylim(values.min() - 0.08 * span, values.max() + 0.08 * span)
            ax.grid(alpha=0.25)
            ax.tick_params(labelsize=7)
            if j == 0:
                ax.set_title(f"{symbol} ({unit})", fontsize=9)
            if c == 0:
                ax.set_ylabel(names[j], fontsize=8)
            if key == "jerk":
                ax.text(0.98, 0.92, f"peak {d['peak_jerk'][j]:.3g}", transform=ax.transAxes,
                        ha="right", va="top", fontsize=7,
                        bbox={"boxstyle": "round", "fc": "white", "ec": "0.8", "alpha": 0.8})
    for ax in axes[-1]:
        ax.set_xlabel("time t (s)", fontsize=8)
    key = "red dashed: the enforced limits"
    if np.isfinite(d["robot_velocity"]).any():
        key += "; grey dotted: the robot's velocity limits, not enforced"
    fig.suptitle(f"{d['title']}  ({key})", fontsize=10)
    return fig
