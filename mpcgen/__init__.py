"""mpcgen: a symbolic-numeric optimal control compiler.

A plant written as a CasADi model is brought to an equilibrium, linearised
(symbolically and numerically), discretised, and turned into predictive
controllers and embedded C.  The public names are re-exported here.
"""

from .errors import (DimensionError, EquilibriumError, LTIError, ModelError, ModelLoadError,
                     MpcgenError, ParameterError)
from .model import Model, ModelBuilder, Parameter, Variable, load_model
from .equilibrium import OperatingPoint, find_equilibrium, operating_point
from .lti import (ContinuousLTI, DiscreteLTI, controllable_canonical, discretize,
                  similarity_transform, ss, ss_to_tf, tf_to_ss)
from .linearize import SymbolicLinearization, linearize, symbolic_linearization

__version__ = "0.1.0"

__all__ = [
    "MpcgenError", "ModelError", "ModelLoadError", "ParameterError", "DimensionError",
    "EquilibriumError", "LTIError",
    "Model", "ModelBuilder", "Parameter", "Variable", "load_model",
    "OperatingPoint", "find_equilibrium", "operating_point",
    "ContinuousLTI", "DiscreteLTI", "ss", "discretize", "controllable_canonical",
    "similarity_transform", "ss_to_tf", "tf_to_ss",
    "SymbolicLinearization", "linearize", "symbolic_linearization",
    "__version__",
]
