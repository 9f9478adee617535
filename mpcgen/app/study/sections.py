"""The building blocks of study report sections: :class:`FigureSection` and Markdown helpers."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Dict, List, Tuple

import numpy as np

__all__ = ["FigureSection", "num", "fmt", "complex_list", "fmt_poles", "y_op", "table"]


@dataclass
class FigureSection:
    """One section of a study report: a title, Markdown text, PNG files and the numbers behind them.

    Attributes
    ----------
    name : str
        The key in ``figures.json`` (the name in ``report.extra``).
    title : str
        The section heading.
    text : list of str
        Markdown lines (sentences, a table).
    images : list of (str, str)
        (alt text, file name) of the PNGs in the output folder.
    data : dict
        The numbers (JSON-serialisable; non-finite values as None).
    """

    name: str
    title: str
    text: List[str] = field(default_factory=list)
    images: List[Tuple[str, str]] = field(default_factory=list)
    data: Dict[str, Any] = field(default_factory=dict)


def num(x):
    """A finite float, or None (JSON null) for NaN and infinities."""
    x = float(x)
    return x if math.isfinite(x) else None


def fmt(x, digits=4):
    """``x`` with ``digits`` significant digits, ``-`` for None and non-finite values."""
    return "-" if x is None or not math.isfinite(float(x)) else f"{float(x):.{digits}g}"


def complex_list(z):
    """Complex numbers as ``[[re, im], ...]`` (JSON; non-finite parts as None)."""
    return [[num(np.real(v)), num(np.imag(v))] for v in np.atleast_1d(z)]


def fmt_poles(z, digits=4):
    """Poles as text, conjugate pairs as a ± bj."""
    out, seen = [], np.zeros(len(z), dtype=bool)
    z = np.asarray(z, dtype=complex)
    order = np.argsort(-np.abs(z), kind="stable")
    for i in order:
        if seen[i]:
            continue
        seen[i] = True
        if abs(z[i].imag) <= 1e-9 * max(1.0, abs(z[i])):
            out.append(f"{z[i].real:.{digits}g}")
            continue
        j = next((j for j in order if not seen[j] and abs(z[j] - np.conj(z[i])) <= 1e-9 * max(1.0, abs(z[i]))), None)
        if j is not None:
            seen[j] = True
            out.append(f"{z[i].real:.{digits}g} ± {abs(z[i].imag):.{digits}g}j")
        else:
            out.append(f"{z[i].real:.{digits}g}{z[i].imag:+.{digits}g}j")
    return ", ".join(out)


def y_op(built):
    """The first output at the operating point of a built problem (0 without one)."""
    return float(np.atleast_1d(built.op.y)[0]) if getattr(built.op, "y", None) is not None and \
        np.size(built.op.y) else 0.0


def _cell(c):
    return str(c).replace("|", "\\|")


def table(header, rows):
    """A Markdown table (pipes inside cells escaped)."""
    lines = ["| " + " | ".join(_cell(h) for h in header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return lines
