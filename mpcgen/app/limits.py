"""Size limits of a problem, checked from its dimensions before anything is designed.

A horizon of 5000 samples makes a dense QP of 5000 variables: minutes of
design, gigabytes of memory and a data file of a gigabyte, for a controller no
microcontroller could run.  :func:`check_size` estimates the size of the
design from the dimensions alone (the horizon, the control horizon, the numbers
of inputs, outputs and states, the constraint rows) and refuses a problem
beyond :class:`SizeLimits` with one line that says what to shorten, or which
``[limits]`` key of the problem file raises the limit.

The estimate counts the dense matrices mpcgen forms: the prediction matrices
(N ny x nz and N ny x nx), the Hessian (nz x nz), the constraint matrix
(nc x nz) and the parametric terms (nz x np, nc x np), in 8-byte reals, times
three for the temporaries of the design.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ProblemError

__all__ = ["SizeLimits", "SizeEstimate", "estimate_size", "check_size"]


@dataclass(frozen=True)
class SizeLimits:
    """The largest problem mpcgen designs without being asked to (``[limits]`` in a problem file).

    Attributes
    ----------
    horizon : int
        The longest prediction horizon, in samples.
    variables : int
        The most decision variables of the QP (control horizon times inputs, plus slacks).
    memory_mb : float
        The most memory the design's dense matrices may take, in MB.
    steps : int
        The longest simulation, in samples (``simulate --steps`` included).
    runs : int
        The most runs of a study on this problem (its settings times its seeds), counted before
        any is listed.
    """

    horizon: int = 1000
    variables: int = 1000
    memory_mb: float = 1024.0
    steps: int = 1_000_000
    runs: int = 10_000


@dataclass(frozen=True)
class SizeEstimate:
    """What a problem's design will hold (:func:`estimate_size`)."""

    horizon: int
    variables: int
    rows: int
    parameters: int
    memory_mb: float


def _control_horizon(c, horizon):
    blocks = getattr(c, "blocks", None)
    if blocks:
        return len(blocks)
    nu_h = getattr(c, "Nu", None)
    return horizon if nu_h is None else min(int(nu_h), horizon)


def estimate_size(controller, nx, nu, ny, constraints=None):
    """Estimate the size of a controller's design from its settings and the plant's dimensions.

    Parameters
    ----------
    controller : pydantic model
        The ``[controller]`` section.
    nx, nu, ny : int
        States, inputs and outputs of the discrete plant.
    constraints : pydantic model, optional
        The ``[constraints]`` section.

    Returns
    -------
    SizeEstimate
    """
    horizon = int(getattr(controller, "N", None) or getattr(controller, "N2", None) or 1)
    moves = _control_horizon(controller, horizon)
    nz = moves * nu
    rows = 0
    if constraints is not None:
        cons = constraints.model_dump() if hasattr(constraints, "model_dump") else dict(constraints)
        rows += sum(nz for k in ("u_min", "u_max", "du_min", "du_max") if cons.get(k) is not None)
        rows += sum(horizon * ny for k in ("y_min", "y_max") if cons.get(k) is not None)
        rows += sum(horizon * nx for k in ("x_min", "x_max") if cons.get(k) is not None)
        if cons.get("y_min") is not None or cons.get("y_max") is not None:
            nz += ny                                    # one slack per softened channel
    n_par = 2 * nx + 2 * ny + nu + horizon * ny
    reals = horizon * ny * (nz + nx) + nz * nz + rows * nz + (nz + rows) * n_par
    return SizeEstimate(horizon, nz, rows, n_par, 3 * 8 * reals / 1e6)


def _num(value):
    return f"{value:,}" if isinstance(value, int) else f"{value:,.0f}"


def check_size(controller, nx, nu, ny, constraints=None, limits=None, steps=None, where="problem"):
    """Refuse a problem beyond the size limits, before it is designed.

    Parameters
    ----------
    controller, nx, nu, ny, constraints
        As for :func:`estimate_size`.
    limits : SizeLimits, optional
        The limits (the defaults of :class:`SizeLimits` when omitted).
    steps : int, optional
        The simulation's length.
    where : str
        The file, for the message.

    Returns
    -------
    SizeEstimate

    Raises
    ------
    ProblemError
        One line naming the setting, the estimate, the limit and the ``[limits]`` key that raises it.
    """
    limits = limits or SizeLimits()
    est = estimate_size(controller, nx, nu, ny, constraints)
    key = "N" if getattr(controller, "N", None) is not None else "N2"

    def refuse(what, value, limit, name, unit=""):
        raise ProblemError(
            f"{where}: controller.{key} = {est.horizon}: {what} {_num(value)}{unit} is beyond the limit of "
            f"{_num(limit)}{unit} (designing it would take about {est.memory_mb:,.0f} MB); shorten the horizon "
            f"or the control horizon, or raise [limits] {name} in the problem file")

    if est.horizon > limits.horizon:
        refuse("the prediction horizon of", est.horizon, limits.horizon, "horizon", " samples")
    if est.variables > limits.variables:
        refuse(f"the QP of {nu} input(s) would have", est.variables, limits.variables, "variables",
               " decision variables")
    if est.memory_mb > limits.memory_mb:
        refuse("the design's matrices would take", est.memory_mb, limits.memory_mb, "memory_mb", " MB")
    if steps is not None and steps > limits.steps:
        raise ProblemError(f"{where}: simulation.steps = {steps}: beyond the limit of {limits.steps} samples; "
                           "shorten the run or raise [limits] steps in the problem file")
    return est
