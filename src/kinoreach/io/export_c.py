"""The Theorem 1 controller as one self-contained C99 header the robot's own computer
compiles: :func:`export_c`.

The header needs nothing but ``<math.h>``. It holds, as exact hexadecimal float
literals, the tables Python evaluates:

- the controller's cubic Hermite tables of Z_u² and Z_l² and its band
  (:class:`~kinoreach.ActuationController`, refined here to :data:`TABLE_RTOL` so
  that ``inside`` is exact to that), evaluated as Python evaluates them;
- the certified path-dynamics cache's panel polynomials (:class:`~kinoreach.model.
  dynamics.DynamicsCache`: q, q', q'', M, C, g per panel) and the bounds of the rows
  of eq. (1) (torques and joint accelerations), for D and A (eqs. (2)–(3)); for a
  robot with a payload mass range, the heavy end's cache too (``P_h_*``, its M, C, g
  rows beside the light end's: D and A hold for every mass in the range,
  :mod:`kinoreach.model.payload`).

Its functions, for a state (s, ṡ):

- ``int P_status(s, sd)``: ``P_OK`` inside R_ε, ``P_OUTSIDE`` in [s_min, c] but
  outside R_ε, ``P_BAD_INPUT`` for NaN / infinite values, ṡ < 0 or s outside
  [s_min, c];
- ``int P_inside(s, sd)``: 1 when Z_l(s) ≤ ṡ ≤ Z_u(s), else 0;
- ``double P_lambda(s, sd)``: λ(x) of Theorem 1 in [0, 1] (eq. (10)'s level); 0
  (maximum deceleration, the safe choice) for a bad input; s is clamped to the table;
- ``double P_sdd(s, sd)``: the commanded s̈ = D + λ(A − D) (eq. (10)); for a bad
  input, D at the clamped state if it is finite, else 0;
- ``int P_joint_command(s, sd, q, qd, qdd)``: q(s), q̇ = q'ṡ and q̈ = q's̈ + q''ṡ²
  into the caller's arrays of ``P_NV`` doubles; returns the status (the command is
  computed for any finite input, with s clamped to the path).

Every function runs in bounded time: a binary search in the controller's knots and
one in the cache's panels, then fixed loops over the joints; no allocation, no
recursion, no global state but the constant tables.
"""

from __future__ import annotations

import os
import re
from typing import TYPE_CHECKING

import numpy as np

from .._util.files import atomic_write
from ..errors import InvalidInputError
from ..tolerances import ZERO_INERTIA_RTOL

if TYPE_CHECKING:
    from ..motion.control import ActuationController
    from ..reachavoid import ReachAvoidSet

#: relative accuracy of the exported boundary table (the controller's ``tol``):
#: P_inside agrees with ReachAvoidSet.contains except this close to a boundary
TABLE_RTOL = 1e-10


def _hex(values: np.ndarray) -> str:
    """Doubles as exact C99 hexadecimal literals, eight a line."""
    flat = [float(v).hex() if np.isfinite(v) else ("INFINITY" if v > 0 else "-INFINITY")
            for v in np.ravel(values)]
    lines = [", ".join(flat[k:k + 8]) for k in range(0, len(flat), 8)]
    return "    " + ",\n    ".join(lines) if lines else "    0"


def _array(name: str, values: np.ndarray) -> str:
    values = np.asarray(values, dtype=float)
    return f"static const double {name}[{max(values.size, 1)}] = {{\n{_hex(values)}\n}};\n"


def _rows(problem: object) -> tuple[np.ndarray, np.ndarray, int]:
    """(lo, hi) of every row of eq. (1) and the number of joint acceleration blocks."""
    rows = problem.rows  # type: ignore[attr-defined]
    if not rows.is_constant:
        raise InvalidInputError("ras: the C controller needs constant torque limits (a torque-"
                                "speed curve or a callable limit is evaluated in Python)",
                                field="ras")
    return np.asarray(rows.tau_min, float), np.asarray(rows.tau_max, float), rows.n_blocks


def _payload_note(problem: object) -> str:
    """The header's line on a payload mass range (empty without one)."""
    pl = problem.robot.payload  # type: ignore[attr-defined]
    if pl is None:
        return ""
    return (f"   Payload at {pl.frame!r}: any mass in [{pl.mass[0]:.17g}, {pl.mass[1]:.17g}] kg, "
            f"centre of mass {pl.com.tolist()} m; D and A hold for every mass in it.\n")


def _body(p: str, nv: int) -> str:
    """The functions, with P the prefix (see the module docstring)."""
    return _cache_body(p) + _accel_body(p, nv) + _command_body(p, nv)


def _cache_body(p: str) -> str:
    """The look-ups: the controller's knots, a cache's panels, the law's tables."""
    return f"""
static inline int {p}_knot(double s) {{ /* the largest k with knots[k] <= s, in [0, n - 2] */
    int lo = 0, hi = {p}_NK - 1;
    if (!(s >= {p}_knots[0])) return 0;
    while (hi - lo > 1) {{ int mid = lo + (hi - lo) / 2; if ({p}_knots[mid] <= s) lo = mid; else hi = mid; }}
    return lo > {p}_NK - 2 ? {p}_NK - 2 : lo;
}}

static inline int {p}_panel_in(const double *starts, int np, double s) {{
    /* the panel of s among a cache's np panels (clamped to the first and last) */
    int lo = 0, hi = np;
    if (!(s >= starts[0])) return 0;
    while (hi - lo > 1) {{ int mid = lo + (hi - lo) / 2; if (starts[mid] <= s) lo = mid; else hi = mid; }}
    return lo;
}}

static inline int {p}_panel(double s) {{ return {p}_panel_in({p}_starts, {p}_NP, s); }}

static inline double {p}_t(double s, int k) {{
    double t = (s - {p}_knots[k]) * {p}_inv_h[k];
    return t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
}}

/* Z_u^2, Z_l^2 of the exact table, and the band-reduced boundaries of the law */
static inline void {p}_bounds(double s, double *zu, double *zl, double *band) {{
    int k = {p}_knot(s);
    const double *c = {p}_coef + 10 * k;
    double t = {p}_t(s, k);
    double u = c[0] + t * (c[1] + t * (c[2] + t * c[3]));
    double l = c[4] + t * (c[5] + t * (c[6] + t * c[7]));
    *band = c[8] + t * c[9];
    *zu = sqrt(u > 0.0 ? u : 0.0);
    *zl = sqrt(l > 0.0 ? l : 0.0);
}}

static inline int {p}_finite(double x) {{ return isfinite(x) != 0; }}

static inline int {p}_status(double s, double sd) {{
    double zu, zl, band, tol;
    if (!{p}_finite(s) || !{p}_finite(sd) || sd < 0.0 || s < {p}_S_MIN || s > {p}_S_MAX)
        return {p.upper()}_BAD_INPUT;
    {p}_bounds(s, &zu, &zl, &band);
    tol = 1e-12 * (zu > 1.0 ? zu : 1.0);
    return (sd <= zu + tol && sd >= zl - tol) ? {p.upper()}_OK : {p.upper()}_OUTSIDE;
}}

static inline int {p}_inside(double s, double sd) {{ return {p}_status(s, sd) == {p.upper()}_OK; }}

static inline double {p}_lambda(double s, double sd) {{ /* Theorem 1 */
    double zu, zl, band, width, lam;
    if (!{p}_finite(s) || !{p}_finite(sd)) return 0.0;
    {p}_bounds(s, &zu, &zl, &band);
    zu = zu - band; if (zu < 0.0) zu = 0.0;
    zl = zl + band;
    width = zl - zu; if (width > -1e-12) width = -1e-12;
    lam = (sd - zu) / width;
    return lam < 0.0 ? 0.0 : (lam > 1.0 ? 1.0 : lam);
}}

/* a cache's column j at s: the panel's polynomial in u = (s - centre) / half */
static inline double {p}_column_in(const double *cache, int k, double u, int j) {{
    const double *c = cache + ((size_t)k * {p}_NCOL + (size_t)j) * ({p}_DEG + 1);
    double y = c[0];
    int d;
    for (d = 1; d <= {p}_DEG; ++d) y = y * u + c[d];
    return y;
}}

static inline double {p}_column(int k, double u, int j) {{ return {p}_column_in({p}_cache, k, u, j); }}
"""


def _accel_body(p: str, nv: int) -> str:
    """D and A of eqs. (2)–(3) from the rows of the cache (and the heavy end's)."""
    return f"""
/* the rows M, C, g of a cache on its panel k at u (the heavy end's for a payload mass range) */
static inline void {p}_mcg(const double *cache, int k, double u, double *M, double *C, double *g) {{
    int i;
    for (i = 0; i < {p}_NV; ++i) {{
        M[i] = {p}_column_in(cache, k, u, {3 * nv} + i);
        C[i] = {p}_column_in(cache, k, u, {4 * nv} + i);
        g[i] = {p}_column_in(cache, k, u, {5 * nv} + i);
    }}
}}

/* D and A of eqs. (2)-(3): each row lo <= M s'' + C y + g <= hi solved for s'';
   rows of (near) zero inertia, within their group, bound nothing. Groups: the torque
   rows (of each end of a payload mass range), then each joint acceleration block. */
static inline void {p}_accel_bounds(double s, double sd, double *D, double *A) {{
    int k = {p}_panel(s), i, b;
    double u = (s - {p}_centres[k]) / {p}_half[k], y = sd * sd;
    double M[{p}_NV], C[{p}_NV], g[{p}_NV], dq[{p}_NV], ddq[{p}_NV], m_max = 0.0, thresh;
    double Mh[{p}_NV] = {{0.0}}, Ch[{p}_NV] = {{0.0}}, gh[{p}_NV] = {{0.0}};
    *D = -INFINITY; *A = INFINITY;
    for (i = 0; i < {p}_NV; ++i) {{
        dq[i] = {p}_column(k, u, {nv} + i); ddq[i] = {p}_column(k, u, {2 * nv} + i);
    }}
    {p}_mcg({p}_cache, k, u, M, C, g);
#if {p.upper()}_HEAVY
    {{ /* the heavy end's cache has panels of its own */
        int kh = {p}_panel_in({p}_h_starts, {p}_NPH, s);
        {p}_mcg({p}_h_cache, kh, (s - {p}_h_centres[kh]) / {p}_h_half[kh], Mh, Ch, gh);
    }}
#endif
    for (b = 0; b <= {p}_BLOCKS + {p.upper()}_HEAVY; ++b) {{
        const double *mm = b == 0 ? M : (b <= {p.upper()}_HEAVY ? Mh : dq);
        const double *cc = b == 0 ? C : (b <= {p.upper()}_HEAVY ? Ch : ddq);
        int torque = b <= {p.upper()}_HEAVY;
        m_max = 0.0;
        for (i = 0; i < {p}_NV; ++i) if (fabs(mm[i]) > m_max) m_max = fabs(mm[i]);
        thresh = {p}_ZERO_INERTIA_RTOL * m_max;
        for (i = 0; i < {p}_NV; ++i) {{
            double m = mm[i], c = cc[i], gg = torque ? (b == 0 ? g[i] : gh[i]) : 0.0;
            double lo = {p}_row_lo[b * {p}_NV + i], hi = {p}_row_hi[b * {p}_NV + i];
            double rest = gg + c * y, a, d;
            if (fabs(m) <= thresh) continue;
            if (m > 0.0) {{ a = (hi - rest) / m; d = (lo - rest) / m; }}
            else {{ a = (lo - rest) / m; d = (hi - rest) / m; }}
            if (d > *D) *D = d;
            if (a < *A) *A = a;
        }}
    }}
}}
"""


def _command_body(p: str, nv: int) -> str:
    """s̈ of eq. (10) and the joint command."""
    return f"""
static inline double {p}_sdd(double s, double sd) {{ /* eq. (10) */
    double D, A, lam;
    if (!{p}_finite(s) || !{p}_finite(sd)) return 0.0;
    if (s < {p}_PATH_LO) s = {p}_PATH_LO;
    if (s > {p}_PATH_HI) s = {p}_PATH_HI;
    {p}_accel_bounds(s, sd, &D, &A);
    lam = {p}_lambda(s, sd);
    if ({p}_status(s, sd) == {p.upper()}_BAD_INPUT || !{p}_finite(A)) return {p}_finite(D) ? D : 0.0;
    return D + lam * (A - D);
}}

static inline int {p}_joint_command(double s, double sd, double *q, double *qd, double *qdd) {{
    int status = {p}_status(s, sd), k, i;
    double u, sdd;
    if (!{p}_finite(s) || !{p}_finite(sd)) {{
        for (i = 0; i < {p}_NV; ++i) {{ q[i] = NAN; qd[i] = 0.0; qdd[i] = 0.0; }}
        return status;
    }}
    if (s < {p}_PATH_LO) s = {p}_PATH_LO;
    if (s > {p}_PATH_HI) s = {p}_PATH_HI;
    sdd = {p}_sdd(s, sd);
    k = {p}_panel(s);
    u = (s - {p}_centres[k]) / {p}_half[k];
    for (i = 0; i < {p}_NV; ++i) {{
        double dq = {p}_column(k, u, {nv} + i), ddq = {p}_column(k, u, {2 * nv} + i);
        q[i] = {p}_column(k, u, i);
        qd[i] = dq * sd;
        qdd[i] = dq * sdd + ddq * (sd * sd);
    }}
    return status;
}}
"""


def export_c(ras: ReachAvoidSet, path: str | os.PathLike[str], prefix: str = "kr",
             controller: ActuationController | None = None) -> ActuationController:
    """Write the controller of ``ras`` as a C99 header (see the module docstring).

    ``controller`` defaults to the set's Theorem 1 controller refined to
    :data:`TABLE_RTOL` (``ActuationController.from_set(ras, tol=TABLE_RTOL)``); the
    header's ``P_lambda`` is that controller's λ, returned so callers can compare.

    Raises
    ------
    InvalidInputError
        ``prefix`` is not a C identifier; the problem's limits are not constant or
        its dynamics cache is not certified (``ras``).
    """
    from ..motion.control import ActuationController

    if not isinstance(prefix, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,30}", prefix):
        raise InvalidInputError(f"prefix: expected a C identifier, got {prefix!r:.40}",
                                field="prefix")
    problem = ras.problem
    cache = problem.dynamics_cache
    heavy = None if problem.payload_end is None else problem.payload_end.dynamics.cache
    # a payload mass range is evaluated numerically, but its two certified caches are
    # what the header needs (the closed form's one cache, without a range)
    if cache is None or not (problem.xset.closed_form or heavy is not None):
        raise InvalidInputError("ras: the C controller needs the certified dynamics cache (at "
                                "both ends of a payload mass range) and constant limits",
                                field="ras")
    ctrl = controller or ActuationController.from_set(ras, tol=TABLE_RTOL)
    lo, hi, blocks = _rows(problem)
    nv = problem.robot.nv
    p = prefix
    coef = np.ascontiguousarray(cache.coef.transpose(1, 2, 0))  # panel, column, power
    guard = f"{p.upper()}_CONTROLLER_H"
    head = (f"/* {p}: the Theorem 1 controller of a kinoreach reach-avoid set, C99, needs only "
            f"<math.h>.\n   Robot {problem.robot.name!r} ({nv} joints), target s = "
            f"{ras.target.s:.17g}, sd in [{ras.target.sd_min:.17g}, {ras.target.sd_max:.17g}],"
            f" eps = {ras.eps:.17g}.\n{_payload_note(problem)}   See kinoreach.io.export_c for "
            "the functions' contract. "
            f"*/\n#ifndef {guard}\n#define {guard}\n#include <math.h>\n#include <stddef.h>\n\n"
            f"#define {p.upper()}_OK 0\n#define {p.upper()}_OUTSIDE 1\n"
            f"#define {p.upper()}_BAD_INPUT 2\n#define {p.upper()}_HEAVY {int(heavy is not None)}\n")
    consts = (f"enum {{ {p}_NV = {nv}, {p}_NK = {ctrl.s.size}, {p}_NP = {cache.starts.size}, "
              f"{p}_NCOL = {6 * nv}, {p}_DEG = {cache.degree}, {p}_BLOCKS = {blocks}, "
              f"{p}_NPH = {0 if heavy is None else heavy.starts.size} }};\n"
              f"static const double {p}_S_MIN = {float(ras.s_min).hex()};\n"
              f"static const double {p}_S_MAX = {float(ras.target.s).hex()};\n"
              f"static const double {p}_PATH_LO = {0.0.hex()};\n"
              f"static const double {p}_PATH_HI = {1.0.hex()};\n"
              f"static const double {p}_ZERO_INERTIA_RTOL = {ZERO_INERTIA_RTOL.hex()};\n")
    tables = "".join([
        _array(f"{p}_knots", ctrl.s), _array(f"{p}_inv_h", ctrl._inv_h),
        _array(f"{p}_coef", ctrl.coefficients),
        _array(f"{p}_starts", cache.starts), _array(f"{p}_centres", cache.centres),
        _array(f"{p}_half", cache.half), _array(f"{p}_cache", coef),
        _array(f"{p}_row_lo", lo), _array(f"{p}_row_hi", hi)])
    if heavy is not None:  # the payload's heavy end: its own panels
        tables += "".join([
            _array(f"{p}_h_starts", heavy.starts), _array(f"{p}_h_centres", heavy.centres),
            _array(f"{p}_h_half", heavy.half),
            _array(f"{p}_h_cache", np.ascontiguousarray(heavy.coef.transpose(1, 2, 0)))])
    text = head + consts + tables + _body(p, nv) + f"\n#endif /* {guard} */\n"
    atomic_write(os.fspath(path), text.encode())
    return ctrl
