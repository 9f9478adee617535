"""Exceptions raised by mpcgen.

Every exception derives from :class:`MpcgenError` and from the builtin that
describes the kind of mistake (``ValueError``, ``TypeError``, ...), so callers
can catch either.  Messages name the file, field or value at fault and what was
expected; the command-line interface prints them as one line and exits with
code 2.
"""

__all__ = [
    "MpcgenError",
    "ModelError",
    "ModelLoadError",
    "ParameterError",
    "DimensionError",
    "EquilibriumError",
    "LTIError",
    "GPCDesignError",
    "ProblemError",
    "StudyError",
    "QPDefinitionError",
    "QPError",
    "QPBackendError",
    "CodegenError",
    "BuildError",
    "BenchError",
    "NoQPError",
    "FolderError",
]


class MpcgenError(Exception):
    """Base class of all errors raised on purpose by mpcgen."""


class ModelError(MpcgenError, ValueError):
    """A model is inconsistent (undeclared symbol, wrong size, MX instead of SX...)."""


class ModelLoadError(ModelError):
    """A model file cannot be imported or does not define ``make_model``."""


class ParameterError(ModelError):
    """An unknown parameter name, or a parameter value that is not a finite number."""


class DimensionError(MpcgenError, ValueError):
    """An array does not have the shape an argument needs."""


class EquilibriumError(MpcgenError, ValueError):
    """No equilibrium was found, or the Jacobian at the solution is singular."""


class LTIError(MpcgenError, ValueError):
    """A linear system is unsuitable for the requested operation."""


class GPCDesignError(MpcgenError, ValueError):
    """A horizon or weight of a predictive controller is out of range."""


class ProblemError(MpcgenError, ValueError):
    """A problem file is missing, not TOML, or does not follow the schema."""


class StudyError(MpcgenError, ValueError):
    """A study file that cannot be read, or a run whose overrides do not make a valid problem."""


class QPDefinitionError(MpcgenError, ValueError):
    """Constraints or weights that do not define a strictly convex, consistent QP."""


class QPError(MpcgenError, ValueError):
    """A QP workspace cannot be built, or an argument of :func:`mpcgen.qp.solve` is unusable.

    Raised for problems of the *setup* (H not symmetric positive definite, NaN
    or Inf in H or A, default bounds with ``lo > hi``) and for programming
    errors in a call (``max_iter`` negative, ``tol`` not a finite number >= 0).
    Wrong shapes raise :class:`DimensionError`.  Bad *data* passed to the
    solver (NaN in ``f``, ``lo > hi``) never raises: it gives the status
    ``INVALID``.
    """


class QPBackendError(MpcgenError, ImportError):
    """A QP backend named by a problem file or a caller is not installed."""


class CodegenError(MpcgenError, ValueError):
    """A controller or option that code generation cannot handle, or a failed write."""


class BuildError(MpcgenError, RuntimeError):
    """The C compiler is missing or rejected the generated code."""


class BenchError(MpcgenError, RuntimeError):
    """A benchmark driver failed to compile or run, or wrote an unreadable file."""


class NoQPError(MpcgenError, ValueError):
    """The problem's controller solves no QP, so there is nothing to benchmark."""


class FolderError(MpcgenError, RuntimeError):
    """An output folder that mpcgen did not write, or that cannot be written."""
