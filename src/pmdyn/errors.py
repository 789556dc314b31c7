"""Exceptions of pmdyn.

Singularities and bad input are errors, not NaNs: every exception names its cause
(the offending parameter, leg, time, pose or condition number).
"""


class PmdynError(Exception):
    """Base class of every pmdyn error."""


class ParameterError(PmdynError, ValueError):
    """A mechanical parameter is invalid (negative mass, inertia not positive definite, degenerate geometry)."""


class KinematicsError(PmdynError, ValueError):
    """A pose is unreachable or invalid, or a kinematic solve failed (names the leg and the reason)."""


class SingularityError(PmdynError, ArithmeticError):
    """A matrix that must be inverted is (numerically) singular.

    Attributes give the context: ``time`` (s, may be None), ``cond`` (condition number),
    ``det`` (determinant, may be None), ``matrix`` (its name) and ``state`` (the state vector, may be None).
    """

    def __init__(self, message, *, matrix=None, cond=None, det=None, time=None, state=None):
        super().__init__(message)
        self.matrix = matrix
        self.cond = cond
        self.det = det
        self.time = time
        self.state = state


class SimulationError(PmdynError, RuntimeError):
    """An integration could not continue; ``partial`` holds the trajectory computed so far."""

    def __init__(self, message, *, partial=None, cause=None):
        super().__init__(message)
        self.partial = partial
        self.cause = cause


class InputError(ParameterError):
    """An argument of a public function is invalid: wrong shape or type, not finite, out of range, or an
    option that does not apply. ``argument`` names it in the caller's terms (e.g. ``xdot0[2]``)."""

    def __init__(self, message, *, argument=None):
        super().__init__(message)
        self.argument = argument


class PoseError(InputError, KinematicsError):
    """A pose argument or one of its rates (``x0``, ``xdot``, ``xddot``) is invalid: wrong shape or not finite.
    Both an :class:`InputError` and a :class:`KinematicsError` (what the kinematics raised for it before)."""


class IntegrationError(SimulationError):
    """An integration that makes no progress: a tolerance below what double precision can give, a step
    size collapsing, or a step budget that cannot be met. ``time``, ``step`` and ``tolerance`` give the
    context (each may be None); ``partial`` holds the trajectory so far."""

    def __init__(self, message, *, partial=None, cause=None, time=None, step=None, tolerance=None):
        super().__init__(message, partial=partial, cause=cause)
        self.time, self.step, self.tolerance = time, step, tolerance


class Interrupted(SimulationError, KeyboardInterrupt):
    """The user interrupted a run (Ctrl-C). Still a :class:`KeyboardInterrupt`, so an interrupt keeps
    ending the program or the notebook cell; ``partial`` holds the samples computed so far."""


class CacheError(PmdynError, OSError):
    """A generated artefact in the cache is corrupt or cannot be loaded, even after one rebuild."""


class CompilerError(PmdynError, RuntimeError):
    """The C compiler failed on generated code (the message holds the end of its output)."""


class PmdynWarning(UserWarning):
    """A notice: pmdyn recovered from a problem (a rebuilt cache entry, a fallback) and says what it did."""
