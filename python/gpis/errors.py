"""The exceptions of the gpis module: one per category of the library's error contract
(solvers/include/gpis/error.h, docs/errors.md), each carrying the library's one-line message."""


class Error(Exception):
    """Base class of every error the gpis library reports."""


class UsageError(Error, ValueError):
    """A bad argument or parameter value (the CLI's exit code 2)."""


class InputError(Error, ValueError):
    """Malformed or non-finite data, an unreadable or malformed file (exit code 3)."""


class NumericalError(Error, ArithmeticError):
    """Not positive definite after the allowed jitter, no convergence, every start failed (exit code 4)."""


class IoError(Error, OSError):
    """An output that cannot be written (exit code 5)."""


class GpisWarning(UserWarning):
    """A warning of the library (an LML mismatch on loading a model, jitter added)."""
