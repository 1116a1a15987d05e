"""Dormand–Prince 8(5,3) for one scalar equation dy/ds = f(s, y), with dense output
and terminal events: the method, step size control, initial step, dense output and
event location of :func:`scipy.integrate.solve_ivp` with ``method="DOP853"``, in plain
Python floats.

The forward sweeps of :mod:`kinoreach.motion.profiles` integrate one scalar state
(y = ṡ²) per arc; ``solve_ivp`` spends most of such a run on NumPy calls on
one-element arrays (its per-step cost is several times that of the right-hand side).
This module performs the same operations on floats; only the order of the sums in
each stage may differ from scipy's dot products, i.e. results agree with scipy's to
rounding wherever the step sequence is the same. The tableau is Hairer's ``dop853``
as scipy has it (``scipy/integrate/_ivp/dop853_coefficients.py``).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["DenseSteps", "ScalarRun", "integrate"]

Array = NDArray[np.float64]
#: an event g(s, [y]) (the form of solve_ivp's event functions), terminal, rising
Event = Callable[[float, Sequence[float]], float]

# the step size control of scipy.integrate._ivp.rk
SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
ERROR_EXPONENT = -1.0 / 8.0  # -1 / (error estimator order 7 + 1)
EPS = float(np.finfo(float).eps)
TOO_SMALL_STEP = "Required step size is less than spacing between numbers."

#: a_ij of the 12 stages (row i: the weights of stages 0..i-1)
A: tuple[tuple[float, ...], ...] = (
    (),
    (0.05260015195876773,),
    (0.0197250569845379, 0.0591751709536137),
    (0.02958758547680685, 0.0, 0.08876275643042054),
    (0.2413651341592667, 0.0, -0.8845494793282861, 0.924834003261792),
    (0.037037037037037035, 0.0, 0.0, 0.17082860872947386, 0.12546768756682242),
    (0.037109375, 0.0, 0.0, 0.17025221101954405, 0.06021653898045596, -0.017578125),
    (0.03709200011850479, 0.0, 0.0, 0.17038392571223998, 0.10726203044637328, -0.015319437748624402,
     0.008273789163814023),
    (0.6241109587160757, 0.0, 0.0, -3.3608926294469414, -0.868219346841726, 27.59209969944671,
     20.154067550477894, -43.48988418106996),
    (0.47766253643826434, 0.0, 0.0, -2.4881146199716677, -0.590290826836843, 21.230051448181193,
     15.279233632882423, -33.28821096898486, -0.020331201708508627),
    (-0.9371424300859873, 0.0, 0.0, 5.186372428844064, 1.0914373489967295, -8.149787010746927,
     -18.52006565999696, 22.739487099350505, 2.4936055526796523, -3.0467644718982196),
    (2.273310147516538, 0.0, 0.0, -10.53449546673725, -2.0008720582248625, -17.9589318631188,
     27.94888452941996, -2.8589982771350235, -8.87285693353063, 12.360567175794303,
     0.6433927460157636),
)
#: the weights of the solution (stages 0..11)
B: tuple[float, ...] = (0.054293734116568765, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003,
     -5.801203960010585, 0.3111643669578199, -0.1521609496625161, 0.20136540080403034,
     0.04471061572777259)
#: the nodes of the 12 stages
C: tuple[float, ...] = (0.0, 0.05260015195876773, 0.0789002279381516, 0.1183503419072274, 0.2816496580927726,
     0.3333333333333333, 0.25, 0.3076923076923077, 0.6512820512820513, 0.6, 0.8571428571428571, 1.0)
#: the 5th- and 3rd-order error estimators (stages 0..12, 12 = f at the new point)
E5: tuple[float, ...] = (0.01312004499419488, 0.0, 0.0, 0.0, 0.0, -1.2251564463762044, -0.4957589496572502,
     1.6643771824549864, -0.35032884874997366, 0.3341791187130175, 0.08192320648511571,
     -0.022355307863886294)
E3: tuple[float, ...] = (-0.18980075407240762, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003,
     -5.801203960010585, -0.4226823213237919, -0.1521609496625161, 0.20136540080403034,
     0.02265179219836082)
#: the three extra stages of the dense output (stages 13..15)
A_EXTRA: tuple[tuple[float, ...], ...] = (
    (0.056167502283047954, 0.0, 0.0, 0.0, 0.0, 0.0, 0.25350021021662483, -0.2462390374708025,
     -0.12419142326381637, 0.15329179827876568, 0.00820105229563469, 0.007567897660545699, -0.008298),
    (0.03183464816350214, 0.0, 0.0, 0.0, 0.0, 0.028300909672366776, 0.053541988307438566,
     -0.05492374857139099, 0.0, 0.0, -0.00010834732869724932, 0.0003825710908356584,
     -0.00034046500868740456, 0.1413124436746325),
    (-0.42889630158379194, 0.0, 0.0, 0.0, 0.0, -4.697621415361164, 7.683421196062599,
     4.06898981839711, 0.3567271874552811, 0.0, 0.0, 0.0, -0.0013990241651590145,
     2.9475147891527724, -9.15095847217987),
)
C_EXTRA: tuple[float, ...] = (0.1, 0.2, 0.7777777777777778)
#: the dense output's coefficients F[3:] = h D K (16 stages)
D: tuple[tuple[float, ...], ...] = (
    (-8.428938276109013, 0.0, 0.0, 0.0, 0.0, 0.5667149535193777, -3.0689499459498917,
     2.38466765651207, 2.117034582445028, -0.871391583777973, 2.2404374302607883,
     0.6315787787694688, -0.08899033645133331, 18.148505520854727, -9.194632392478356,
     -4.436036387594894),
    (10.427508642579134, 0.0, 0.0, 0.0, 0.0, 242.28349177525817, 165.20045171727028,
     -374.5467547226902, -22.113666853125306, 7.733432668472264, -30.674084731089398,
     -9.332130526430229, 15.697238121770845, -31.139403219565178, -9.35292435884448,
     35.81684148639408),
    (19.985053242002433, 0.0, 0.0, 0.0, 0.0, -387.0373087493518, -189.17813819516758,
     527.8081592054236, -11.57390253995963, 6.8812326946963, -1.0006050966910838,
     0.7777137798053443, -2.778205752353508, -60.19669523126412, 84.32040550667716,
     11.99229113618279),
    (-25.69393346270375, 0.0, 0.0, 0.0, 0.0, -154.18974869023643, -231.5293791760455,
     357.6391179106141, 93.40532418362432, -37.45832313645163, 104.0996495089623, 29.8402934266605,
     -43.53345659001114, 96.32455395918828, -39.17726167561544, -149.72683625798564),
)

_MUL = operator.mul


@dataclass(frozen=True)
class DenseSteps:
    """The dense output of a run's steps (ascending): step k runs from ``t_old[k]`` over
    ``h[k]``, ``F[k]`` its 7 coefficients last first; ``ts`` the step points (the last
    one the end of the run, an event's root when it ended there). Evaluated as
    :class:`scipy.integrate.OdeSolution` evaluates DOP853's interpolants."""

    ts: Array
    t_old: Array
    h: Array
    y_old: Array
    F: Array

    def __call__(self, s: Array) -> Array:
        seg = np.clip(np.searchsorted(self.ts, s, side="left") - 1, 0, self.h.size - 1)
        x = (s - self.t_old[seg]) / self.h[seg]
        F = self.F[seg]
        y = np.zeros(np.shape(s))
        for i in range(F.shape[1]):
            y += F[:, i]
            if i % 2 == 0:
                y *= x
            else:
                y *= 1 - x
        return y + self.y_old[seg]


@dataclass(frozen=True)
class ScalarRun:
    """A run of :func:`integrate`: ``reason`` ``"end"``, ``"event"`` (``event`` the index
    of the first one to fire) or ``"failed"`` (``message``); it ends at ``s_end``."""

    reason: str
    s_end: float
    dense: DenseSteps
    event: int | None = None
    message: str = ""

    @property
    def steps(self) -> Array:
        return self.dense.ts


def _dense_eval(t_old: float, h: float, y_old: float, F: Sequence[float], t: float) -> float:
    x = (t - t_old) / h
    y = 0.0
    for i, f in enumerate(F):
        y += f
        y *= x if i % 2 == 0 else 1 - x
    return y + y_old


def _initial_step(f: Callable[[float, float], float], t0: float, y0: float, t_bound: float,
                  max_step: float, f0: float, rtol: float, atol: float) -> float:
    interval = abs(t_bound - t0)
    if interval == 0.0:
        return 0.0
    scale = atol + abs(y0) * rtol
    d0, d1 = abs(y0 / scale), abs(f0 / scale)
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, interval)
    f1 = f(t0 + h0, y0 + h0 * f0)
    d2 = abs((f1 - f0) / scale) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1 / 8)
    return min(100 * h0, h1, interval, max_step)


def _step(f: Callable[[float, float], float], t: float, y: float, f0: float, h: float
          ) -> tuple[float, float, list[float]]:
    """One step of the 12-stage method: (y_new, f_new, the 13 stages)."""
    K = [f0]
    for a, c in zip(A[1:], C[1:]):
        K.append(f(t + c * h, y + sum(map(_MUL, K, a)) * h))
    y_new = y + h * sum(map(_MUL, K, B))
    f_new = f(t + h, y_new)
    K.append(f_new)
    return y_new, f_new, K


def _error_norm(K: list[float], h: float, scale: float) -> float:
    err5 = sum(map(_MUL, K, E5)) / scale
    err3 = sum(map(_MUL, K, E3)) / scale
    e5, e3 = err5 * err5, err3 * err3
    if e5 == 0 and e3 == 0:
        return 0.0
    return abs(h) * e5 / math.sqrt(e5 + 0.01 * e3)


def _dense(f: Callable[[float, float], float], K: list[float], t_old: float, h: float,
           y_old: float, y: float, f_new: float) -> list[float]:
    """The 7 coefficients of the step's interpolant, last first (3 more stages)."""
    for a, c in zip(A_EXTRA, C_EXTRA):
        K.append(f(t_old + c * h, y_old + sum(map(_MUL, K, a)) * h))
    f_old = K[0]
    dy = y - y_old
    F = [dy, h * f_old - dy, 2 * dy - h * (f_new + f_old)]
    F += [h * sum(map(_MUL, K, d)) for d in D]
    return F[::-1]


def integrate(f: Callable[[float, float], float], y0: float, span: tuple[float, float], *,
              events: Sequence[Event] = (), rtol: float, atol: float,
              max_step: float = math.inf) -> ScalarRun:
    """Integrate dy/ds = f(s, y) from ``y0`` over ``span`` = (s0, s1), s0 < s1, stopping at
    the first root of a rising event (each event fires when it crosses 0 upwards)."""
    t, y = float(span[0]), float(y0)
    t_bound = float(span[1])
    fy = f(t, y)
    h_abs = _initial_step(f, t, y, t_bound, max_step, fy, rtol, atol)
    g = [ev(t, (y,)) for ev in events]
    ts, t_olds, hs, y_olds = [t], list[float](), list[float](), list[float]()
    Fs: list[list[float]] = []

    def done(reason: str, event: int | None = None, message: str = "") -> ScalarRun:
        n = len(hs)
        dense = DenseSteps(np.array(ts), np.array(t_olds), np.array(hs), np.array(y_olds),
                           np.array(Fs, dtype=np.float64).reshape(n, 7))
        return ScalarRun(reason, ts[-1], dense, event, message)

    while t != t_bound:
        min_step = 10 * abs(math.nextafter(t, math.inf) - t)
        h_abs = max_step if h_abs > max_step else (min_step if h_abs < min_step else h_abs)
        rejected = False
        while True:
            if h_abs < min_step:
                return done("failed", message=TOO_SMALL_STEP)
            t_new = t + h_abs
            if t_new - t_bound > 0:
                t_new = t_bound
            h = t_new - t
            h_abs = abs(h)
            y_new, f_new, K = _step(f, t, y, fy, h)
            err = _error_norm(K, h, atol + max(abs(y), abs(y_new)) * rtol)
            if err < 1:
                factor = MAX_FACTOR if err == 0 else min(MAX_FACTOR,
                                                         SAFETY * err ** ERROR_EXPONENT)
                h_abs *= min(1.0, factor) if rejected else factor
                break
            h_abs *= max(MIN_FACTOR, SAFETY * err ** ERROR_EXPONENT)
            rejected = True
        F = _dense(f, K, t, h, y, y_new, f_new)
        t_olds.append(t)
        hs.append(h)
        y_olds.append(y)
        Fs.append(F)
        t_prev, y_prev = t, y
        t, y, fy = t_new, y_new, f_new
        if events:
            g_new = [ev(t, (y,)) for ev in events]
            fired = [k for k, (a, b) in enumerate(zip(g, g_new)) if a <= 0 <= b]
            if fired:
                from scipy.optimize import brentq  # here: only a run that meets an event

                def at(s: float, t_prev: float = t_prev, h: float = h, y_prev: float = y_prev,
                       F: list[float] = F) -> float:
                    return _dense_eval(t_prev, h, y_prev, F, s)

                roots = [brentq(lambda s, ev=events[k]: ev(s, (at(s),)), t_prev, t,
                                xtol=4 * EPS, rtol=4 * EPS) for k in fired]
                first = int(np.argsort(roots, kind="stable")[0])
                ts.append(roots[first])
                return done("event", fired[first])
            g = g_new
        ts.append(t)
    return done("end")
