"""Quadratic programming for mpcgen: a dense Goldfarb-Idnani dual active-set solver.

:mod:`mpcgen.qp.solver` is the pure-numpy reference of the solver that the C99
code generator ports line by line (fixed sizes, no allocation during a solve,
bounded loops, deterministic tie-breaking).
"""

from .solver import (DEFAULT_DEP_TOL, DEFAULT_TOL, EQUAL, LOWER, UPPER, QPError, QPResult, QPStatus,
                     QPWorkspace, solve)

__all__ = ["QPWorkspace", "QPResult", "QPStatus", "QPError", "solve",
           "LOWER", "UPPER", "EQUAL", "DEFAULT_TOL", "DEFAULT_DEP_TOL"]
