"""Kosaka 2015 (the textbook, chapter 1.1): state space <-> transfer function, examples 1.1-1.4 and eq 1.16.

Example 1.1 is not a row: ``models/mass_spring_damper.py`` types the book's
own solution step (eq 1.6), so its symbolic linearisation with ``m = 0`` is
a check of mpcgen's construction (``tests/test_reproduce.py``).  The rows use :func:`mpcgen.ss_to_tf`,
:func:`mpcgen.controllable_canonical` and :func:`mpcgen.similarity_transform`
(``mpcgen convert`` runs the first two).  The book's results are exact, so
every entry is held to :data:`~mpcgen.app.reproduce.table.ROUNDING`.
"""

from __future__ import annotations

import numpy as np

from .table import ROUNDING, Check

__all__ = ["checks", "UNCHECKED", "poly_text", "matrix_text"]

#: Printed numbers and claims of the document that no row checks, and why.
UNCHECKED = ()

SRC = "Kosaka 2015"


def poly_text(c, var="s"):
    """Coefficients in descending powers as text: [1, 3, -2] -> "s^2 + 3s - 2"."""
    c = np.atleast_1d(np.asarray(c, dtype=float)) + 0.0
    n = c.size - 1
    terms = []
    for i, a in enumerate(c):
        p = n - i
        if a == 0:
            continue
        mag = abs(a)
        coef = "" if (mag == 1 and p > 0) else f"{mag:.6g}"
        term = coef + (var if p == 1 else f"{var}^{p}" if p > 1 else "")
        terms.append(("-" if a < 0 else "+", term))
    if not terms:
        return "0"
    out = ("-" if terms[0][0] == "-" else "") + terms[0][1]
    for sign, term in terms[1:]:
        out += f" {sign} {term}"
    return out


def matrix_text(M):
    """A matrix as "[a, b; c, d]" (rows separated by ";"), a scalar as "a"."""
    M = np.atleast_2d(np.asarray(M, dtype=float)) + 0.0
    if M.size == 1:
        return f"{M.item():.6g}"
    return "[" + "; ".join(", ".join(f"{v:.6g}" for v in row) for row in M) + "]"


def _close(a, b):
    a, b = np.atleast_2d(np.asarray(a, dtype=float)), np.atleast_2d(np.asarray(b, dtype=float))
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= ROUNDING * max(1.0, np.abs(b).max())))


def _ss_row(source, quantity, paper, got, ref):
    ok = all(_close(g, r) for g, r in zip(got, ref))
    return Check(f"{SRC} {source}", quantity, paper, "", "(" + ", ".join(matrix_text(g) for g in got) + ")",
                 f"exact: {ROUNDING:g} relative", ok)


def checks():
    """The rows of Kosaka 2015, in the order of the book."""
    import mpcgen

    out = []
    # ex. 1.2: y' + 2 y = 3 u; G(s) = 3/(s + 2); with the state x = y, i.e. T = C of the canonical form
    A, B, C, D = mpcgen.controllable_canonical([3.0], [1.0, 2.0])
    bar = mpcgen.similarity_transform(mpcgen.ss(A, B, C, D), C)
    out.append(_ss_row("ex. 1.2", "y' + 2y = 3u with x = y: (A, B, C, D)", "(-2, 3, 1, 0)",
                       (bar.A, bar.B, bar.C, bar.D), (-2, 3, 1, 0)))
    out[-1].note = ("controllable_canonical(3, s + 2) = (" + ", ".join(matrix_text(m) for m in (A, B, C, D))
                    + "), then similarity_transform with T = C (the state x = y)")
    n, d = mpcgen.ss_to_tf([[0, 2], [1, -3]], [[5], [0]], [[0, 1]])
    ok = _close(n, [5.0]) and _close(d, [1.0, 3.0, -2.0])
    out.append(Check(f"{SRC} ex. 1.3", "G(s) = C (sI - A)^-1 B + D (eq 1.12)", "5/(s^2 + 3s - 2)", "",
                     f"{poly_text(n)}/({poly_text(d)})", f"exact: {ROUNDING:g} relative", ok))
    A1, B1, C1, D1 = mpcgen.controllable_canonical([4, 4, 8], [2, 4, 6, 1])
    out.append(_ss_row("ex. 1.4 (1)", "(4s^2 + 4s + 8)/(2s^3 + 4s^2 + 6s + 1) in controllable canonical form "
                       "(eqs 1.20-1.24): A, B, C, D",
                       "([0, 1, 0; 0, 0, 1; -0.5, -3, -2], [0; 0; 1], [4, 2, 2], 0)",
                       (A1, B1, C1, D1), ([[0, 1, 0], [0, 0, 1], [-0.5, -3, -2]], [[0], [0], [1]], [[4, 2, 2]], 0)))
    A2, B2, C2, D2 = mpcgen.controllable_canonical([2, 4, 4, 8], [2, 4, 6, 1])
    out.append(_ss_row("ex. 1.4 (2)", "(2s^3 + 4s^2 + 4s + 8)/(2s^3 + 4s^2 + 6s + 1), n = k (eqs 1.31-1.32): "
                       "A, B (as in (1)), C, D", "(A, B of (1), [3.5, -1, 0], 1)",
                       (A2, B2, C2, D2), (A1, B1, [[3.5, -1, 0]], 1)))
    out += _similarity()
    return out


def _similarity():
    """Eqs 1.15-1.17: the transformed system has the same G(s); the printed C A T^-1 does not."""
    import mpcgen

    A, B, C = np.array([[0.0, 2.0], [1.0, -3.0]]), np.array([[5.0], [0.0]]), np.array([[0.0, 1.0]])
    T = np.array([[1.0, 2.0], [0.0, 1.0]])
    sys = mpcgen.ss(A, B, C)
    n0, d0 = mpcgen.ss_to_tf(A, B, C)
    bar = mpcgen.similarity_transform(sys, T)
    n1, d1 = mpcgen.ss_to_tf(bar.A, bar.B, bar.C, bar.D)
    out = [Check(f"{SRC} eqs 1.15-1.17", "x̄ = T x (example 1.3's system, T = [1, 2; 0, 1]): G(s) of "
                 "(T A T^-1, T B, C T^-1, D)", "G(s) unchanged", f"{poly_text(n0)}/({poly_text(d0)})",
                 f"{poly_text(n1)}/({poly_text(d1)})", f"exact: {ROUNDING:g} relative",
                 _close(n1, n0) and _close(d1, d0), note="similarity_transform")]
    Ti = np.linalg.inv(T)
    n2, d2 = mpcgen.ss_to_tf(T @ A @ Ti, T @ B, C @ A @ Ti)
    # y' = C A x + C B u, so C A x = y' - C B u: its transfer function is s G(s) - C B
    pred_n = np.polysub(np.polymul([1.0, 0.0], n0), (C @ B).item() * d0)
    pred_n = np.trim_zeros(np.where(np.abs(pred_n) < 1e-12, 0.0, pred_n), "f")
    out.append(Check(f"{SRC} eq 1.16", "the printed output matrix C̄ = C A T^-1 (same T): G(s)",
                     "G(s) unchanged (eq 1.17)",
                     f"{poly_text(n0)}/({poly_text(d0)})", f"{poly_text(n2)}/({poly_text(d2)})",
                     f"exact: {ROUNDING:g} relative", _close(n2, n0) and _close(d2, d0), expect="explained",
                     note="a misprint: the output of x̄ = T x is y = C x = C T^-1 x̄ (the row above); C A T^-1 x̄ = C A x "
                          "is y' - C B u",
                     prediction=f"s G(s) - C B = ({poly_text(pred_n)})/({poly_text(d0)})",
                     prediction_holds=_close(n2, pred_n) and _close(d2, d0)))
    return out
