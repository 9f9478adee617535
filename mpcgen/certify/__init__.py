"""Certified worst cases of the generated QP solver over a parameter box.

:mod:`mpcgen.certify.partition` partitions the parameter box into the regions
where the cold-started dual active-set method takes one path and bounds its
iterations exactly, :mod:`mpcgen.certify.partition_box` does the same for the
cold-started bound-row method (:mod:`mpcgen.qp.box`); :mod:`mpcgen.certify.parameters` maps a problem file's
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
from .partition_box import certify_box

__all__ = ["AffineQP", "CertifyError", "Leaf", "Partition", "certify_dual", "certify_box", "EMPTY_RADIUS"]
