"""Certified worst cases of the generated QP solver over a parameter box.

:mod:`mpcgen.certify.partition` partitions the parameter box into the regions
where the cold-started dual active-set method takes one path and bounds its
iterations exactly; :mod:`mpcgen.certify.parameters` maps a problem file's
``[certify]`` box onto a controller's QP parameter; :mod:`mpcgen.certify.wcet`
turns the bound into instructions and Cortex-M4F ticks.
"""

from .partition import (
    EMPTY_RADIUS,
    AffineQP,
    CertifyError,
    Leaf,
    Partition,
    certify_dual,
)

__all__ = ["AffineQP", "CertifyError", "Leaf", "Partition", "certify_dual", "EMPTY_RADIUS"]
