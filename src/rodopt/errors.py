"""Exceptions raised by rodopt.

Every error a user can provoke with bad input is a :class:`RodoptError`, and
every input error is also a :class:`ValueError`, so ``except ValueError``
keeps working for callers that do not know rodopt. Messages name the field
and the offending value ("expected ..., got ...").
"""

__all__ = [
    "RodoptError",
    "InputError",
    "InfeasibleError",
    "SolverError",
    "SceneError",
    "StudyError",
]


class RodoptError(ValueError):
    """Base class of every error rodopt raises on purpose."""


class InputError(RodoptError):
    """An argument has the wrong shape, type, sign or a non-finite value."""


class InfeasibleError(RodoptError):
    """The requested bounds or constraints admit no solution."""


class SolverError(RodoptError):
    """A numerical solver did not converge, or what it reached is no answer (a formulation
    by name whose optimum is an unstable equilibrium, status ``"unstable optimum"``, where a
    stable one was asked for); no result is returned.

    Attributes
    ----------
    stats : dict
        Whatever the solver reported (status, iterations, time).
    """

    def __init__(self, message, stats=None):
        super().__init__(message)
        self.stats = dict(stats or {})


class SceneError(InputError):
    """A scene file is malformed; the message names the file and the field."""


class StudyError(SceneError):
    """A study file or its sources are malformed; the message names the file and the field."""
