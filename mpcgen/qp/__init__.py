"""Quadratic programming for mpcgen: a dense Goldfarb-Idnani dual active-set solver, and a bound-row
method (:mod:`mpcgen.qp.box`: primal-dual active sets with an exact range-space dual stage).

:mod:`mpcgen.qp.solver` is the pure-numpy reference of the solver that the C99
code generator ports line by line (fixed sizes, no allocation during a solve,
bounded loops, deterministic tie-breaking); :mod:`mpcgen.qp.box` is the
reference of its C port (``mpcgen_box.c``), :mod:`mpcgen.qp.opcount` counts the
operations of both; :mod:`mpcgen.certify` bounds the solver's iterations over a
parameter box.
"""

from .solver import (DEFAULT_DEP_TOL, DEFAULT_TOL, EQUAL, LOWER, UPPER, QPError, QPResult, QPStatus,
                     QPWorkspace, solve)

from .box import BoxQPWorkspace, solve_box

__all__ = ["BoxQPWorkspace", "solve_box", "QPWorkspace", "QPResult", "QPStatus", "QPError", "solve",
           "LOWER", "UPPER", "EQUAL", "DEFAULT_TOL", "DEFAULT_DEP_TOL"]
