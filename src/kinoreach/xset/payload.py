"""A payload of uncertain mass in X: the heavy end's torque rows beside the light end's,
and the speed limits that depend on the mass evaluated at both ends.

:mod:`kinoreach.model.payload` shows why the two ends of the mass range are enough: the
robust X is the intersection of the ends' sets. A :class:`~kinoreach.Problem` of a robot
with a :class:`~kinoreach.model.payload.PayloadRange` evaluates its own dynamics at m_lo
(the robot's model) and a :class:`PayloadEnd` at m_hi; its
:class:`~kinoreach.xset.rows.AffineRows` stack both ends' torque rows, so D, A (eqs.
(2)–(4)) and every pair of C_u (eq. (7)) hold at both. :func:`binding_end` says which end
bounds a state.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..errors import InvalidInputError
from ..model.dynamics import PathDynamics, PathSample
from ..model.limits import SpeedLimit
from ..model.path import Path
from ..model.payload import PayloadRange
from .rows import AffineRows, row_end

__all__ = ["BothEnds", "PayloadEnd", "binding_end", "binding_shares", "robust_speed_limits"]

Array = NDArray[np.float64]


class PayloadEnd:
    """The projected dynamics of the robot with its payload at m_hi, along the path
    (the certified cache where it converges, else RNEA: :class:`PathDynamics`)."""

    def __init__(self, payload: PayloadRange, path: Path, cache_tol: float | None) -> None:
        self.payload = payload
        self.model = payload.models[1]
        self.data = self.model.createData()
        self.dynamics = PathDynamics(self.model, self.data, path, cache_tol)

    def sample(self, s: Array) -> PathSample:
        """The heavy end's sample at ``s`` (checked in [0, 1] by the caller)."""
        return self.dynamics.sample(s)


class BothEnds(SpeedLimit):
    """A speed limit affine in the payload's mass (rule 9, ``"affine"``) at both ends of
    its range: ṡ² below both ends' upper bounds, above both lower ones."""

    def __init__(self, inner: SpeedLimit, end: PayloadEnd) -> None:
        self.inner, self.end = inner, end
        self.name = inner.name
        self.n_upper, self.n_lower = inner.n_upper, inner.n_lower

    def bind(self, model: pin.Model) -> None:
        self.inner.bind(model)

    def upper_sq(self, model: pin.Model, data: pin.Data, sample: PathSample) -> Array:
        heavy = self.end.sample(sample.s)
        return np.minimum(self.inner.upper_sq(model, data, sample),
                          self.inner.upper_sq(self.end.model, self.end.data, heavy))

    def lower_sq(self, model: pin.Model, data: pin.Data, sample: PathSample) -> Array:
        heavy = self.end.sample(sample.s)
        return np.maximum(self.inner.lower_sq(model, data, sample),
                          self.inner.lower_sq(self.end.model, self.end.data, heavy))

    def breakpoints(self) -> Array:
        return self.inner.breakpoints()

    def describe(self) -> dict[str, object]:
        return {**self.inner.describe(), "payload": "both ends"}


def robust_speed_limits(limits: Sequence[SpeedLimit], end: PayloadEnd) -> list[SpeedLimit]:
    """``limits`` for a payload range: those of the path alone as they are, those affine
    in the mass at both ends (:class:`BothEnds`).

    Raises
    ------
    InvalidInputError
        ``limits``: a speed limit that does not say how it depends on the mass (its
        class attribute ``payload`` is None), named by its class.
    """
    out: list[SpeedLimit] = []
    for lim in limits:
        name = getattr(lim, "name", "limit")
        if lim.payload == "independent":
            out.append(lim)
        elif lim.payload == "affine":
            out.append(BothEnds(lim, end))
        else:  # the speed limits of every argument (limits=, extra_limits=, ...) together
            raise InvalidInputError(
                f"limits: the speed limit {type(lim).__name__} (its {name}) does not say how "
                f"it depends on the payload's mass (class attribute payload = 'independent' "
                f"or 'affine'); a robot with a payload mass range {list(end.payload.mass)} "
                "cannot hold it for every mass", field="limits")
    return out


def binding_end(D_i: Array, A_i: Array, bound: str, rows: AffineRows, payload: PayloadRange
                ) -> list[str]:
    """Per state, what binds s̈'s ``bound`` (``"D"``: the largest of the rows' D_i,
    ``"A"``: the smallest A_i, eqs. (2)–(3)): the end of the mass range whose torque row
    it is (:meth:`~kinoreach.model.payload.PayloadRange.labels`), ``"joint
    acceleration"`` for an acceleration row, ``"none"`` where no row bounds it."""
    cand = D_i if bound == "D" else -A_i
    k = np.argmax(cand, axis=1)
    labels = payload.labels()
    finite = np.isfinite(cand[np.arange(k.size), k])
    ends = [row_end(rows, i) for i in k.tolist()]
    return [("none" if not f else "joint acceleration" if e is None else labels[e])
            for e, f in zip(ends, finite.tolist())]


def binding_shares(labels: Sequence[str]) -> dict[str, float]:
    """The share of each label in ``labels`` (:func:`binding_end`'s), largest first."""
    names, counts = np.unique(np.asarray(labels, dtype=str), return_counts=True)
    order = np.argsort(-counts, kind="stable")
    return {str(names[k]): round(float(counts[k]) / max(len(labels), 1), 4) for k in order}
