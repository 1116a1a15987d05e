"""Geometric paths q(s), s ∈ [0, 1], with exact first and second derivatives.

Every path is vectorised: ``q(s)``, ``dq(s)`` (= dq/ds) and ``ddq(s)`` (= d²q/ds²)
take an array ``s`` of shape ``(n,)`` and return shape ``(n, nv)``.

Paths from elsewhere: :meth:`JointSpline.from_csv` / :meth:`JointSpline.from_array`
(a planner's waypoints) and :func:`path_from` (a SciPy spline, a toppra path, or three
callables on a domain [a, b], mapped to s ∈ [0, 1]).
"""

from __future__ import annotations

import csv
import io
import os
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from math import factorial
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.polynomial import Polynomial
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize_scalar

from .._util.validation import (
    MAX_MAGNITUDE,
    N_SCAN_MAX,
    as_bool,
    as_int,
    as_s_array,
    as_scalar,
    as_vector,
)
from ..errors import AssumptionError, InvalidInputError
from ..tolerances import ASSUMPTION1_REFINE, ASSUMPTION1_XATOL, PATH_C2_RTOL, PATH_DERIVATIVE_RTOL

if TYPE_CHECKING:  # scipy.interpolate (~45 ms) is imported where splines are made
    from scipy.interpolate import BSpline, PPoly

    from .robot import Robot

Array = NDArray[np.float64]

_PART_NAMES = ("_q", "_dq", "_ddq")


class Path(ABC):
    """A joint path q(s) on s ∈ [0, 1] (Section II of the paper).

    To write your own path, subclass it, set ``nv`` (the number of joints) and
    implement :meth:`evaluate`; override :meth:`breakpoints` if q(s) has points where
    it is less smooth. Everything else (``q``, ``dq``, ``ddq``, the Assumption 1 and
    position-limit checks) is derived from these::

        class Helix(kr.Path):
            nv = 2
            def evaluate(self, s):
                q = np.c_[np.cos(s), np.sin(s)]
                return q, np.c_[-np.sin(s), np.cos(s)], -q

    The path must be C² between breakpoints and evaluable slightly outside [0, 1]
    (the dynamics cache samples s ∈ [−0.01, 1.01]). Joint values of a continuous joint
    are angles. (Subclasses written for earlier versions, that implement the three
    private methods ``_q``, ``_dq`` and ``_ddq`` instead, keep working.)
    """

    #: number of joints (columns of q)
    nv: int

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        # an older subclass implements _q, _dq, _ddq only: evaluate from them
        legacy = all(getattr(cls, n) is not getattr(Path, n) for n in _PART_NAMES)
        if legacy and cls.evaluate is Path.evaluate:
            cls.evaluate = Path._evaluate_parts  # type: ignore[method-assign]

    @abstractmethod
    def evaluate(self, s: Array) -> tuple[Array, Array, Array]:
        """``(q, dq/ds, d²q/ds²)`` at the points ``s``.

        Parameters
        ----------
        s
            1-D float array of shape ``(n,)`` (finite; may lie slightly outside
            [0, 1]).

        Returns
        -------
        tuple of three arrays
            Each of shape ``(n, nv)``.
        """

    def _evaluate_parts(self, s: Array) -> tuple[Array, Array, Array]:
        return self._q(s), self._dq(s), self._ddq(s)

    # the parts of evaluate; built-in paths override them where one part is cheaper
    def _q(self, s: Array) -> Array:
        return self.evaluate(s)[0]

    def _dq(self, s: Array) -> Array:
        return self.evaluate(s)[1]

    def _ddq(self, s: Array) -> Array:
        return self.evaluate(s)[2]

    def q(self, s: ArrayLike) -> Array:
        """Joint positions, shape ``(len(s), nv)``."""
        return self._q(as_s_array(s)[0])

    def dq(self, s: ArrayLike) -> Array:
        """First derivative dq/ds, shape ``(len(s), nv)``."""
        return self._dq(as_s_array(s)[0])

    def ddq(self, s: ArrayLike) -> Array:
        """Second derivative d²q/ds², shape ``(len(s), nv)``."""
        return self._ddq(as_s_array(s)[0])

    def breakpoints(self) -> Array:
        """Values of s in (0, 1) where q(s) is less smooth (spline knots, the
        breakpoints of a piecewise polynomial): known kinks of the path dynamics; the
        dynamics cache does not interpolate across them. None by default."""
        return np.empty(0)

    def check_assumption1(self, alpha0: float = 1e-6, samples: int = 2001) -> float:
        """Check Assumption 1, ‖q'(s)‖ ≥ α0 > 0, on [0, 1].

        The generic check samples ``samples`` points and refines the smallest grid
        minima with a bounded scalar minimisation, so a zero of q' between grid
        points is found; :class:`JointLine` and :class:`JointSpline` minimise
        ‖q'(s)‖ exactly instead.

        Returns
        -------
        float
            The smallest ‖q'(s)‖ found.

        Raises
        ------
        AssumptionError
            ‖q'(s)‖ < α0 somewhere; the message names ``path``, the ``s`` of the
            minimum and its value.
        """
        alpha0 = as_scalar(alpha0, "alpha0", nonnegative=True, max_abs=MAX_MAGNITUDE)
        samples = as_int(samples, "samples", 3, N_SCAN_MAX)
        s_min, norm_min = self._min_speed(samples)
        return _assumption1_result(self, alpha0, s_min, norm_min)

    def _min_speed(self, samples: int) -> tuple[float, float]:
        """``(s, ‖q'(s)‖)`` at the smallest ‖q'‖ on [0, 1]: a dense grid, then a
        bounded refinement around each of its few smallest local minima."""
        s = np.linspace(0.0, 1.0, samples)
        norms = np.linalg.norm(self._dq(s), axis=1)
        inner = (norms[1:-1] <= norms[:-2]) & (norms[1:-1] <= norms[2:])
        minima = np.concatenate([[0], np.flatnonzero(inner) + 1, [samples - 1]])
        best = minima[np.argsort(norms[minima], kind="stable")[:ASSUMPTION1_REFINE]]
        i = int(np.argmin(norms))
        s_best, n_best = float(s[i]), float(norms[i])

        def speed(x: float) -> float:
            return float(np.linalg.norm(self._dq(np.array([x]))[0]))

        for k in best:
            lo, hi = s[max(k - 1, 0)], s[min(k + 1, samples - 1)]
            res = minimize_scalar(speed, bounds=(lo, hi), method="bounded",
                                  options={"xatol": ASSUMPTION1_XATOL})
            if res.fun < n_best:
                s_best, n_best = float(res.x), float(res.fun)
        return s_best, n_best

    def check_position_limits(self, q_min: Array, q_max: Array, names: tuple[str, ...] = (),
                              samples: int = 2001) -> None:
        """Raise :class:`InvalidInputError` if q(s) leaves ``[q_min, q_max]``."""
        s = np.linspace(0.0, 1.0, samples)
        q = self._q(s)
        tol = 1e-9
        out = (q < q_min - tol) | (q > q_max + tol)
        if np.any(out):
            k, j = np.argwhere(out)[0]
            name = names[j] if j < len(names) else f"joint {j}"
            raise InvalidInputError(
                f"path: q(s) leaves the position limits of {name} at s = {s[k]:.6g}: "
                f"q = {q[k, j]:.6g} not in [{q_min[j]:.6g}, {q_max[j]:.6g}]", field="path"
            )


def _assumption1_result(path: Path, alpha0: float, s_min: float, norm_min: float) -> float:
    """``norm_min`` if it is at least ``alpha0``; else raise :class:`AssumptionError`."""
    if not norm_min >= alpha0:
        raise AssumptionError(
            f"path: Assumption 1 fails for {type(path).__name__}, ||dq/ds|| = {norm_min:.3g} "
            f"< alpha0 = {alpha0:g} at s = {s_min:.7g} (the path stops in joint space there)",
            field="path")
    return float(norm_min)


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _check_waypoints(wp: Array, robot: Robot | None, field: str) -> None:
    """Raise :class:`InvalidInputError` unless ``wp`` is ``(m >= 2, nv)`` and finite."""
    if wp.ndim != 2 or wp.shape[0] < 2:
        raise InvalidInputError(f"{field}: expected shape (m >= 2, nv), got {wp.shape}",
                                field=field)
    bad = np.argwhere(~np.isfinite(wp))
    if bad.size:
        k, j = bad[0]
        raise InvalidInputError(f"{field}: row {k}, column {j} is not finite ({wp[k, j]})",
                                field=field)
    if robot is not None and wp.shape[1] != robot.nv:
        raise InvalidInputError(
            f"{field}: {wp.shape[1]} columns but robot {robot.name!r} has {robot.nv} joints",
            field=field)


def _knots(wp: Array, knots: str | ArrayLike, field: str) -> tuple[str, Array]:
    """``(rule, s of each waypoint)`` for the knot rule or array ``knots``."""
    m = wp.shape[0]
    if isinstance(knots, str):
        if knots not in KNOT_RULES:
            raise InvalidInputError(
                f"path.knots: expected one of {list(KNOT_RULES)} or an array, got {knots!r}",
                field="path.knots")
        if knots == "uniform":
            return knots, np.linspace(0.0, 1.0, m)
        step = np.linalg.norm(np.diff(wp, axis=0), axis=1)
        if knots == "centripetal":
            step = np.sqrt(step)
        if np.any(step <= 0):
            k = int(np.argmax(step <= 0))
            raise InvalidInputError(
                f"path.knots: waypoints {k} and {k + 1} are equal, so {knots!r} knots "
                "are not increasing; remove the repeated waypoint", field="path.knots")
        cum = np.concatenate([[0.0], np.cumsum(step)])
        s = cum / cum[-1]
        s[-1] = 1.0
        return knots, s
    s = as_vector(knots, field, m)
    if s[0] != 0.0 or s[-1] != 1.0 or np.any(np.diff(s) <= 0):
        raise InvalidInputError(f"{field}: must increase strictly from 0 to 1, got {s.tolist()}",
                                field=field)
    return "array", s


class JointLine(Path):
    """The straight joint-space line q(s) = q_start + s (q_end − q_start)."""

    def __init__(self, q_start: ArrayLike, q_end: ArrayLike) -> None:
        self.q_start = as_vector(q_start, "path.start")
        self.q_end = as_vector(q_end, "path.end", self.q_start.shape[0])
        self.nv = self.q_start.shape[0]
        self._delta = self.q_end - self.q_start

    def evaluate(self, s: Array) -> tuple[Array, Array, Array]:
        return self._q(s), self._dq(s), self._ddq(s)

    def _q(self, s: Array) -> Array:
        return self.q_start + s[:, None] * self._delta

    def _dq(self, s: Array) -> Array:
        return np.broadcast_to(self._delta, (s.shape[0], self.nv)).copy()

    def _ddq(self, s: Array) -> Array:
        return np.zeros((s.shape[0], self.nv))

    def _min_speed(self, samples: int) -> tuple[float, float]:
        return 0.0, float(np.linalg.norm(self._delta))  # q' is constant


#: the knot rules of :class:`JointSpline`
KNOT_RULES = ("uniform", "chord", "centripetal")
_BC_TYPES = ("not-a-knot", "natural", "clamped")


class JointSpline(Path):
    """A C² cubic spline through joint waypoints.

    Parameters
    ----------
    waypoints
        Shape ``(m, nv)``, ``m ≥ 2``.
    knots
        The path parameters s of the waypoints: ``"uniform"`` (equally spaced, the
        default), ``"chord"`` (spaced by the joint-space distance ‖q_{k+1} − q_k‖
        between waypoints, for waypoints unevenly spaced along the motion, as a
        sampling planner emits them), ``"centripetal"`` (by √‖q_{k+1} − q_k‖), or an
        array increasing strictly from 0 to 1.
    bc_type
        Boundary condition of :class:`scipy.interpolate.CubicSpline`:
        ``"not-a-knot"`` (default), ``"natural"`` (q'' = 0 at both ends) or
        ``"clamped"`` (q' = 0 at both ends, so the path breaks Assumption 1 there
        and :class:`kinoreach.Problem` refuses it; use it only with your own s range).
    s
        The knots as an array (the older name of ``knots=array``).
    joint_names
        Names of the columns, e.g. from a CSV header (informational).

    Attributes
    ----------
    knots
        The s of each waypoint, ``(m,)``.
    knot_rule
        ``"uniform"``, ``"chord"``, ``"centripetal"`` or ``"array"``.
    """

    def __init__(self, waypoints: ArrayLike, knots: str | ArrayLike | None = "uniform",
                 bc_type: str = "not-a-knot", *, s: ArrayLike | None = None,
                 joint_names: Sequence[str] = ()) -> None:
        try:
            wp = np.asarray(waypoints, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError("path.waypoints: expected a 2-D array of numbers",
                                    field="path.waypoints") from exc
        if wp.ndim != 2 or wp.shape[0] < 2:
            raise InvalidInputError(f"path.waypoints: expected shape (m >= 2, nv), got {wp.shape}",
                                    field="path.waypoints")
        if not np.all(np.isfinite(wp)):
            raise InvalidInputError("path.waypoints: values must be finite", field="path.waypoints")
        if s is not None:
            if not (isinstance(knots, str) and knots == "uniform") and knots is not None:
                raise InvalidInputError(
                    f"path.s: give the knots once, as knots= or s= (got knots={knots!r} and s)",
                    field="path.s")
            knots, field = s, "path.s"
        else:
            field = "path.knots" if not (knots is None or isinstance(knots, str)) else "path.s"
        self.knot_rule, self.knots = _knots(wp, "uniform" if knots is None else knots, field)
        self.waypoints = wp
        self.nv = wp.shape[1]
        self.joint_names = tuple(joint_names)
        if not isinstance(bc_type, str) or bc_type not in _BC_TYPES:
            raise InvalidInputError(
                f"path.bc_type: expected 'not-a-knot', 'natural' or 'clamped', got {bc_type!r}",
                field="path.bc_type")
        self.bc_type = bc_type
        # not-a-knot needs 4 waypoints; with fewer it falls back to natural (2: a line)
        bc = "natural" if bc_type == "not-a-knot" and wp.shape[0] <= 3 else bc_type
        if wp.shape[0] == 2 and bc_type != "clamped":
            bc = "natural"
        from scipy.interpolate import CubicSpline

        self._spline = CubicSpline(self.knots, wp, bc_type=bc, axis=0)
        self._d1 = self._spline.derivative(1)
        self._d2 = self._spline.derivative(2)

    @classmethod
    def from_array(cls, data: ArrayLike | str | os.PathLike[str], robot: Robot | None = None,
                   *, knots: str | ArrayLike = "uniform",
                   bc_type: str = "not-a-knot") -> JointSpline:
        """A spline through the rows of an array or of a ``.npy`` file.

        Parameters
        ----------
        data
            ``(m, nv)`` waypoints in the robot's joint order, or the path of a
            ``.npy`` file holding them.
        robot
            If given, the number of columns must be its number of joints.
        knots, bc_type
            As in :class:`JointSpline`.

        Raises
        ------
        InvalidInputError
            ``path.waypoints_file``: the file cannot be read; ``path.waypoints``: not
            a 2-D array of finite numbers with at least 2 rows and ``robot.nv`` columns.
        """
        if isinstance(data, (str, os.PathLike)):
            name = os.fspath(data)
            try:
                data = np.load(name, allow_pickle=False)
            except (OSError, ValueError) as exc:
                raise InvalidInputError(
                    f"path.waypoints_file: cannot read {name!r} as a .npy array: {exc}",
                    field="path.waypoints_file") from exc
        try:
            wp = np.asarray(data, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError("path.waypoints: expected a 2-D array of numbers",
                                    field="path.waypoints") from exc
        _check_waypoints(wp, robot, "path.waypoints")
        names = tuple(robot.joint_names) if robot is not None else ()
        return cls(wp, knots, bc_type, joint_names=names)

    @classmethod
    def from_csv(cls, file: str | os.PathLike[str] | io.TextIOBase, robot: Robot | None = None,
                 *, knots: str | ArrayLike = "uniform", bc_type: str = "not-a-knot",
                 delimiter: str | None = None) -> JointSpline:
        """A spline through the waypoints of a CSV file (one waypoint per row).

        Parameters
        ----------
        file
            A path or an open text file. Empty lines and lines starting with ``#`` are
            skipped; the delimiter (``,``, ``;``, tab or space) is detected unless given.
        robot
            The robot the path is for. If the first row holds joint names (a header),
            the columns are put in ``robot.joint_names`` order; every joint must be
            there once and no other name. Without a header the columns are taken in
            the robot's order. Without ``robot``, a header only names the columns.
        knots, bc_type
            As in :class:`JointSpline` (``knots="chord"`` suits a sampling planner's
            unevenly spaced waypoints).

        Raises
        ------
        InvalidInputError
            ``path.waypoints_file``: unreadable file, missing / unknown / repeated
            joint names (named in the message), a cell that is not a number or not
            finite (row and column named), rows of different lengths, fewer than 2
            waypoints, or a column count that is not the robot's.
        """
        field = "path.waypoints_file"
        label = getattr(file, "name", None) if not isinstance(file, (str, os.PathLike)) else file
        label = os.fspath(label) if label is not None else "<stream>"
        try:
            if isinstance(file, (str, os.PathLike)):
                with open(file, newline="", encoding="utf-8-sig") as fh:
                    text = fh.read()
            else:
                text = file.read()
        except (OSError, UnicodeDecodeError) as exc:
            raise InvalidInputError(f"{field}: cannot read {label!r}: {exc}", field=field) from exc
        if not isinstance(text, str):
            raise InvalidInputError(f"{field}: {label!r} is not a text file", field=field)
        lines = [(k + 1, ln) for k, ln in enumerate(text.splitlines())
                 if ln.strip() and not ln.lstrip().startswith("#")]
        if not lines:
            raise InvalidInputError(f"{field}: {label!r} holds no waypoints", field=field)
        if delimiter is None:
            first = lines[0][1]
            delimiter = next((d for d in (",", ";", "\t") if d in first), " ")
        rows = [(k, [c.strip() for c in next(csv.reader([ln], delimiter=delimiter,
                                                         skipinitialspace=True)) if c.strip()])
                for k, ln in lines]
        header: list[str] | None = None
        if any(not _is_number(c) for c in rows[0][1]):
            header = rows[0][1]
            rows = rows[1:]
        width = len(header) if header is not None else len(rows[0][1]) if rows else 0
        values = []
        for k, cells in rows:
            if len(cells) != width:
                raise InvalidInputError(
                    f"{field}: line {k} of {label!r} has {len(cells)} columns, expected {width}",
                    field=field)
            row = []
            for j, c in enumerate(cells):
                try:
                    v = float(c)
                except ValueError:
                    raise InvalidInputError(
                        f"{field}: line {k}, column {j + 1} of {label!r} is not a number: {c!r}",
                        field=field) from None
                if not np.isfinite(v):
                    raise InvalidInputError(
                        f"{field}: line {k}, column {j + 1} of {label!r} is not finite: {c!r}",
                        field=field)
                row.append(v)
            values.append(row)
        if len(values) < 2:
            raise InvalidInputError(
                f"{field}: {label!r} has {len(values)} waypoint rows, a path needs at least 2",
                field=field)
        wp = np.array(values, dtype=float)
        names: tuple[str, ...] = tuple(header) if header is not None else ()
        if header is not None:
            dup = sorted({n for n in header if header.count(n) > 1})
            if dup:
                raise InvalidInputError(f"{field}: {label!r} repeats the columns {dup}",
                                        field=field)
            if robot is not None:
                order = list(robot.joint_names)
                missing = [n for n in order if n not in header]
                unknown = [n for n in header if n not in order]
                if missing or unknown:
                    raise InvalidInputError(
                        f"{field}: the header of {label!r} does not match the joints of robot "
                        f"{robot.name!r}: missing {missing}, unknown {unknown} "
                        f"(the robot's joints: {order})", field=field)
                wp = wp[:, [header.index(n) for n in order]]
                names = tuple(order)
        elif robot is not None:
            names = tuple(robot.joint_names)
        if robot is not None and wp.shape[1] != robot.nv:
            raise InvalidInputError(
                f"{field}: {label!r} has {wp.shape[1]} columns but robot {robot.name!r} has "
                f"{robot.nv} joints", field=field)
        return cls(wp, knots, bc_type, joint_names=names)

    def evaluate(self, s: Array) -> tuple[Array, Array, Array]:
        return self._spline(s), self._d1(s), self._d2(s)

    def breakpoints(self) -> Array:
        return self.knots[1:-1].copy()

    def _min_speed(self, samples: int) -> tuple[float, float]:
        """Exact minimum of ‖q'(s)‖ on [0, 1]: on each spline piece ‖q'‖² is a
        quartic in the local coordinate, minimised at the piece ends or at a real
        root of its derivative in the piece (the eigenvalues of its companion
        matrix, all pieces at once)."""
        a, b, c = self._d1.c  # each (pieces, nv): q'_j = a t² + b t + c, t = s − knot
        h = np.diff(self.knots)
        # ‖q'‖² = A4 t⁴ + A3 t³ + A2 t² + A1 t + A0; its derivative's cubic coefficients
        cubic = np.stack([4.0 * (a * a).sum(1), 6.0 * (a * b).sum(1),
                          2.0 * (b * b + 2.0 * a * c).sum(1), 2.0 * (b * c).sum(1)], axis=1)
        lead = cubic[:, 0]
        scale = np.abs(cubic).max(axis=1)
        full = np.abs(lead) > 1e-12 * np.maximum(scale, 1e-300)
        cand = [np.zeros_like(h)[:, None], h[:, None]]
        if full.any():  # companion matrices of the monic cubics
            mono = cubic[full, 1:] / lead[full, None]
            comp = np.zeros((mono.shape[0], 3, 3))
            comp[:, 0, :] = -mono
            comp[:, 1, 0] = comp[:, 2, 1] = 1.0
            roots = np.linalg.eigvals(comp)
            real = np.where(np.abs(roots.imag) <= 1e-12 * np.maximum(h[full, None], 1.0),
                            roots.real, 0.0)
            r = np.zeros((h.size, 3))
            r[full] = real
            cand.append(r)
        if not full.all():  # a lower degree (a straight piece, say)
            low = np.zeros((h.size, 3))
            for piece in np.flatnonzero(~full).tolist():
                found = (Polynomial(cubic[piece, ::-1]).roots() if scale[piece] > 0
                         else np.empty(0))
                vals_r = [x.real for x in np.atleast_1d(found) if abs(x.imag) <= 1e-12][:3]
                low[piece, :len(vals_r)] = vals_r
            cand.append(low)
        t = np.clip(np.concatenate(cand, axis=1), 0.0, h[:, None])
        sq = ((a[:, None, :] * t[:, :, None] + b[:, None, :]) * t[:, :, None]
              + c[:, None, :]) ** 2
        vals = sq.sum(axis=2)
        best, k = np.unravel_index(int(np.argmin(vals)), vals.shape)
        s_best = float(self.knots[best] + t[best, k])
        # the exact value at the minimiser, from the spline itself
        return s_best, float(np.linalg.norm(self._d1(np.array([s_best]))[0]))

    def _q(self, s: Array) -> Array:
        return self._spline(s)

    def _dq(self, s: Array) -> Array:
        return self._d1(s)

    def _ddq(self, s: Array) -> Array:
        return self._d2(s)


class PlanarArc(Path):
    """A circular arc of a planar 2R arm's end effector, mapped to joints by IK.

    The tip moves on ``p(θ) = center + radius (cos θ, sin θ)`` with θ going linearly
    from ``theta_start`` to ``theta_end`` as s goes from 0 to 1. Inverse kinematics
    uses the closed form with the chosen elbow branch (``elbow = +1``: q2 > 0,
    ``-1``: q2 < 0); the derivatives are exact: q' = J⁻¹ p' and
    q'' = J⁻¹ (p'' − J̇(q, q') q').
    """

    def __init__(self, lengths: ArrayLike, center: ArrayLike, radius: float,
                 theta_start: float, theta_end: float, elbow: int = 1) -> None:
        self.lengths = as_vector(lengths, "lengths", 2)
        self.center = as_vector(center, "path.center", 2)
        self.radius = as_scalar(radius, "path.radius", positive=True)
        self.theta_start = as_scalar(theta_start, "path.theta_start")
        self.theta_end = as_scalar(theta_end, "path.theta_end")
        if elbow not in (1, -1):
            raise InvalidInputError(f"path.elbow: must be +1 or -1, got {elbow!r}")
        self.elbow = elbow
        self.nv = 2
        l1, l2 = self.lengths
        th = np.linspace(self.theta_start, self.theta_end, 721)
        r = np.linalg.norm(self.center[None, :] + self.radius * np.c_[np.cos(th), np.sin(th)],
                           axis=1)
        lo, hi = abs(l1 - l2), l1 + l2
        margin = 1e-6 * hi
        if np.any(r > hi - margin) or np.any(r < lo + margin):
            raise InvalidInputError(
                f"path: the arc leaves the reachable annulus [{lo:.4g}, {hi:.4g}] of the arm "
                f"(tip distance ranges over [{r.min():.4g}, {r.max():.4g}])", field="path")
        # the branch: the continuous polar angle equals arctan2 at s = 0
        self._branch_offset = 0.0
        p0, _, _ = self._tip(np.zeros(1))
        th0 = np.array([self.theta_start])
        self._branch_offset = float(
            2 * np.pi * np.round((np.arctan2(p0[0, 1], p0[0, 0])
                                  - self._polar_angle(p0, th0)[0]) / (2 * np.pi)))

    def _theta(self, s: Array) -> Array:
        return self.theta_start + (self.theta_end - self.theta_start) * s

    def _tip(self, s: Array) -> tuple[Array, Array, Array]:
        w = self.theta_end - self.theta_start
        th = self._theta(s)
        c, sn = np.cos(th), np.sin(th)
        p = self.center + self.radius * np.stack([c, sn], axis=1)
        dp = self.radius * w * np.stack([-sn, c], axis=1)
        ddp = -self.radius * w * w * np.stack([c, sn], axis=1)
        return p, dp, ddp

    def _polar_angle(self, p: Array, th: Array) -> Array:
        """The polar angle of the tip p(θ), continuous in θ (no 2π jump where the
        tip crosses the −x axis), on the branch of ``arctan2`` at θ = theta_start.

        If the origin is not inside the circle (|c| ≥ r), c · p > 0 on the arc and
        the angle is arg c + atan2(c × p, c · p); if it is inside (|c| < r),
        p e^{−iθ} = r + c e^{−iθ} has a positive real part and the angle is
        θ + arg(p e^{−iθ}). Both arguments stay in (−π/2, π/2): no branch cut.
        """
        cx, cy = self.center
        if np.hypot(cx, cy) >= self.radius:
            phi = np.arctan2(cy, cx) + np.arctan2(cx * p[:, 1] - cy * p[:, 0],
                                                  cx * p[:, 0] + cy * p[:, 1])
        else:
            c, sn = np.cos(th), np.sin(th)
            phi = th + np.arctan2(p[:, 1] * c - p[:, 0] * sn, p[:, 0] * c + p[:, 1] * sn)
        return phi + self._branch_offset

    def _ik(self, p: Array, th: Array) -> Array:
        l1, l2 = self.lengths
        x, y = p[:, 0], p[:, 1]
        c2 = np.clip((x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2), -1.0, 1.0)
        q2 = self.elbow * np.arccos(c2)
        raw = np.arctan2(y, x)
        # keep arctan2's value and add whole turns so that q1 is continuous along s
        turns = np.round((self._polar_angle(p, th) - raw) / (2 * np.pi))
        q1 = raw + 2 * np.pi * turns - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
        return np.stack([q1, q2], axis=1)

    def _jacobian(self, q: Array) -> Array:
        l1, l2 = self.lengths
        s1, c1 = np.sin(q[:, 0]), np.cos(q[:, 0])
        s12, c12 = np.sin(q[:, 0] + q[:, 1]), np.cos(q[:, 0] + q[:, 1])
        J = np.empty((q.shape[0], 2, 2))
        J[:, 0, 0] = -l1 * s1 - l2 * s12
        J[:, 0, 1] = -l2 * s12
        J[:, 1, 0] = l1 * c1 + l2 * c12
        J[:, 1, 1] = l2 * c12
        return J

    def evaluate(self, s: Array) -> tuple[Array, Array, Array]:
        p, dp, ddp = self._tip(s)
        q = self._ik(p, self._theta(s))
        J = self._jacobian(q)
        dq = np.linalg.solve(J, dp[..., None])[..., 0]
        l1, l2 = self.lengths
        w1 = dq[:, 0]
        w12 = dq[:, 0] + dq[:, 1]
        c1, s1 = np.cos(q[:, 0]), np.sin(q[:, 0])
        c12, s12 = np.cos(q[:, 0] + q[:, 1]), np.sin(q[:, 0] + q[:, 1])
        # J̇ q' for the 2R arm: the tip acceleration due to q' alone
        jdot_dq = np.stack([-l1 * c1 * w1 * w1 - l2 * c12 * w12 * w12,
                            -l1 * s1 * w1 * w1 - l2 * s12 * w12 * w12], axis=1)
        ddq = np.linalg.solve(J, (ddp - jdot_dq)[..., None])[..., 0]
        return q, np.asarray(dq, dtype=float), np.asarray(ddq, dtype=float)

    def _q(self, s: Array) -> Array:
        return self._ik(self._tip(s)[0], self._theta(s))

    def _dq(self, s: Array) -> Array:
        return self.evaluate(s)[1]

    def _ddq(self, s: Array) -> Array:
        return self.evaluate(s)[2]


# ----------------------------------------------------------------- adapters
class MappedPath(Path):
    """A path given on a user domain x ∈ [a, b], mapped to s = (x − a) / (b − a).

    Made by :func:`path_from`. With ``scale = b − a``, x = a + scale · s, so

        q'(s) = scale · dq/dx,   q''(s) = scale² · d²q/dx²,

    and a state (s, ṡ, s̈) of kinoreach is (x, ẋ, ẍ) = (a + scale s, scale ṡ,
    scale s̈) in the user's parameter: :meth:`to_user` and :meth:`from_user` convert.
    Times are seconds in both. Breakpoints of the source become :meth:`breakpoints`.

    Attributes
    ----------
    domain
        ``(a, b)``.
    scale
        ``b − a``.
    source
        What the path was made from (e.g. ``"scipy CubicSpline"``).
    """

    def __init__(self, q: Callable[[Array], Array], dq: Callable[[Array], Array],
                 ddq: Callable[[Array], Array], domain: tuple[float, float], nv: int, *,
                 breakpoints: ArrayLike = (), source: str = "callables",
                 taylor_outside: bool = False) -> None:
        for name, f in (("q", q), ("dq", dq), ("ddq", ddq)):
            if not callable(f):
                raise InvalidInputError(f"path.{name}: expected a callable, got {f!r:.60}",
                                        field=f"path.{name}")
        domain = _check_domain(domain)
        nv = as_int(nv, "path.nv", 1, 1000)
        breakpoints = np.empty(0) if isinstance(breakpoints, (tuple, list)) and not breakpoints \
            else as_vector(breakpoints, "path.breakpoints")
        if not isinstance(source, str):
            raise InvalidInputError(f"path.source: expected a string, got {source!r:.60}",
                                    field="path.source")
        taylor_outside = as_bool(taylor_outside, "path.taylor_outside")
        self._f = (q, dq, ddq)
        self.domain = (float(domain[0]), float(domain[1]))
        self.scale = self.domain[1] - self.domain[0]
        self.nv = int(nv)
        self.source = source
        x = np.unique(np.asarray(breakpoints, dtype=float))
        s = (x - self.domain[0]) / self.scale
        self._breakpoints = s[(s > 0.0) & (s < 1.0)]
        self._taylor = taylor_outside

    def _user(self, x: Array) -> tuple[Array, Array, Array]:
        """q, dq/dx, d²q/dx² at user parameters ``x``, each ``(n, nv)``."""
        out = tuple(np.asarray(f(x), dtype=float).reshape(x.shape[0], self.nv) for f in self._f)
        return out  # type: ignore[return-value]

    def evaluate(self, s: Array) -> tuple[Array, Array, Array]:
        a, b = self.domain
        x = a + self.scale * s
        if not self._taylor:
            q, d1, d2 = self._user(x)
        else:
            # callables may not be defined outside [a, b]: continue them by their
            # second-order Taylor polynomial at the nearest end (C² across it)
            xc = np.clip(x, a, b)
            q, d1, d2 = self._user(xc)
            h = (x - xc)[:, None]
            q = q + h * d1 + 0.5 * h * h * d2
            d1 = d1 + h * d2
        return q, d1 * self.scale, d2 * (self.scale * self.scale)

    def breakpoints(self) -> Array:
        return self._breakpoints.copy()

    def to_user(self, s: ArrayLike, sd: ArrayLike | None = None,
                sdd: ArrayLike | None = None) -> tuple[Array, ...]:
        """``(x, ẋ, ẍ)`` in the user's parameter from kinoreach's ``(s, ṡ, s̈)``:
        x = a + scale s, ẋ = scale ṡ, ẍ = scale s̈ (only the ones given are returned)."""
        a = self.domain[0]
        out = [a + self.scale * np.asarray(s, dtype=float)]
        out += [self.scale * np.asarray(v, dtype=float) for v in (sd, sdd) if v is not None]
        return tuple(out)

    def from_user(self, x: ArrayLike, xd: ArrayLike | None = None,
                  xdd: ArrayLike | None = None) -> tuple[Array, ...]:
        """``(s, ṡ, s̈)`` from the user's ``(x, ẋ, ẍ)``: the inverse of :meth:`to_user`
        (e.g. a target speed window given in the user's units)."""
        a = self.domain[0]
        out = [(np.asarray(x, dtype=float) - a) / self.scale]
        out += [np.asarray(v, dtype=float) / self.scale for v in (xd, xdd) if v is not None]
        return tuple(out)


def _check_domain(domain: object) -> tuple[float, float]:
    """``domain`` as ``(a, b)``, two finite numbers with a < b."""
    if not isinstance(domain, (tuple, list, np.ndarray)) or len(domain) != 2:
        raise InvalidInputError(f"path.domain: expected (a, b), got {domain!r:.60}",
                                field="path.domain")
    a, b = (as_scalar(v, "path.domain", max_abs=MAX_MAGNITUDE) for v in domain)
    if not a < b:
        raise InvalidInputError(f"path.domain: expected a < b, got ({a:g}, {b:g})",
                                field="path.domain")
    return a, b


def path_from(obj: Any, domain: tuple[float, float] | None = None, *,
              check: bool = True) -> MappedPath:
    """A kinoreach path from another library's path object or from three callables.

    Parameters
    ----------
    obj
        One of

        * a SciPy :class:`~scipy.interpolate.PPoly` (:class:`~scipy.interpolate.CubicSpline`,
          ...) or :class:`~scipy.interpolate.BSpline` with values ``(nv,)`` per point;
          it must be twice continuously differentiable (checked: q, q' and q'' may not
          jump at a breakpoint; a BSpline's knot multiplicities must leave it C²);
        * a toppra path (``toppra.SplineInterpolator`` or any
          ``toppra.interpolator.AbstractGeometricPath``, evaluated as ``path(x, order)``);
        * a tuple ``(q, dq, ddq)`` of vectorised callables, ``f(x) -> (n, nv)`` for
          ``x`` of shape ``(n,)``, which needs ``domain``; the derivatives are checked
          against central differences of q and dq unless ``check=False``.
    domain
        ``(a, b)`` of the user's parameter mapped to s ∈ [0, 1]; defaults to the
        object's own interval (its breakpoints' or knots' span, toppra's
        ``path_interval``).

    Returns
    -------
    MappedPath
        With ``domain``, ``scale = b − a``, :meth:`~MappedPath.to_user` /
        :meth:`~MappedPath.from_user` (ẋ = scale · ṡ), and the source's breakpoints
        in (0, 1) as known kinks.

    Raises
    ------
    InvalidInputError
        ``path``: an unsupported object, a path that is not C², a bad domain, or
        derivatives that do not match q.
    """
    from scipy.interpolate import BSpline, PPoly

    if isinstance(obj, BSpline):
        return _from_bspline(obj, domain)
    if isinstance(obj, PPoly):
        return _from_ppoly(obj, domain, f"scipy {type(obj).__name__}")
    if any(c.__module__.split(".")[0] == "toppra" for c in type(obj).__mro__):
        return _from_toppra(obj, domain)
    if isinstance(obj, (tuple, list)) and len(obj) == 3 and all(callable(f) for f in obj):
        if domain is None:
            raise InvalidInputError(
                "path.domain: three callables (q, dq, ddq) need domain=(a, b)",
                field="path.domain")
        a, b = _domain(domain, None)
        probe = np.asarray(obj[0](np.array([a, b])), dtype=float)
        nv = probe.shape[1] if probe.ndim == 2 else 1
        path = MappedPath(obj[0], obj[1], obj[2], (a, b), nv, source="callables",
                          taylor_outside=True)
        if check:
            _check_derivatives(path)
        return path
    raise InvalidInputError(
        f"path: cannot make a path from {type(obj).__name__}; expected a scipy PPoly / "
        "CubicSpline / BSpline, a toppra path, or callables (q, dq, ddq) with domain=(a, b)",
        field="path")


def _domain(domain: tuple[float, float] | None, own: tuple[float, float] | None) -> tuple[float, float]:
    """The validated ``(a, b)``: ``domain`` if given (inside ``own`` if known), else ``own``."""
    if domain is None:
        assert own is not None
        domain = own
    try:
        a, b = (as_scalar(v, "path.domain") for v in domain)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"path.domain: expected (a, b), got {domain!r}",
                                field="path.domain") from exc
    if not b > a:
        raise InvalidInputError(f"path.domain: expected a < b, got ({a:g}, {b:g})",
                                field="path.domain")
    if own is not None and (a < own[0] or b > own[1]):
        raise InvalidInputError(
            f"path.domain: ({a:g}, {b:g}) is outside the object's interval "
            f"({own[0]:g}, {own[1]:g})", field="path.domain")
    return a, b


def _from_ppoly(pp: PPoly, domain: tuple[float, float] | None, source: str) -> MappedPath:
    from scipy.interpolate import PPoly

    c = np.asarray(pp.c, dtype=float)
    if c.ndim not in (2, 3):
        raise InvalidInputError(f"path: {source} values must be vectors, got c.shape {c.shape}",
                                field="path")
    if c.ndim == 2:
        c = c[:, :, None]
    x = np.asarray(pp.x, dtype=float)
    _check_c2_ppoly(c, x, source)
    poly = PPoly(c, x, extrapolate=True)  # the cache samples slightly beyond the ends
    d1, d2 = poly.derivative(1), poly.derivative(2)
    a, b = _domain(domain, (float(x[0]), float(x[-1])))
    return MappedPath(poly, d1, d2, (a, b), c.shape[2], breakpoints=x[1:-1], source=source)


def _check_c2_ppoly(c: Array, x: Array, source: str) -> None:
    """Raise unless q, q', q'' are continuous at the interior breakpoints of the
    piecewise polynomial with coefficients ``c`` (highest power first) on ``x``."""
    k = c.shape[0] - 1
    h = np.diff(x)[:-1]  # widths of the pieces left of each interior breakpoint
    for d in range(3):
        if d > k:
            break
        # d-th derivative of the left piece at its right end, of the right piece at 0
        powers = np.arange(k - d, -1, -1)
        coeff = np.array([factorial(p + d) / factorial(p) for p in powers])
        left = np.einsum("p,pmj,pm->mj", coeff, c[: k + 1 - d, :-1], h[None, :] ** powers[:, None])
        right = factorial(d) * c[k - d, 1:]
        scale = max(np.abs(left).max(initial=0.0), np.abs(right).max(initial=0.0), 1e-300)
        jump = np.abs(left - right) / scale
        if jump.size and jump.max() > PATH_C2_RTOL:
            m, j = np.unravel_index(int(np.argmax(jump)), jump.shape)
            what = ("q", "dq", "ddq")[d]
            raise InvalidInputError(
                f"path: {source} is not twice continuously differentiable: {what} of "
                f"column {j} jumps by {abs(left[m, j] - right[m, j]):.3g} at the breakpoint "
                f"x = {x[m + 1]:.6g}; kinoreach needs a C2 path (e.g. a cubic spline)",
                field="path")


def _from_bspline(spl: BSpline, domain: tuple[float, float] | None) -> MappedPath:
    from scipy.interpolate import BSpline

    t, k = np.asarray(spl.t, dtype=float), int(spl.k)
    c = np.asarray(spl.c, dtype=float)
    if c.ndim not in (1, 2):
        raise InvalidInputError(f"path: BSpline values must be vectors, got c.shape {c.shape}",
                                field="path")
    n = t.size - k - 1
    lo, hi = float(t[k]), float(t[n])
    inner, counts = np.unique(t[k + 1:n], return_counts=True)
    inner_mask = (inner > lo) & (inner < hi)
    inner, counts = inner[inner_mask], counts[inner_mask]
    # at a knot of multiplicity m a degree-k B-spline is C^(k - m)
    if np.any(k - counts < 2):
        i = int(np.argmax(k - counts < 2))
        raise InvalidInputError(
            f"path: the BSpline (degree {k}) is only C{max(k - counts[i], -1)} at its knot "
            f"x = {inner[i]:.6g} (multiplicity {counts[i]}); kinoreach needs a C2 path "
            "(degree >= 3 with simple interior knots)", field="path")
    spl = BSpline(t, c, k, extrapolate=True)
    nv = 1 if c.ndim == 1 else c.shape[1]
    a, b = _domain(domain, (lo, hi))
    return MappedPath(spl, spl.derivative(1), spl.derivative(2), (a, b), nv,
                      breakpoints=inner, source=f"scipy BSpline (degree {k})")


def _from_toppra(path: Any, domain: tuple[float, float] | None) -> MappedPath:
    from scipy.interpolate import PPoly
    from toppra.interpolator import AbstractGeometricPath, SplineInterpolator

    if isinstance(path, SplineInterpolator) and isinstance(getattr(path, "cspl", None), PPoly):
        return _from_ppoly(path.cspl, domain, "toppra SplineInterpolator")
    if not isinstance(path, AbstractGeometricPath):
        raise InvalidInputError(
            f"path: {type(path).__name__} is not a toppra AbstractGeometricPath", field="path")
    own = tuple(float(v) for v in np.asarray(path.path_interval, dtype=float))
    a, b = _domain(domain, own)  # type: ignore[arg-type]
    try:
        bps = np.asarray(path.waypoints[0], dtype=float)
    except (AttributeError, NotImplementedError, TypeError, IndexError):
        bps = np.empty(0)

    def order(i: int) -> Callable[[Array], Array]:
        def f(x: Array) -> Array:
            return np.asarray(path(x, i), dtype=float)
        return f

    mapped = MappedPath(order(0), order(1), order(2), (a, b), int(path.dof),
                        breakpoints=bps[1:-1] if bps.ndim == 1 else (),
                        source=f"toppra {type(path).__name__}", taylor_outside=True)
    _check_derivatives(mapped)
    return mapped


def _check_derivatives(path: MappedPath, samples: int = 101) -> None:
    """Raise unless dq and ddq of ``path`` match central differences of q and dq."""
    h = 1e-5
    s = np.linspace(2 * h, 1.0 - 2 * h, samples)  # inside the domain: no extrapolation
    q, dq, ddq = path.evaluate(s)
    if q.shape != (samples, path.nv) or not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))
                                             and np.all(np.isfinite(ddq))):
        raise InvalidInputError(
            f"path: {path.source} must return finite arrays of shape (n, {path.nv}) on the "
            f"domain {path.domain}", field="path")
    qp, dqp, _ = path.evaluate(s + h)
    qm, dqm, _ = path.evaluate(s - h)
    for name, exact, approx in (("dq", dq, (qp - qm) / (2 * h)), ("ddq", ddq, (dqp - dqm) / (2 * h))):
        err = np.abs(exact - approx).max() / (np.abs(exact).max() + 1.0)
        if err > PATH_DERIVATIVE_RTOL:
            raise InvalidInputError(
                f"path: {name} of {path.source} does not match the derivative of "
                f"{'q' if name == 'dq' else 'dq'} (relative difference {err:.3g}); pass the "
                "derivatives with respect to the same parameter x", field="path")
