"""Controllers: the optimal GPC of seed 000 and Clarke's GPC (seeds 000 and 001)."""

from .clarke import ClarkeGPC, ControllerPolynomials, GPCDesignError, diophantine, diophantine_all
from .ogpc import KalmanPredictor, OptimalGPC, pole_loci, stabilizing_lambda_range, steady_state_gains

__all__ = ["OptimalGPC", "KalmanPredictor", "pole_loci", "stabilizing_lambda_range", "steady_state_gains",
           "ClarkeGPC", "ControllerPolynomials", "GPCDesignError", "diophantine", "diophantine_all"]
