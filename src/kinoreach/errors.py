"""Exceptions raised by kinoreach.

Every error kinoreach raises on purpose derives from :class:`KinoreachError`, so
callers can catch the whole family at once. Messages name the offending field and
value.
"""

from __future__ import annotations


class KinoreachError(Exception):
    """Base class of all kinoreach errors."""


class InvalidInputError(KinoreachError, ValueError):
    """An argument has the wrong shape, type, or value (NaN, negative limit, ...).

    Parameters
    ----------
    message
        The one-line message; by convention it starts with ``"<field>: "``.
    field
        The dotted name of the offending argument or file field (e.g.
        ``"target.sd_min"``), kept as data so callers never parse the message.
    """

    def __init__(self, message: str, *, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field


class AssumptionError(InvalidInputError):
    """A path or limit breaks one of the paper's assumptions (e.g. Assumption 1)."""


class UnknownRobotError(InvalidInputError, KeyError):
    """A robot name is not known to kinoreach or example-robot-data."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class InfeasibleError(KinoreachError):
    """The problem has no solution: X is empty somewhere, the target is outside X,
    or the reach-avoid set is empty."""


class IntegrationError(KinoreachError):
    """The ODE integrator failed (step size underflow, non-finite dynamics)."""


class LimitWarning(UserWarning):
    """A trajectory exceeds a limit of the robot that its problem was told to leave off
    (``joint_velocity_limits=None``, as in the paper's torque-only experiment)."""
