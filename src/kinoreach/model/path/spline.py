"""A C² cubic spline through joint waypoints: :class:`JointSpline`."""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.polynomial import Polynomial
from numpy.typing import ArrayLike, NDArray

from ..._util.validation import as_vector
from ...errors import InvalidInputError
from . import _waypoints
from ._waypoints import MAX_WAYPOINTS
from .base import Array, Path

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["DUPLICATE_RTOL", "KNOT_RULES", "MAX_WAYPOINTS", "JointSpline"]


#: two consecutive waypoints closer than this times the path's extent (the largest
#: range of a joint) are one point repeated: far above the round-off of a planner's
#: arithmetic, far below any motion a robot makes
DUPLICATE_RTOL = 1e-12


def _as_waypoints(waypoints: ArrayLike) -> Array:
    """``waypoints`` as a finite ``(m, nv)`` array, 2 <= m <= MAX_WAYPOINTS."""
    try:
        wp = np.asarray(waypoints, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError("path.waypoints: expected a 2-D array of numbers",
                                field="path.waypoints") from exc
    if wp.ndim != 2 or wp.shape[0] < 2 or wp.shape[1] < 1:
        raise InvalidInputError(
            f"path.waypoints: expected shape (m >= 2, nv >= 1), got {wp.shape}",
            field="path.waypoints")
    _waypoints.check_count(wp.shape[0], "path.waypoints", "has")
    if not np.all(np.isfinite(wp)):
        raise InvalidInputError("path.waypoints: values must be finite", field="path.waypoints")
    return wp


def _knot_argument(knots: str | ArrayLike | None,
                   s: ArrayLike | None) -> tuple[str | ArrayLike, str]:
    """``(knots, its field)`` from the ``knots`` and ``s`` arguments (given once)."""
    if s is not None:
        if not (isinstance(knots, str) and knots == "uniform") and knots is not None:
            raise InvalidInputError(
                f"path.s: give the knots once, as knots= or s= (got knots={knots!r} and s)",
                field="path.s")
        return s, "path.s"
    field = "path.knots" if not (knots is None or isinstance(knots, str)) else "path.s"
    return ("uniform" if knots is None else knots), field


def _distinct(wp: Array) -> NDArray[np.intp]:
    """Indices of the waypoints kept when consecutive repeats are dropped: the first of
    each run of repeats, except that the run ending the path keeps its last (the path
    still ends at the last waypoint given). A repeat would make the spline loop. If
    the waypoints are all one point, all are kept: a path that does not move, which
    Assumption 1 refuses (as it refuses ``JointLine(q, q)``)."""
    step = np.abs(np.diff(wp, axis=0)).max(axis=1)
    repeat = step <= DUPLICATE_RTOL * np.ptp(wp, axis=0).max()
    keep = np.flatnonzero(np.concatenate([[True], ~repeat]))
    if keep.size < 2:
        return np.arange(wp.shape[0])
    if repeat[-1]:
        keep[-1] = wp.shape[0] - 1
    return keep


def _knots(wp: Array, keep: NDArray[np.intp], knots: str | ArrayLike, field: str) -> tuple[str, Array]:
    """``(rule, s of each kept waypoint wp[keep])`` for the knot rule or array ``knots``
    (an array has one s per waypoint given)."""
    if isinstance(knots, str):
        if knots not in KNOT_RULES:
            raise InvalidInputError(
                f"path.knots: expected one of {list(KNOT_RULES)} or an array, got {knots!r}",
                field="path.knots")
        if knots == "uniform":
            return knots, np.linspace(0.0, 1.0, keep.size)
        step = np.linalg.norm(np.diff(wp[keep], axis=0), axis=1)
        if knots == "centripetal":
            step = np.sqrt(step)
        if not step.sum() > 0:  # repeats dropped, only a single point has no length
            raise InvalidInputError(
                f"path.knots: all {wp.shape[0]} waypoints are the same point "
                f"{wp[0].tolist()}, so {knots!r} knots are undefined; a path needs at least "
                "2 distinct waypoints", field="path.knots")
        cum = np.concatenate([[0.0], np.cumsum(step)])
        s = cum / cum[-1]
        s[-1] = 1.0
        return knots, s
    s = as_vector(knots, field, wp.shape[0])
    if s[0] != 0.0 or s[-1] != 1.0 or np.any(np.diff(s) <= 0):
        raise InvalidInputError(f"{field}: must increase strictly from 0 to 1, got {s.tolist()}",
                                field=field)
    gap = float(np.diff(s).min())
    if gap < KNOT_GAP_MIN:
        raise InvalidInputError(
            f"{field}: knots {gap:.3g} apart; at least {KNOT_GAP_MIN:g} (a piece that short "
            "makes the spline's derivatives overflow)", field=field)
    return "array", s[keep]


#: the closest two knots given as an array may be: a piece of length h has q'' ~ 1/h²
KNOT_GAP_MIN = 1e-12


#: the knot rules of :class:`JointSpline`
KNOT_RULES = ("uniform", "chord", "centripetal")
_BC_TYPES = ("not-a-knot", "natural", "clamped")


class JointSpline(Path):
    """A C² cubic spline through joint waypoints.

    Parameters
    ----------
    waypoints
        Shape ``(m, nv)``, 2 ≤ ``m`` ≤ :data:`MAX_WAYPOINTS` (10,000: the path
        dynamics cost grows with the knots; thin a denser trajectory to every k-th
        row).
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
        and :class:`kinoreach.Problem` refuses it as it is; :func:`kinoreach.retime`
        retimes it by its arc length,
        :class:`~kinoreach.model.path.arclength.ArcLengthPath`).
    s
        The knots as an array (the same as ``knots=array``).
    joint_names
        Names of the columns, e.g. from a CSV header (informational).

    Notes
    -----
    With a knot rule, a waypoint that repeats the one before it (to within
    :data:`DUPLICATE_RTOL` of the path's extent) is dropped, as time-optimal path
    followers do (a repeat would make the spline loop back on itself);
    :attr:`dropped_waypoints` and :attr:`notes` say so. With an array of knots a
    repeat is kept: at its own s it is a stop, which :class:`kinoreach.Problem`
    refuses (Assumption 1) naming the s. Waypoints that are all one point make a path
    that does not move (refused by Assumption 1 too; chord knots are undefined).

    Attributes
    ----------
    waypoints
        The waypoints the spline passes through, ``(m', nv)`` (those given, less
        the repeats).
    knots
        The s of each of them, ``(m',)``.
    knot_rule
        ``"uniform"``, ``"chord"``, ``"centripetal"`` or ``"array"``.
    dropped_waypoints
        Indices (0-based, into the waypoints given; for a file, its data rows) of the
        repeats dropped; empty if none.
    notes
        What was done to the waypoints given, for the caller to report.
    """

    def __init__(self, waypoints: ArrayLike, knots: str | ArrayLike | None = "uniform",
                 bc_type: str = "not-a-knot", *, s: ArrayLike | None = None,
                 joint_names: Sequence[str] = ()) -> None:
        wp = _as_waypoints(waypoints)
        knots, field = _knot_argument(knots, s)
        # given knots place a repeat at its own s: a stop the caller asked for (which
        # Assumption 1 refuses), not a repeat to drop
        keep = _distinct(wp) if isinstance(knots, str) else np.arange(wp.shape[0])
        self.knot_rule, self.knots = _knots(wp, keep, knots, field)
        self.dropped_waypoints = tuple(sorted(set(range(wp.shape[0])) - set(keep.tolist())))
        self.notes: tuple[str, ...] = () if not self.dropped_waypoints else (
            f"dropped the waypoints {list(self.dropped_waypoints)}: each repeats its neighbour "
            "(a repeated waypoint makes the spline loop)",)
        wp = wp[keep]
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
            ``path.waypoints_file``: the file cannot be read, is not a regular file or
            is larger than 16 MiB; ``path.waypoints``: not a 2-D array of finite numbers
            with 2 to :data:`MAX_WAYPOINTS` rows and ``robot.nv`` columns.
        """
        wp = _waypoints.array_waypoints(data, robot)
        names = tuple(robot.joint_names) if robot is not None else ()
        return cls(wp, knots, bc_type, joint_names=names)

    @classmethod
    def from_csv(cls, file: str | os.PathLike[str] | io.TextIOBase, robot: Robot | None = None,
                 *, knots: str | ArrayLike = "uniform", bc_type: str = "not-a-knot",
                 delimiter: str | None = None) -> JointSpline:
        """A spline through the waypoints of a CSV file (one waypoint per row), or of
        a JSON or ``.npy`` file.

        Parameters
        ----------
        file
            A path or an open text file. Empty lines and lines starting with ``#`` are
            skipped; the delimiter (``,``, ``;``, tab or space) is detected unless given.
            A path must name a regular file of at most 16 MiB
            (:data:`~kinoreach.model.path._waypoints.MAX_FILE_BYTES`). A file named
            ``*.json``, or whose text starts with ``[`` or ``{``, is read as JSON: a list
            of rows ``[[q0, q1, ...], ...]`` in the robot's joint order, or an object
            ``{"joint_names": [...], "waypoints": [[...], ...]}`` whose ``joint_names``
            (optional) act as a CSV header. A ``.npy`` file (by its contents) is read as
            by :meth:`from_array`.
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
            ``path.waypoints_file``: unreadable file, not a regular file (a device, a
            FIFO, a directory), larger than 16 MiB, JSON not of the two forms, missing /
            unknown / repeated joint names (named in the message), a cell that is not a
            number or not finite (row and column named), rows of different lengths,
            fewer than 2 or more than :data:`MAX_WAYPOINTS` waypoints, or a column
            count that is not the robot's; ``delimiter``: not one character.
        """
        wp, names = _waypoints.read_file(file, robot, delimiter)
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


