"""Figures: the phase plane (the paper's Fig. 5), the Fig. 1 triptych and the time
histories of a trajectory. Every function returns a :class:`matplotlib.figure.Figure`
and never calls ``show``; the caller saves or displays it.

Each figure is made in two steps: what it shows is computed from the set and the
trajectories (``*_data``: NumPy arrays, numbers and strings, no matplotlib), then
drawn from that alone (``draw_figure``). matplotlib is imported by the drawing
only, so the command line can draw its figures in a process of its own
(:mod:`kinoreach.io.export`), one that imported matplotlib while this one computed.

A trajectory to draw is a :class:`~kinoreach.PathTrajectory` (the fastest, one of a
given duration, or a closed-loop run through
:meth:`~kinoreach.ClosedLoopTrajectory.path_trajectory`) or a
:class:`~kinoreach.ClosedLoopTrajectory`, drawn from its own samples (with the λ its
controller applied).
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from .._util.polyline import decimate
from ..model.robot import configuration
from ..motion.path_trajectory import PathTrajectory
from .plot_joints import draw_joint_histories, joint_histories_data

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..motion.closed_loop import ClosedLoopTrajectory
    from ..reachavoid import ReachAvoidSet

    AnyTrajectory = PathTrajectory | ClosedLoopTrajectory

#: samples of a PathTrajectory drawn in the time histories
HISTORY_SAMPLES = 2000

COLORS = {"X": "#2a7d2e", "set": "#f2c230", "target": "#d62728", "traj": "#7b3fa0",
          "in": "#2ca02c", "out": "#d62728", "natural": "#1f77b4"}
EXTRA_COLORS = ["#ff7f0e", "#e377c2", "#8c564b", "#17becf"]


def phase_plane(ras: ReachAvoidSet, trajectory: AnyTrajectory | None = None,
                ax=None, n: int = 1500, label: str | None = None,
                others: dict[str, AnyTrajectory] | None = None,
                dpi: float | None = None) -> Figure:
    """Phase plane (s, ṡ): boundary of X, R_ε filled, X_T, I_in / I_out stretches
    and, if given, the trajectory (legend ``label``; default "closed loop" for a
    closed-loop run, else "trajectory") and its start x0; ``others`` are more
    trajectories drawn dashed, by legend label (e.g. the demo's fastest). ``dpi``:
    the figure's, when it makes its own (its layout is measured at that dpi, so a PNG
    saved at the same dpi reuses the measured text)."""
    data = phase_plane_data(ras, trajectory, n=n, label=label, others=others)
    if ax is None:
        return draw_figure("phase_plane", data, dpi)
    _draw_phase_plane(ax, data)
    return ax.figure


def phase_plane_data(ras: ReachAvoidSet, trajectory: AnyTrajectory | None = None,
                     n: int = 1500, label: str | None = None,
                     others: dict[str, AnyTrajectory] | None = None,
                     polylines: dict[str, np.ndarray] | None = None) -> dict[str, Any]:
    """What :func:`phase_plane` draws (``polylines``: ``ras.polylines()`` when the
    caller has it already)."""
    target = ras.target
    s, c_l, c_u, poly, curves, (segments, kinds) = _set_curves(ras, n, polylines)
    cap = _upper_cap(c_u, poly, target, trajectory)
    c_u_plot = np.where(np.isfinite(c_u), c_u, cap)
    poly = {"s": poly["s"], "upper": np.minimum(poly["upper"], cap),
            "lower": np.minimum(poly["lower"], cap)}
    if trajectory is not None and label is None:
        label = "trajectory" if isinstance(trajectory, PathTrajectory) else "closed loop"
    states = [_states(x) for x in (trajectory, *(others or {}).values()) if x is not None]
    return {"ylim": _y_top(c_u_plot, poly, target, states),
            "s": s, "c_l": c_l, "c_u": c_u, "c_u_plot": c_u_plot, "cap": cap, "poly": poly,
            "curves": curves, "segments": segments, "kinds": kinds,
            "target": (target.s, target.sd_min, target.sd_max),
            "x_a": ras.x_a, "x_d": ras.x_d,
            "trajectory": None if trajectory is None else _states(trajectory), "label": label,
            "others": [(name, _states(other)) for name, other in (others or {}).items()],
            "title": f"{ras.problem.robot.name}{_payload_note(ras.problem.robot.payload)}: "
                     f"reach-avoid set, ε = {ras.eps:g}"}


def _payload_note(payload: Any) -> str:
    """`` (any payload of 0-5 kg at tool0)`` for a payload mass range, else ``""``."""
    if payload is None:
        return ""
    return f" (any payload of {payload.mass[0]:g}-{payload.mass[1]:g} kg at {payload.frame})"


def _draw_phase_plane(ax, d: dict[str, Any]) -> None:
    from matplotlib.collections import LineCollection

    s, c_l, c_u, c_u_plot, cap, poly = d["s"], d["c_l"], d["c_u"], d["c_u_plot"], d["cap"], \
        d["poly"]
    curves, segments, kinds = d["curves"], d["segments"], d["kinds"]
    target_s, target_lo, target_hi = d["target"]
    ax.fill_between(s, c_l, c_u_plot, color=COLORS["X"], alpha=0.08, lw=0)
    top = d["ylim"]
    if len(curves) > 1:
        for k, (name, curve) in enumerate(curves.items()):
            color = COLORS["natural"] if name == "torque" else \
                EXTRA_COLORS[(k - 1) % len(EXTRA_COLORS)]
            label = "torque limit" if name == "torque" else name.replace("_", " ")
            shown = np.where(curve <= top, curve, np.nan)  # spikes end at the top
            if not np.isfinite(shown).any():
                label += " (above the plot)"
            ax.plot(s, shown, color=color, lw=1.0, ls=":", label=label)
    ax.plot(s, c_u_plot, color=COLORS["X"], lw=1.4, label=r"bd $\mathcal{X}$: $C_u(s)$")
    ax.plot(s, c_l, color=COLORS["X"], lw=1.0, ls="--", label=r"$C_l(s)$")
    if not np.all(np.isfinite(c_u)):
        where = "on the whole path" if not np.any(np.isfinite(c_u)) else "in places"
        ax.text(0.5, 0.97, rf"$C_u(s) = \infty$ {where} (unbounded $\dot s$); drawn at "
                f"{cap:.3g}", transform=ax.transAxes, ha="center", va="top", fontsize=8,
                bbox={"boxstyle": "round", "fc": "white", "ec": "0.7", "alpha": 0.9})
    ax.fill_between(poly["s"], poly["lower"], poly["upper"], color=COLORS["set"], alpha=0.55,
                    lw=0, label=r"$\mathcal{R}_\varepsilon(\mathcal{X}_T)$")
    ax.plot(poly["s"], poly["upper"], color="#b8860b", lw=1.0)
    ax.plot(poly["s"], poly["lower"], color="#b8860b", lw=1.0)
    if segments:  # one artist: each stretch a path of its own, blended as separate lines
        ax.add_collection(LineCollection(segments, colors=[COLORS[k] for k in kinds],
                                         linewidths=3.5, alpha=0.45, capstyle="butt",
                                         joinstyle="round"))
    ax.plot([], [], color=COLORS["in"], lw=3.5, alpha=0.45, label=r"$\mathcal{I}_{in}$")
    ax.plot([], [], color=COLORS["out"], lw=3.5, alpha=0.45, label=r"$\mathcal{I}_{out}$")
    ax.plot([target_s, target_s], [target_lo, target_hi], color=COLORS["target"],
            lw=3.5, label=r"$\mathcal{X}_T$")
    ax.plot(*d["x_a"], "v", color="k", ms=6)
    ax.annotate(r"$x_a$", d["x_a"], textcoords="offset points", xytext=_label_offset(d["x_a"], top))
    ax.plot(*d["x_d"], "^", color="k", ms=6)
    ax.annotate(r"$x_d$", d["x_d"], textcoords="offset points", xytext=_label_offset(d["x_d"], top))
    if d["trajectory"] is not None:
        ts, tsd = d["trajectory"]
        ax.plot(ts, tsd, color=COLORS["traj"], lw=1.8, label=d["label"])
        ax.plot(ts[0], tsd[0], "o", color=COLORS["traj"], ms=6)
        ax.annotate(r"$x_0$", (ts[0], tsd[0]), textcoords="offset points",
                    xytext=_label_offset((ts[0], tsd[0]), top, left=True))
    for k, (name, states) in enumerate(d["others"]):
        ax.plot(*states, color=EXTRA_COLORS[k % len(EXTRA_COLORS)], lw=1.4, ls="--",
                label=name)
    ax.set_xlim(0.0, 1.0)
    ax.set_ylim(0.0, top)
    if top < 1.08 * float(np.max(c_u_plot)):
        ax.text(0.99, 0.98, f"$C_u$ rises to {float(np.max(c_u_plot)):.3g} (above the plot)",
                transform=ax.transAxes, ha="right", va="top", fontsize=8,
                bbox={"boxstyle": "round", "fc": "white", "ec": "0.7", "alpha": 0.9})
    ax.set_xlabel(r"path coordinate $s$ (–)")
    ax.set_ylabel(r"path velocity $\dot s$ (1/s)")
    ax.set_title(d["title"])
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    ax.grid(alpha=0.25)


def _label_offset(point: tuple[float, float], top: float, left: bool = False
                  ) -> tuple[float, float]:
    """Where a point's label goes (points): above and beside it, but inside the Axes
    where the point lies on or next to an edge (x_a on ṡ = 0, a start at s = 0)."""
    x, y = point
    dx = -14.0 if left and x > 0.03 else 5.0
    if x > 0.95:
        dx = -16.0
    dy = 6.0 if y < 0.93 * top else -14.0
    return dx, dy


#: the curves of the last set drawn (a weak reference to it, n, the curves): the
#: triptych draws the phase plane's set again
_LAST_CURVES: list[tuple[weakref.ref, int, tuple]] = []


def _set_curves(ras: ReachAvoidSet, n: int, polylines: dict[str, np.ndarray] | None = None
                ) -> tuple:
    """What the phase plane draws of a set, computed once per set: s (n points),
    C_l(s), C_u(s), the set's polylines (``polylines`` if given), the limit curves and
    the interval stretches (:func:`_interval_segments`)."""
    if _LAST_CURVES and _LAST_CURVES[0][0]() is ras and _LAST_CURVES[0][1] == n:
        return _LAST_CURVES[0][2]
    problem = ras.problem
    s = np.linspace(0.0, 1.0, n)
    c_l, c_u = problem.constraint_bounds(s)
    curves = (s, c_l, c_u, ras.polylines() if polylines is None else polylines,
              problem.limit_curves(s), _interval_segments(ras, n))
    _LAST_CURVES[:] = [(weakref.ref(ras), n, curves)]
    return curves


def _interval_segments(ras: ReachAvoidSet, n: int) -> tuple[list[np.ndarray], list[str]]:
    """The I_in and I_out stretches of bd X in order, as (m, 2) polylines of (s, C(s))
    at about ``n`` points per unit s (at least 2 per stretch), and their kinds
    (``"in"``, ``"out"``): one boundary evaluation per side."""
    segments: list[np.ndarray] = []
    kinds: list[str] = []
    for side, ivs in ras.intervals.items():
        if not ivs:
            continue
        grids = [np.linspace(iv.s_lo, iv.s_hi, max(int((iv.s_hi - iv.s_lo) * n), 2))
                 for iv in ivs]
        sq = ras.problem.boundary_sq(side, np.concatenate(grids))  # type: ignore[arg-type]
        ends = np.cumsum([g.size for g in grids])[:-1]
        for iv, ss, yy in zip(ivs, grids, np.split(np.sqrt(np.maximum(sq, 0.0)), ends)):
            segments.append(np.column_stack([ss, yy]))
            kinds.append(iv.kind)
    return segments, kinds


#: where C_u is infinite the phase plane draws it at this multiple of the largest
#: finite value in the figure (C_u elsewhere, else the set, target and trajectory)
UNBOUNDED_CAP = 1.2


#: the phase plane's height is at most this multiple of what it is about (the set, the
#: target, the trajectories): next to a zero of C(s) C_u spikes to far above it
FOCUS_HEIGHT = 3.0


def _y_top(c_u_plot: np.ndarray, poly: dict[str, np.ndarray], target,
           states: list[tuple[np.ndarray, np.ndarray]]) -> float:
    """The top of the phase plane: 1.08 C_u's peak, or FOCUS_HEIGHT times the highest
    point of the set, the target and the trajectories where C_u rises far above it."""
    focus = [np.ravel(poly["upper"]), np.array([target.sd_max]),
             *(np.ravel(sd) for _, sd in states)]
    values = np.concatenate(focus)
    values = values[np.isfinite(values)]
    peak = float(np.nanmax(c_u_plot))
    high = float(values.max()) if values.size else 0.0
    return 1.08 * (min(peak, FOCUS_HEIGHT * high) if high > 0 else peak)


def _states(trajectory: AnyTrajectory) -> tuple[np.ndarray, np.ndarray]:
    """(s, ṡ) to draw: a closed-loop run's samples, a PathTrajectory's nodes."""
    if isinstance(trajectory, PathTrajectory):
        return trajectory.s_nodes, trajectory.sd_nodes
    return trajectory.s, trajectory.sd


def _upper_cap(c_u: np.ndarray, poly: dict[str, np.ndarray], target,
               trajectory: AnyTrajectory | None) -> float:
    """A finite height standing for C_u = ∞ in the phase plane (always > 0)."""
    finite = c_u[np.isfinite(c_u)]
    if finite.size:
        return float(UNBOUNDED_CAP * finite.max())
    values = [poly["upper"], poly["lower"], np.array([target.sd_max, target.sd_min])]
    if trajectory is not None:
        values.append(np.asarray(_states(trajectory)[1]))
    allv = np.concatenate([np.ravel(v) for v in values])
    allv = allv[np.isfinite(allv)]
    top = float(allv.max()) if allv.size else 0.0
    return UNBOUNDED_CAP * top if top > 0 else 1.0


def _frame_positions(model: pin.Model, q: np.ndarray, data: pin.Data | None = None
                     ) -> np.ndarray:
    """World positions of the joint origins and the last frame for one configuration
    (``data``: the model's, overwritten; a new one if None)."""
    data = model.createData() if data is None else data
    pin.framesForwardKinematics(model, data, configuration(model, q))
    pts = [np.zeros(3)] + [data.oMi[j].translation.copy() for j in range(1, model.njoints)]
    pts.append(data.oMf[model.nframes - 1].translation.copy())
    return np.array(pts)


def workspace(ras: ReachAvoidSet, ax=None, n_poses: int = 7, dpi: float | None = None
              ) -> Figure:
    """The arm along the path: stick figures from Pinocchio's joint placements and
    the end-effector trace (planar for a 2-joint arm, 3-D otherwise)."""
    data = workspace_data(ras, n_poses)
    if ax is None:
        return draw_figure("workspace", data, dpi)
    _draw_workspace(ax, data)
    return ax.figure


def workspace_data(ras: ReachAvoidSet, n_poses: int = 7) -> dict[str, Any]:
    """What :func:`workspace` draws: the end-effector trace and ``n_poses`` poses."""
    problem = ras.problem
    model = problem.robot.model
    s = np.linspace(0, 1, 200)
    q = problem.path.q(s)
    data = model.createData()
    trace = np.array([_frame_positions(model, qk, data)[-1] for qk in q])
    poses = [(_frame_positions(model, problem.path.q([sk])[0], data),
              0.25 + 0.6 * k / max(n_poses - 1, 1))
             for k, sk in enumerate(np.linspace(0, 1, n_poses))]
    return {"planar": model.nv == 2, "trace": trace, "poses": poses}


def _draw_workspace(ax, d: dict[str, Any]) -> None:
    planar, trace = d["planar"], d["trace"]
    for pts, shade in d["poses"]:
        if planar:
            ax.plot(pts[:, 0], pts[:, 1], "-o", color=str(1 - shade), lw=2.5, ms=3)
        else:
            ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], "-o", color=str(1 - shade), lw=2, ms=2)
    if planar:
        ax.plot(trace[:, 0], trace[:, 1], color=COLORS["traj"], lw=1.5, label="end effector")
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    else:
        ax.plot(trace[:, 0], trace[:, 1], trace[:, 2], color=COLORS["traj"], lw=1.5,
                label="end effector")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
    ax.set_title("(a) workspace")
    ax.legend(loc="best", fontsize=8)


def joint_path(ras: ReachAvoidSet, ax=None, dpi: float | None = None) -> Figure:
    """The joint-space path q(s) (for 2 joints: q2 against q1, as in Fig. 1b)."""
    data = joint_path_data(ras)
    if ax is None:
        return draw_figure("joint_path", data, dpi)
    _draw_joint_path(ax, data)
    return ax.figure


def joint_path_data(ras: ReachAvoidSet) -> dict[str, Any]:
    """What :func:`joint_path` draws: q(s) at 300 points and the joint names."""
    s = np.linspace(0, 1, 300)
    return {"s": s, "q": ras.problem.path.q(s), "names": ras.problem.robot.joint_names}


def _draw_joint_path(ax, d: dict[str, Any]) -> None:
    s, q = d["s"], d["q"]
    if q.shape[1] == 2:
        ax.plot(q[:, 0], q[:, 1], color=COLORS["traj"])
        ax.plot(*q[0], "o", color="k")
        ax.set_xlabel(r"$q_1$ (rad)")
        ax.set_ylabel(r"$q_2$ (rad)")
    else:
        for j in range(q.shape[1]):
            ax.plot(s, q[:, j], label=d["names"][j])
        ax.set_xlabel(r"$s$ (–)")
        ax.set_ylabel(r"$q_i(s)$ (rad)")
        ax.legend(fontsize=7)
    ax.set_title("(b) joint-space path")
    ax.grid(alpha=0.25)


def triptych(ras: ReachAvoidSet, trajectory: AnyTrajectory | None = None,
             label: str | None = None, others: dict[str, AnyTrajectory] | None = None,
             dpi: float | None = None) -> Figure:
    """The paper's Fig. 1: (a) workspace, (b) joint path, (c) phase plane."""
    return draw_figure("triptych", triptych_data(ras, trajectory, label=label, others=others),
                       dpi)


def triptych_data(ras: ReachAvoidSet, trajectory: AnyTrajectory | None = None,
                  label: str | None = None, others: dict[str, AnyTrajectory] | None = None,
                  phase: dict[str, Any] | None = None) -> dict[str, Any]:
    """What :func:`triptych` draws (``phase``: its phase plane's
    :func:`phase_plane_data`, when the caller has it already)."""
    return {"workspace": workspace_data(ras), "joint_path": joint_path_data(ras),
            "phase_plane": phase if phase is not None else
            phase_plane_data(ras, trajectory, label=label, others=others)}


def _triptych_figure(d: dict[str, Any], dpi: float | None) -> Figure:
    fig = _figure((18, 5), dpi)
    planar = d["workspace"]["planar"]
    panels = [fig.add_subplot(1, 3, 1, projection=None if planar else "3d"),
              fig.add_subplot(1, 3, 2), fig.add_subplot(1, 3, 3)]
    _draw_workspace(panels[0], d["workspace"])
    _draw_joint_path(panels[1], d["joint_path"])
    _draw_phase_plane(panels[2], d["phase_plane"])
    panels[2].set_title("(c) phase plane")
    _lay_out_row(fig, panels)
    return fig


def _one_panel(size: tuple[float, float], draw: Callable[[Any, dict[str, Any]], None],
               projection: Callable[[dict[str, Any]], str | None] = lambda d: None
               ) -> Callable[[dict[str, Any], float | None], Figure]:
    """A figure of one Axes drawn by ``draw(ax, data)`` and laid out by
    :func:`_lay_out_row`."""
    def make(d: dict[str, Any], dpi: float | None) -> Figure:
        fig = _figure(size, dpi)
        ax = fig.add_subplot(projection=projection(d))
        draw(ax, d)
        _lay_out_row(fig, [ax])
        return fig
    return make


#: figure kind -> the function drawing it from its data, with a dpi
_MAKERS: dict[str, Callable[[dict[str, Any], float | None], Figure]] = {
    "phase_plane": _one_panel((9.5, 5), _draw_phase_plane),
    "workspace": _one_panel((5, 5), _draw_workspace,
                            lambda d: None if d["planar"] else "3d"),
    "joint_path": _one_panel((5, 4), _draw_joint_path),
    "triptych": _triptych_figure,
    "time_histories": lambda d, dpi: _histories(d["h"], d["names"], d["title"]),
    "joints": draw_joint_histories,
}


def draw_figure(kind: str, data: dict[str, Any], dpi: float | None = None) -> Figure:
    """The Figure of ``kind`` (``"phase_plane"``, ``"workspace"``, ``"joint_path"``,
    ``"triptych"``, ``"time_histories"``, ``"joints"``) from its ``*_data``; ``dpi`` the figure's
    (the time histories keep matplotlib's default)."""
    return _MAKERS[kind](data, dpi)


def load_matplotlib(three_d: bool = True) -> None:
    """Import what :func:`draw_figure` uses (``three_d``: also the 3-D Axes of a
    non-planar workspace), ahead of drawing."""
    import importlib

    for name in ("matplotlib.backends.backend_agg", "matplotlib.collections",
                 "matplotlib.figure", *(("mpl_toolkits.mplot3d",) if three_d else ())):
        importlib.import_module(name)


#: space (inches) kept around each Axes' tight bounding box by :func:`_lay_out_row`
#: (constrained layout's default w_pad / h_pad: 3 pt)
LAYOUT_PAD = 3 / 72


def _figure(size: tuple[float, float], dpi: float | None) -> Figure:
    """A Figure with an Agg canvas of its own (for :func:`_lay_out_row`'s measuring)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _lay_out_row(fig: Figure, axes: list) -> None:
    """Place ``axes`` side by side, equally wide, so that their tight bounding boxes
    (tick labels, axis labels, titles, legends outside the Axes) fill ``fig`` with
    :data:`LAYOUT_PAD` around each.

    One measuring pass with the figure's own Agg renderer at the figure's dpi: the
    text extents and math layouts it caches are the ones the PNG's draw then uses.
    A layout engine instead makes every ``savefig`` draw the whole figure twice
    (once to lay it out, with rendering off) and constrained layout measures twice
    more; that cost half of writing the figures. The layout is fixed here: text
    added afterwards is not accounted for, and a PNG saved at another dpi keeps the
    same proportions.
    """
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    width_in, height_in = fig.get_size_inches()
    dpi = fig.dpi
    margins = []
    for ax in axes:
        box = ax.get_window_extent(renderer)
        tight = ax.get_tightbbox(renderer, for_layout_only=True)
        margins.append([max(v / dpi, 0.0) for v in (box.x0 - tight.x0, tight.x1 - box.x1,
                                                      box.y0 - tight.y0, tight.y1 - box.y1)])
    bottom = max(m[2] for m in margins) + LAYOUT_PAD
    top = max(m[3] for m in margins) + LAYOUT_PAD
    free = width_in - sum(m[0] + m[1] for m in margins) - 2 * LAYOUT_PAD * len(axes)
    w = max(free / len(axes), 0.1 * width_in / len(axes))
    h = max(height_in - bottom - top, 0.1 * height_in)
    x = 0.0
    for ax, (left, right, _, _) in zip(axes, margins):
        x += LAYOUT_PAD + left
        ax.set_position([x / width_in, bottom / height_in, w / width_in, h / height_in])
        x += w + right + LAYOUT_PAD


def joint_histories(trajectory: AnyTrajectory, title: str | None = None) -> Figure:
    """q, q̇, q̈ and the jerk of every joint over time against their limits
    (:mod:`kinoreach.io.plot_joints`)."""
    return draw_figure("joints", joint_histories_data(trajectory, title))


def time_histories(trajectory: AnyTrajectory, title: str | None = None) -> Figure:
    """s, ṡ, s̈, λ and every joint torque against its limits over time.

    A :class:`~kinoreach.PathTrajectory` is sampled at :data:`HISTORY_SAMPLES` times
    (λ is its actuation level (s̈ − D)/(A − D), see :meth:`PathTrajectory.sample`); a
    :class:`~kinoreach.ClosedLoopTrajectory` is drawn from its samples with the λ of
    its controller. ``title`` defaults to the duration (and a run's status).
    """
    return draw_figure("time_histories", time_histories_data(trajectory, title))


#: the series :func:`time_histories` draws
_HISTORY_KEYS = ("t", "s", "sd", "sdd", "lam", "tau", "tau_min", "tau_max")


def time_histories_data(trajectory: AnyTrajectory, title: str | None = None
                        ) -> dict[str, Any]:
    """What :func:`time_histories` draws: the series, the joint names, the title."""
    if isinstance(trajectory, PathTrajectory):
        smp = trajectory.sample(trajectory.duration / HISTORY_SAMPLES)
        problem = trajectory.problem
        tau_min, tau_max = problem.torque.bounds(smp["q"], smp["qd"])
        shape = smp["tau"].shape
        h = {**smp, "tau_min": np.broadcast_to(np.asarray(tau_min, float), shape),
             "tau_max": np.broadcast_to(np.asarray(tau_max, float), shape)}
        title = title or f"trajectory: {trajectory.duration:.3f} s"
    else:
        h = {"t": trajectory.t, "s": trajectory.s, "sd": trajectory.sd, "sdd": trajectory.sdd,
             "lam": trajectory.lam, "tau": trajectory.tau, "tau_min": trajectory.tau_min,
             "tau_max": trajectory.tau_max}
        title = title or f"closed loop: {trajectory.status} after {trajectory.t_final:.3f} s"
    return {"h": {k: h[k] for k in _HISTORY_KEYS}, "names": trajectory.joint_names,
            "title": title}


#: pixel columns an Axes of the time histories spans (10 in wide at 100 dpi, two
#: columns of Axes): polylines are decimated to this many columns
HISTORY_COLUMNS = 500


def _histories(h: dict[str, np.ndarray], names: tuple[str, ...], title: str) -> Figure:
    nv = h["tau"].shape[1]
    rows = 2 + int(np.ceil(nv / 2))
    height = 1.9 * rows
    # a fixed grid, not the constrained layout: with 10 Axes the layout engine's
    # passes cost half the figure's rendering time (margins in inches: y labels and
    # tick labels up to 6 characters, the title, the time labels)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, height))
    fig.subplots_adjust(left=0.09, right=0.985, bottom=0.55 / height, top=1 - 0.45 / height,
                        hspace=0.12, wspace=0.25)
    axes = fig.subplots(rows, 2, sharex=True)
    t = h["t"]

    def line(ax, y, **kw) -> None:
        ax.plot(*decimate(t, y, HISTORY_COLUMNS), **kw)
    series = [(h["s"], r"$s$ (–)"), (h["sd"], r"$\dot s$ (1/s)"),
              (h["sdd"], r"$\ddot s$ (1/s²)"), (h["lam"], r"$\lambda$ (–)")]
    flat = axes.ravel()
    for ax, (y, label) in zip(flat[:4], series):
        line(ax, y, color=COLORS["traj"])
        ax.set_ylabel(label)
        ax.grid(alpha=0.25)
    flat[3].set_ylim(-0.05, 1.05)
    names = names or tuple(f"joint {j}" for j in range(nv))
    for j in range(nv):
        ax = flat[4 + j]
        line(ax, h["tau"][:, j], color="k", lw=1.2)
        line(ax, h["tau_max"][:, j], color=COLORS["out"], lw=0.9, ls="--")
        line(ax, h["tau_min"][:, j], color=COLORS["out"], lw=0.9, ls="--")
        ax.set_ylabel(f"τ {names[j]} (N·m)", fontsize=8)
        ax.grid(alpha=0.25)
    for ax in flat[4 + nv:]:
        ax.set_visible(False)
    last = 4 + nv - 1
    for ax in (flat[last], flat[last - 1]):
        ax.set_xlabel("time t (s)")
        ax.tick_params(labelbottom=True)
    fig.suptitle(title)
    return fig
