"""The named choices that the command line, the problem schema and the library share.

Kept free of heavy imports, so that ``mpcgen --help`` does not load numpy,
SciPy or CasADi to list them.
"""

__all__ = ["DISCRETIZATION_METHODS", "METHOD_ALIASES", "PRECISIONS", "TARGETS", "QP_BACKENDS", "DEFAULT_QP_BACKEND",
           "BACKEND_EXTRAS", "MAX_SOFT_WEIGHT", "soft_weight_problem"]

#: Discretisation methods of :func:`mpcgen.plant.lti.discretize`.
DISCRETIZATION_METHODS = ("zoh", "euler", "backward", "tustin", "prewarp")

#: Other names of the discretisation methods: python-control's ``c2d`` and scipy's ``cont2discrete``.
METHOD_ALIASES = {"bilinear": "tustin", "backward_diff": "backward", "forward_diff": "euler"}

#: Real types of the generated C.
PRECISIONS = ("double", "float")

#: Targets of the generated C: the host, or the host plus a bare-metal Cortex-M4F runner for QEMU.
TARGETS = ("host", "cortex-m4-qemu")

#: The QP backends mpcgen wraps itself (any other name goes to qpsolvers).
QP_BACKENDS = ("mpcgen", "osqp", "quadprog", "daqp")

#: The default Python backend of every QP controller: mpcgen's own exact solver, the reference of the C.
DEFAULT_QP_BACKEND = "mpcgen"

#: The pip extra that installs a backend that the core install does not have.
BACKEND_EXTRAS = {"quadprog": "solvers", "daqp": "solvers", "proxqp": "solvers", "proxsuite": "solvers",
                  "piqp": "solvers", "clarabel": "solvers"}

#: The largest accepted ``soft_weight``: with the slacks scaled by their channel's output
#: sensitivity the generated C (double) agrees with the Python reference sample for sample up to
#: 1e7 on the shipped soft problems (tests/test_hostile_input.py checks 1e6 and the refusal above
#: it); beyond, slack and input bounds tie at the rounding level and the iteration counts differ.
MAX_SOFT_WEIGHT = 1e6


def soft_weight_problem(value):
    """What is wrong with a numeric ``soft_weight``, or ``None``."""
    if value > MAX_SOFT_WEIGHT:
        return (f"soft_weight = {value:g} is beyond {MAX_SOFT_WEIGHT:g}, the largest weight for which the solver "
                "stays exact (slack and input bounds tie at the rounding level beyond it); an exact penalty needs "
                "only a weight above the hard bounds' largest multiplier ('auto' finds it for mpc)")
    return None
