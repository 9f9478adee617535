"""The rows of the reproduction table, their verdicts and the tolerance rules.

A :class:`Check` holds what a source document prints (``paper``), values the
document does not print but that follow from what it prints (``derived``),
mpcgen's value computed from the shipped models, controllers and problem files
(``mpcgen``), the tolerance and how it was derived, and the verdict the table
documents (``expect``):

``"agrees"``
    mpcgen's value lies within the tolerance of the printed one.
``"explained"``
    It does not, and the note says why; the explanation predicts a value
    (``prediction``), which is computed and asserted (``prediction_holds``).
``"not reproduced"``
    It does not, and no reading of the document explains the printed value;
    mpcgen's own value is asserted against an independent computation (its
    ``prediction``) so that it cannot drift unnoticed.

Each row is of one of two kinds (``kind``), counted apart:

``"reproduction"``
    mpcgen's pipeline (the shipped models, controllers and problem files)
    against a printed result.
``"consistency"``
    a check of the paper against itself (a printed number against other
    printed numbers): useful, but not a reproduction.

Checks of mpcgen's own construction (a model against its own definition) are
tests (``tests/test_reproduce.py``), not rows.  Rows that report one printed
quantity under several readings of the paper share a ``group``: the first row
of a group is the default reading (the one the text supports), the others are
its sub-rows, and the quantity is counted once, with the verdict of its
default reading.  A row names the reading it makes (``reading``) wherever the
paper is ambiguous.

The :attr:`Check.status` is the documented verdict when it holds, and
``"FAILS"`` otherwise: a row that should agree and does not, a documented
disagreement that now agrees, or an explanation whose prediction fails.
``mpcgen reproduce`` exits with 1 when any row fails.

Tolerance rules (no tolerance is chosen from the result):

* a printed number: half a unit of its last printed digit (:func:`half_unit`),
  propagated through a formula by the worst case of its inputs;
* "about" (約) a measured value, compared with a model: :data:`ABOUT` = 10 %
  (Hasegawa et al. 2004 section 5.4 calls its own simulation, 7.6 % from the
  experiment, "an error of about 10 %" and a validation of the model), at
  least half a unit of the last printed digit;
* an identity the document states (a limit, a cancellation, a linearisation
  that must equal a printed formula): the floating-point error of the
  computation, :data:`ROUNDING` relative unless the row states a bound of its
  own (ε cond(D), a Bauer-Fike bound);
* a statistic of a random run: its 95 % confidence interval from the run
  length (:data:`Z95`), added to the rule of the printed value;
* a qualitative claim ("grows with ξ", "larger"): the ordering itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from decimal import Decimal
from typing import Optional

__all__ = ["Check", "VERDICTS", "KINDS", "ABOUT", "ROUNDING", "Z95", "half_unit", "num", "within", "rel"]

#: The verdicts a row may document.
VERDICTS = ("agrees", "explained", "not reproduced")

#: The kinds of row (see the module docstring).
KINDS = ("reproduction", "consistency")

#: Relative tolerance of "about" a measured value against a model (Hasegawa et al. 2004 sec 5.4).
ABOUT = 0.10

#: Relative floating-point tolerance of a stated identity (about 4500 ε of double precision).
ROUNDING = 1e-12

#: Two-sided 95 % quantile of the normal distribution.
Z95 = 1.959963984540054


def half_unit(printed):
    """Half a unit of the last printed digit of a number as printed: ``"0.1927"`` -> 5e-05, ``"64"`` -> 0.5.

    Parameters
    ----------
    printed : str
        The number as the document prints it (a mantissa with an optional exponent).

    Returns
    -------
    float
    """
    d = Decimal(str(printed).strip())
    return float(Decimal(5).scaleb(d.as_tuple().exponent - 1))


def num(v, digits=4):
    """``v`` with ``digits`` significant digits (``"-"`` for None, ``"nan"`` for NaN)."""
    if v is None:
        return "-"
    v = float(v)
    if math.isnan(v):
        return "nan"
    return f"{v + 0.0:.{digits}g}"


def rel(a, b):
    """|a - b| / |b|."""
    return abs(a - b) / abs(b)


def within(value, reference, tol):
    """|value - reference| <= tol (absolute)."""
    return bool(abs(value - reference) <= tol)


@dataclass
class Check:
    """One row of the table: a printed number or claim against mpcgen's value.

    Attributes
    ----------
    source : str
        Document and equation, figure, table or section.
    quantity : str
    paper : str
        Only what the document prints.
    derived : str
        Values the document does not print, computed from what it prints ("" when none).
    mpcgen : str
        mpcgen's value, computed from the shipped models, controllers and problems.
    tolerance : str
        The tolerance and its derivation.
    agrees : bool
        Whether mpcgen's value lies within the tolerance of the printed one.
    expect : str
        The documented verdict, one of :data:`VERDICTS`.
    note : str
        Why a value does not reproduce, or how it was computed.
    prediction : str
        The value the explanation predicts and how it is checked (required unless ``expect`` is "agrees").
    prediction_holds : bool or None
        Whether that prediction holds.
    status : str
        The verdict as computed: ``expect`` when it holds, else ``"FAILS"`` (see the module).
    reason : str
        Why the row fails ("" when it does not).
    kind : str
        One of :data:`KINDS`.
    group : str
        Rows with the same non-empty group report one printed quantity under several readings ("": its own).
    reading : str
        The reading of the paper the row makes, where the paper is ambiguous ("" when it is not).
    """

    source: str
    quantity: str
    paper: str
    derived: str
    mpcgen: str
    tolerance: str
    agrees: bool
    expect: str = "agrees"
    note: str = ""
    prediction: str = ""
    prediction_holds: Optional[bool] = None
    status: str = ""
    reason: str = ""
    kind: str = "reproduction"
    group: str = ""
    reading: str = ""

    def __post_init__(self):
        if self.expect not in VERDICTS:
            raise ValueError(f"expect must be one of {VERDICTS}, got {self.expect!r}")
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {self.kind!r}")
        self.agrees = bool(self.agrees)          # numpy bools are not JSON
        if self.prediction_holds is not None:
            self.prediction_holds = bool(self.prediction_holds)
        self.status, self.reason = self._verdict()

    def _verdict(self):
        if self.expect == "agrees":
            if not self.agrees:
                return "FAILS", "documented to agree, but outside the tolerance"
            if self.prediction_holds is False:
                return "FAILS", "the asserted prediction does not hold"
            return "agrees", ""
        if self.agrees:
            return "FAILS", f"documented as {self.expect}, but now within the tolerance"
        if self.prediction_holds is None:
            return "FAILS", "a disagreement without an asserted prediction"
        if not self.prediction_holds:
            return "FAILS", "the prediction of the explanation does not hold"
        return self.expect, ""

    @property
    def failed(self):
        """Whether the row fails."""
        return self.status == "FAILS"
