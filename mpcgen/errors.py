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
