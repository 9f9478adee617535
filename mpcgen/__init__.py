"""mpcgen: a symbolic-numeric optimal control compiler.

A plant written as a CasADi model is brought to an equilibrium, linearised
(symbolically and numerically), discretised, and turned into predictive
controllers and embedded C.  The public names are re-exported here and
imported on first use (``import mpcgen`` loads neither CasADi, SciPy nor
sympy; ``mpcgen.OptimalGPC`` does).

The README's "Python route" section shows the whole way from a model file to
a compiled controller called from Python.
"""

from importlib import import_module

__version__ = "0.1.0"

#: public name -> the module that defines it
_EXPORTS = {
    # errors
    "MpcgenError": "errors", "ModelError": "errors", "ModelLoadError": "errors", "ParameterError": "errors",
    "DimensionError": "errors", "EquilibriumError": "errors", "LTIError": "errors",
    # plant stages
    "Model": "plant.model", "ModelBuilder": "plant.model", "Parameter": "plant.model", "Variable": "plant.model", "load_model": "plant.loader",
    "OperatingPoint": "plant.equilibrium", "find_equilibrium": "plant.equilibrium", "operating_point": "plant.equilibrium",
    "ContinuousLTI": "plant.lti", "DiscreteLTI": "plant.lti", "ss": "plant.lti", "as_lti": "plant.lti",
    "discretize": "plant.lti",
    "controllable_canonical": "plant.lti", "similarity_transform": "plant.lti", "ss_to_tf": "plant.lti", "tf_to_ss": "plant.lti",
    "SymbolicLinearization": "plant.linearize", "linearize": "plant.linearize", "symbolic_linearization": "plant.linearize",
    "prediction_matrices": "plant.prediction",
    # controllers
    "OptimalGPC": "control.ogpc", "KalmanPredictor": "control.ogpc", "steady_state_gains": "control.ogpc",
    "ClarkeGPC": "control.clarke", "StronglyStableGPC": "control.strong_stability",
    "SelfTuningGPC": "control.strong_stability", "MPC": "control.mpc",
    "ConstrainedOGPC": "control.constrained", "SaturatedOGPC": "control.constrained",
    "ConstrainedClarkeGPC": "control.constrained_clarke", "StaticFeedback": "control.static", "lqr": "control.static",
    "Controller": "control.base",
    "Constraints": "qp.rows", "DenseQP": "qp.dense",
    # problems, simulation, code generation
    "load_problem": "app.problem", "build": "app.problem",
    "LinearPlant": "app.sim", "NonlinearPlant": "app.sim", "SimResult": "app.sim", "simulate": "app.sim",
    "generate": "codegen", "generate_problem": "codegen", "CController": "compiled", "build_library": "compiled",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'mpcgen' has no attribute {name!r}")
    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return __all__
