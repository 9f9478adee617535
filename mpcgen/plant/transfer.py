"""Matrices of transfer functions with dead times, to model files (``mpcgen convert --tf``).

The text form is one element per input-output pair, rows (outputs) separated by ``;`` and the
elements of a row (inputs) by ``,``::

    12.8/(16.7 1)@1, -18.9/(21 1)@3; 6.6/(10.9 1)@7, -19.4/(14.4 1)@3

An element is ``NUM/DEN`` with the coefficients of the numerator and denominator in descending
powers of s separated by blanks (parentheses optional), followed by ``@TAU`` for a dead time of
TAU (in the model's time unit, 0 when omitted): ``12.8/(16.7 1)@1`` is 12.8 e^(-s)/(16.7 s + 1).
``0`` is an element without coupling, and a number alone is a static gain.

:func:`model_source` writes a model file (``make_model() -> Model``) that realises every element
in the controllable canonical form of its rational part (Kosaka 2015, eqs 1.20-1.21 and
1.31-1.32; its states named ``xI_J_K``) driven by its input delayed by the element's dead time
(:meth:`mpcgen.ModelBuilder.delay`, one delayed symbol per input and distinct dead time), the
outputs the sums over their rows.  The model has the sum of the element orders as states; sampled
with Ts dividing every dead time, input j adds its largest dead time in samples as shift registers
(:mod:`mpcgen.plant.delay`), and the step response of element (i, j) is the sampled step response
of its transfer function shifted by its delay (exact under the zero-order hold).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from ..errors import MpcgenError
from ..names import check_identifier
from .lti import controllable_canonical

__all__ = ["TransferElement", "parse_tf_matrix", "model_source", "MAX_ELEMENTS"]

#: At most this many elements (outputs x inputs) in one matrix.
MAX_ELEMENTS = 400

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


@dataclass(frozen=True)
class TransferElement:
    """One element G_ij(s) = num(s)/den(s) e^(-delay s).

    Attributes
    ----------
    num, den : tuple of float
        Coefficients in descending powers of s (leading zeros removed).
    delay : float
        Dead time >= 0.
    """

    num: tuple
    den: tuple
    delay: float = 0.0

    @property
    def is_zero(self):
        """Whether the element is 0 (no coupling)."""
        return not any(self.num)


def _coefficients(text, what):
    body = text.strip()
    if body.startswith("(") and body.endswith(")"):
        body = body[1:-1]
    parts = body.replace(",", " ").split()
    if not parts:
        raise MpcgenError(f"{what}: no coefficients in {text.strip()!r}; expected numbers separated by blanks")
    vals = []
    for p in parts:
        if not re.fullmatch(_NUMBER, p):
            raise MpcgenError(f"{what}: {p!r} is not a number (coefficients in descending powers of s, "
                              f"separated by blanks)")
        v = float(p)
        if not math.isfinite(v):
            raise MpcgenError(f"{what}: coefficient {p} is not finite")
        vals.append(v)
    return tuple(vals)


def parse_tf_matrix(text, what="--tf"):
    """Parse the text form of a transfer matrix with dead times (see the module).

    Parameters
    ----------
    text : str
    what : str, optional
        The option or field it came from, for messages.

    Returns
    -------
    list of list of TransferElement
        Rows (outputs) of elements (inputs), all rows the same length.

    Raises
    ------
    MpcgenError
        One line naming the element (``G[i,j]``, from 1) and what is wrong.
    """
    if not isinstance(text, str) or not text.strip():
        raise MpcgenError(f"{what}: empty; expected elements NUM/DEN[@DELAY] separated by ',' (inputs) and ';' "
                          "(outputs), e.g. \"12.8/(16.7 1)@1, -18.9/(21 1)@3\"")
    rows = [r for r in text.split(";")]
    if rows and not rows[-1].strip():
        rows = rows[:-1]
    out = []
    for i, row in enumerate(rows):
        cells = row.split(",")
        elements = []
        for j, cell in enumerate(cells):
            where = f"{what}: G[{i + 1},{j + 1}]"
            cell = cell.strip()
            if not cell:
                raise MpcgenError(f"{where}: empty element (write 0 for no coupling)")
            delay = 0.0
            if "@" in cell:
                cell, _, tau = cell.partition("@")
                if "@" in tau:
                    raise MpcgenError(f"{where}: more than one '@' (the dead time comes once, at the end)")
                if not re.fullmatch(_NUMBER, tau.strip()):
                    raise MpcgenError(f"{where}: the dead time {tau.strip()!r} after '@' is not a number")
                delay = float(tau)
                if not math.isfinite(delay) or delay < 0:
                    raise MpcgenError(f"{where}: the dead time {tau.strip()} must be a finite number >= 0")
            if cell.count("/") > 1:
                raise MpcgenError(f"{where}: more than one '/' (write NUM/DEN, coefficients separated by blanks)")
            num_text, _, den_text = cell.partition("/")
            num = _coefficients(num_text, f"{where}: numerator")
            den = _coefficients(den_text, f"{where}: denominator") if den_text.strip() or "/" in cell else (1.0,)
            num = tuple(np.trim_zeros(np.array(num), "f").tolist()) or (0.0,)
            den = tuple(np.trim_zeros(np.array(den), "f").tolist())
            if not den:
                raise MpcgenError(f"{where}: the denominator is zero")
            if len(num) > len(den):
                raise MpcgenError(f"{where}: improper: numerator degree {len(num) - 1} > denominator degree "
                                  f"{len(den) - 1}")
            if len(den) - 1 > 100:
                raise MpcgenError(f"{where}: order {len(den) - 1}, beyond the limit of 100")
            elements.append(TransferElement(num, den, delay))
        out.append(elements)
    widths = {len(r) for r in out}
    if len(widths) != 1:
        raise MpcgenError(f"{what}: the rows have different numbers of elements ({', '.join(str(len(r)) for r in out)}); "
                          "every output needs one element per input")
    if len(out) * len(out[0]) > MAX_ELEMENTS:
        raise MpcgenError(f"{what}: {len(out)} x {len(out[0])} elements, beyond the limit of {MAX_ELEMENTS}")
    return out


def _term(coef, name):
    return f"{coef!r} * {name}"


def _sum(terms):
    return " + ".join(terms) if terms else "0.0"


def _tf_text(e):
    def poly(c):
        n = len(c) - 1
        parts = []
        for k, v in enumerate(c):
            p = n - k
            if v == 0:
                continue
            parts.append(f"{v:g}" + ("" if p == 0 else (" s" if p == 1 else f" s^{p}")))
        return " + ".join(parts) or "0"
    out = f"({poly(e.num)}) / ({poly(e.den)})"
    return out + (f" e^(-{e.delay:g} s)" if e.delay else "")


def model_source(matrix, name="converted", time_unit="s", source_text=None):
    """The text of a model file realising a transfer matrix with dead times (see the module).

    Parameters
    ----------
    matrix : list of list of TransferElement
        From :func:`parse_tf_matrix`.
    name : str, optional
        The model name (a C identifier).
    time_unit : str, optional
        The unit of s and of the dead times ("s", "min", ...).
    source_text : str, optional
        The text the matrix was parsed from, quoted in the docstring.

    Returns
    -------
    str
        Python source defining ``make_model() -> Model``; inputs u1..um, outputs y1..yp.

    Raises
    ------
    MpcgenError
        Every element is static or zero (a model needs a state).
    """
    check_identifier(name, "model")
    if not isinstance(time_unit, str) or not time_unit.strip() or time_unit != time_unit.strip() \
            or '"' in time_unit or "\\" in time_unit:
        raise MpcgenError(f"--time-unit: expected a unit such as 's' or 'min', got {time_unit!r}")
    p, m = len(matrix), len(matrix[0])
    lines = ['"""A transfer matrix with dead times, converted by mpcgen convert --tf (time in '
             f'{time_unit}).', ""]
    if source_text:
        lines += [f"    {source_text.strip()}", ""]
    for i in range(p):
        for j in range(m):
            lines.append(f"    G[{i + 1},{j + 1}] = {_tf_text(matrix[i][j])}")
    lines += ["", "Each element is its controllable canonical form (Kosaka 2015, eqs 1.20-1.21, 1.31-1.32),",
              "driven by its input delayed by the element's dead time (ModelBuilder.delay).", '"""', "",
              "from mpcgen import ModelBuilder", "", "", "def make_model():",
              f'    b = ModelBuilder({name!r}, time="continuous", time_unit={time_unit!r})']
    for j in range(m):
        lines.append(f'    u{j + 1} = b.input("u{j + 1}", doc="input {j + 1}")')
    late = {}
    states, dyn = [], []
    outputs = [[] for _ in range(p)]
    for i in range(p):
        for j in range(m):
            e = matrix[i][j]
            if e.is_zero:
                continue
            u = f"u{j + 1}"
            if e.delay:
                key = (j, e.delay)
                if key not in late:
                    late[key] = f"u{j + 1}_late{sum(1 for k in late if k[0] == j) + 1}"
                    lines.append(f"    {late[key]} = b.delay(u{j + 1}, {e.delay!r}, name={late[key]!r})")
                u = late[key]
            if len(e.den) == 1:
                outputs[i].append(_term(e.num[-1] / e.den[0], u))
                continue
            A, B, C, D = controllable_canonical(e.num, e.den)
            names = [f"x{i + 1}_{j + 1}_{k + 1}" for k in range(A.shape[0])]
            for k, n in enumerate(names):
                lines.append(f'    {n} = b.state({n!r}, doc="state {k + 1} of G[{i + 1},{j + 1}]")')
                terms = [_term(float(A[k, c]), names[c]) for c in range(len(names)) if A[k, c] != 0]
                if B[k, 0] != 0:
                    terms.append(_term(float(B[k, 0]), u))
                dyn.append(f"        {n}={_sum(terms)},")
            states += names
            outputs[i] += [_term(float(C[0, c]), names[c]) for c in range(len(names)) if C[0, c] != 0]
            if D[0, 0] != 0:
                outputs[i].append(_term(float(D[0, 0]), u))
    if not states:
        raise MpcgenError("--tf: every element is a static gain or zero; a model needs at least one element with a "
                          "denominator of degree >= 1")
    lines.append("    b.dynamics(")
    lines += dyn
    lines.append("    )")
    for i in range(p):
        lines.append(f'    b.output("y{i + 1}", {_sum(outputs[i])}, doc="output {i + 1}")')
    fixed = ", ".join(f'"u{j + 1}": 0.0' for j in range(m))
    solve = ", ".join(f'"{n}": 0.0' for n in states)
    lines.append(f"    b.operating_point(fixed={{{fixed}}}, solve={{{solve}}})")
    lines.append("    return b.build()")
    return "\n".join(lines) + "\n"
