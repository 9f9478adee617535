"""The intermediate representation between a designed controller and its C templates.

:func:`controller_ir` takes the controller of a built problem and extracts
everything constant (gains, observer and plant matrices) into a
:class:`ControllerIR`: sizes, flags and named arrays.  Supported now: the
unconstrained optimal GPC (state or Kalman output feedback, with or without
its 2-DOF integrator) and static state feedback (``pd``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import MpcgenError

__all__ = ["CodegenError", "ControllerIR", "controller_ir"]


class CodegenError(MpcgenError, ValueError):
    """A controller or option that code generation cannot handle, or a failed write."""


@dataclass
class ControllerIR:
    """Everything the templates need, with no reference to the Python objects.

    Attributes
    ----------
    kind : str
        ``"ogpc"`` or ``"pd"``.
    kind_comment : str
        One line for comments and the README.
    nx, nu, ny, N, d : int
    measures : str
        ``"state"`` or ``"output"``.
    observer, integrator : bool
    arrays : dict of str to ndarray
        Named constant matrices (``Phi``, ``F``, ``C``, and ``A, B, K`` with
        the observer, ``Et, Jt, EBPhi`` with the integrator).
    plant : dict of str to ndarray
        A, B, C of the discrete design model (for the demo).
    names : dict
        State, input and output names.
    u_op : list of float
        The operating-point input (added by the caller).
    """

    kind: str
    kind_comment: str
    nx: int
    nu: int
    ny: int
    N: int
    d: int
    measures: str
    observer: bool
    integrator: bool
    arrays: dict = field(default_factory=dict)
    plant: dict = field(default_factory=dict)
    names: dict = field(default_factory=dict)
    u_op: list = field(default_factory=list)

    @property
    def nr(self):
        """Set points per call: r(t) ... r(t+N)."""
        return (self.N + 1) * self.ny

    @property
    def nrr(self):
        """Length of R(t+d)."""
        return (self.N - self.d + 1) * self.ny

    @property
    def roff(self):
        """Offset of R(t+d) in r."""
        return self.d * self.ny

    @property
    def nmeas(self):
        """Length of the measurement."""
        return self.nx if self.measures == "state" else self.ny


def controller_ir(built):
    """Build the IR of a :class:`~mpcgen.problem.BuiltProblem`'s controller.

    Raises
    ------
    CodegenError
        For controllers that code generation does not support yet.
    """
    from ..control import OptimalGPC
    from ..sim import StaticFeedback

    c = built.controller
    sysd = built.sysd
    names = {"states": list(sysd.state_names), "inputs": list(sysd.input_names),
             "outputs": list(sysd.output_names)}
    plant = {"A": sysd.A, "B": sysd.B, "C": sysd.C}
    u_op = [float(v) for v in built.op.u] if built.model.nu == sysd.nu else [0.0] * sysd.nu
    if isinstance(c, OptimalGPC):
        arrays = {"Phi": c.Phi, "F": c.F, "C": sysd.C}
        if c.observer is not None:
            arrays.update({"A": sysd.A, "B": sysd.B, "K": c.observer.K})
        if c.Jtilde is not None:
            arrays.update({"Et": c.Etilde, "Jt": c.Jtilde, "EBPhi": c.Etilde @ sysd.B @ c.Phi})
        parts = [f"optimal GPC (seed 000), N = {c.N}, d = {c.d}"]
        if c.Jtilde is not None:
            parts.append(f"2-DOF integrator xi = {c.xi:g}")
        parts.append("Kalman predictor" if c.observer is not None else "state feedback")
        return ControllerIR("ogpc", ", ".join(parts), sysd.nx, sysd.nu, sysd.ny, c.N, c.d,
                            "state" if c.observer is None else "output", c.observer is not None,
                            c.Jtilde is not None, arrays, plant, names, u_op)
    if isinstance(c, StaticFeedback):
        if c.measures != "state":
            raise CodegenError("code generation supports static state feedback only")
        Kr = np.zeros((sysd.nu, sysd.ny)) if c.Kr is None else c.Kr
        arrays = {"Phi": Kr, "F": c.K, "C": sysd.C}
        return ControllerIR("pd", "static state feedback u = Kr r(t) - K x", sysd.nx, sysd.nu, sysd.ny, 0, 0,
                            "state", False, False, arrays, plant, names, u_op)
    raise CodegenError(
        f"{built.path}: code generation does not support the {type(c).__name__} controller yet "
        "(supported: the unconstrained optimal GPC and static state feedback; the constrained "
        "QP controllers need the C port of the QP solver)")
