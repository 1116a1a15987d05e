"""Projection of the Lagrangian dynamics onto a path (Section II of the paper).

With q = q(s), q̇ = q'(s) ṡ and q̈ = q'(s) s̈ + q''(s) ṡ², the dynamics
M_L(q) q̈ + C_L(q, q̇) q̇ + g_L(q) = τ become

    M(s) s̈ + C(s) ṡ² + g(s) = τ,

    M(s) = M_L(q) q',   C(s) = M_L(q) q'' + C_L(q, q') q',   g(s) = g_L(q).

All three come from Pinocchio's recursive Newton–Euler algorithm:
g = RNEA(q, 0, 0), M = RNEA(q, 0, q') − g, C = RNEA(q, q', q'') − g.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .path import Path

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PathSample:
    """Path geometry and projected dynamics at the points ``s`` (each ``(n, nv)``)."""

    s: Array
    q: Array
    dq: Array
    ddq: Array
    M: Array
    C: Array
    g: Array

    def __len__(self) -> int:
        return int(self.s.shape[0])


def project(model: pin.Model, data: pin.Data, path: Path, s: Array) -> PathSample:
    """Evaluate the path and its projected dynamics M(s), C(s), g(s) at ``s``."""
    q, dq, ddq = path.evaluate(s)
    n, nv = q.shape
    M = np.empty((n, nv))
    C = np.empty((n, nv))
    g = np.empty((n, nv))
    zero = np.zeros(nv)
    rnea = pin.rnea
    for k in range(n):
        qk = q[k]
        gk = rnea(model, data, qk, zero, zero)
        g[k] = gk
        M[k] = rnea(model, data, qk, zero, dq[k]) - gk
        C[k] = rnea(model, data, qk, dq[k], ddq[k]) - gk
    return PathSample(s=s, q=q, dq=dq, ddq=ddq, M=M, C=C, g=g)
