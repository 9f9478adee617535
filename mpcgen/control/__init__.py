"""Controllers: the optimal GPC of seed 000 and the laws built beside it."""

from .ogpc import KalmanPredictor, OptimalGPC, pole_loci, stabilizing_lambda_range, steady_state_gains

__all__ = ["OptimalGPC", "KalmanPredictor", "pole_loci", "stabilizing_lambda_range", "steady_state_gains"]
