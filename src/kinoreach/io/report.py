"""``report.html``: one self-contained page (plotly, its script inlined: it opens with
no network) with the phase plane — X, R_ε, the target, the I_in / I_out stretches and
the trajectories, values on hover — and each joint's q, q̇, q̈ against its limits.

It draws the same data as the PNG figures (:func:`kinoreach.io.plot.phase_plane_data`,
:func:`kinoreach.io.plot_joints.joint_histories_data`), so the two never disagree.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .plot import phase_plane_data
from .plot_joints import joint_histories_data

#: colours of the PNG figures, for the same things
_C = {"X": "#2a7d2e", "set": "rgba(242, 194, 48, 0.55)", "target": "#d62728",
      "traj": "#7b3fa0", "in": "#2ca02c", "out": "#d62728"}
_EXTRA = ["#ff7f0e", "#e377c2", "#8c564b", "#17becf"]
_JOINT_KEYS = (("q", "q (rad)"), ("qd", "q̇ (rad/s)"), ("qdd", "q̈ (rad/s²)"))


def _finite(y: np.ndarray) -> list[float | None]:
    """Values for JSON: None (a gap in the line) where not finite."""
    return [float(v) if np.isfinite(v) else None for v in np.asarray(y, dtype=float)]


def _phase_traces(d: dict[str, Any]) -> list[Any]:
    import plotly.graph_objects as go

    hover = "s = %{x:.6f}<br>ṡ = %{y:.6f}<extra>%{fullData.name}</extra>"
    poly = d["poly"]
    traces = [
        go.Scatter(x=d["s"], y=_finite(d["c_u_plot"]), name="C_u (bd X)", mode="lines",
                   line={"color": _C["X"], "width": 1.6}, hovertemplate=hover),
        go.Scatter(x=d["s"], y=_finite(d["c_l"]), name="C_l", mode="lines",
                   line={"color": _C["X"], "width": 1.0, "dash": "dash"}, hovertemplate=hover),
        go.Scatter(x=poly["s"], y=_finite(poly["lower"]), name="Z_l", mode="lines",
                   line={"color": "#b8860b", "width": 1.0}, hovertemplate=hover),
        go.Scatter(x=poly["s"], y=_finite(poly["upper"]), name="R_ε (Z_l to Z_u)",
                   mode="lines", fill="tonexty", fillcolor=_C["set"],
                   line={"color": "#b8860b", "width": 1.0}, hovertemplate=hover),
    ]
    for kind in ("in", "out"):
        xs: list[float | None] = []
        ys: list[float | None] = []
        for seg, k in zip(d["segments"], d["kinds"]):
            if k == kind:
                xs += [*seg[:, 0].tolist(), None]
                ys += [*_finite(seg[:, 1]), None]
        if xs:
            traces.append(go.Scatter(x=xs, y=ys, name=f"I_{kind}", mode="lines",
                                     line={"color": _C[kind], "width": 6}, opacity=0.45,
                                     hovertemplate=hover))
    ts, lo, hi = d["target"]
    traces.append(go.Scatter(x=[ts, ts], y=[lo, hi], name="X_T (target)", mode="lines+markers",
                             line={"color": _C["target"], "width": 5}, hovertemplate=hover))
    traces.append(go.Scatter(x=[d["x_a"][0], d["x_d"][0]], y=[d["x_a"][1], d["x_d"][1]],
                             name="x_a, x_d", mode="markers+text", text=["x_a", "x_d"],
                             textposition="top right", marker={"color": "black", "size": 8},
                             hovertemplate=hover))
    if d["trajectory"] is not None:
        s, sd = d["trajectory"]
        traces.append(go.Scatter(x=s, y=_finite(sd), name=d["label"], mode="lines",
                                 line={"color": _C["traj"], "width": 2.2}, hovertemplate=hover))
    for k, (name, (s, sd)) in enumerate(d["others"]):
        traces.append(go.Scatter(x=s, y=_finite(sd), name=name, mode="lines",
                                 line={"color": _EXTRA[k % len(_EXTRA)], "width": 1.8,
                                       "dash": "dash"}, hovertemplate=hover))
    return traces


def _joint_figure(j: dict[str, Any]) -> Any:
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    names = j["names"]
    fig = make_subplots(rows=len(_JOINT_KEYS), cols=1, shared_xaxes=True,
                        subplot_titles=[label for _, label in _JOINT_KEYS],
                        vertical_spacing=0.06)
    palette = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
               "#7f7f7f", "#bcbd22", "#17becf"]
    for r, (key, _) in enumerate(_JOINT_KEYS, start=1):
        y = j["series"][key]
        lo, hi = j["bounds"][key]
        for i, name in enumerate(names):
            color = palette[i % len(palette)]
            fig.add_trace(go.Scatter(
                x=j["t"], y=_finite(y[:, i]), name=name, legendgroup=name, showlegend=r == 1,
                mode="lines", line={"color": color, "width": 1.4},
                hovertemplate=f"{name}<br>t = %{{x:.4f}} s<br>%{{y:.5g}}<extra></extra>"),
                row=r, col=1)
            for b in (lo[i], hi[i]):
                if np.isfinite(b):
                    fig.add_trace(go.Scatter(
                        x=[j["t"][0], j["t"][-1]], y=[b, b], legendgroup=name, showlegend=False,
                        mode="lines", line={"color": color, "width": 1, "dash": "dash"},
                        hovertemplate=f"{name} limit %{{y:.5g}}<extra></extra>"), row=r, col=1)
    fig.update_xaxes(title_text="time t (s)", row=len(_JOINT_KEYS), col=1)
    fig.update_layout(title=j["title"] + " (dashed: enforced limits)", height=860,
                      template="plotly_white", legend={"title": "joint"})
    return fig


def report_html(ras: Any, trajectory: Any = None, others: dict[str, Any] | None = None,
                title: str | None = None) -> str:
    """The report page for the set ``ras``, the trajectory drawn in its phase plane
    (a :class:`~kinoreach.PathTrajectory` or a closed-loop run; its joints are
    plotted too) and ``others`` (more trajectories by legend name, dashed)."""
    import plotly.graph_objects as go
    import plotly.io as pio

    d = phase_plane_data(ras, trajectory, others=others)
    phase = go.Figure(_phase_traces(d))
    phase.update_layout(title=d["title"], template="plotly_white", height=620,
                        xaxis={"title": "path coordinate s (–)", "range": [0.0, 1.0]},
                        yaxis={"title": "path velocity ṡ (1/s)",
                               "range": [0.0, d["ylim"]]},
                        hovermode="closest")
    parts = [pio.to_html(phase, include_plotlyjs=True, full_html=False, div_id="phase_plane")]
    if trajectory is not None and getattr(trajectory, "problem", None) is not None:
        parts.append(pio.to_html(_joint_figure(joint_histories_data(trajectory)),
                                 include_plotlyjs=False, full_html=False, div_id="joints"))
    heading = title or f"kinoreach: {ras.problem.robot.name}, ε = {ras.eps:g}"
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{heading}</title></head><body style=\"font-family: sans-serif\">"
            f"<h1 style=\"font-size: 1.3em\">{heading}</h1>\n" + "\n".join(parts)
            + "\n</body></html>\n")
