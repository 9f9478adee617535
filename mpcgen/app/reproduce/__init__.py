"""Every number and claim the four source documents print, recomputed by mpcgen, in one table.

Each row (:class:`Check`) names its source, what the document prints, the
values that follow from the print but are not printed (``derived``), mpcgen's
value computed from the shipped models, controllers and problem files, the
tolerance and its derivation, and the documented verdict: it agrees, or it
does not and the explanation's predicted value is asserted, or it is not
reproduced and mpcgen's own value is asserted (see
:mod:`mpcgen.app.reproduce.table` for the verdicts and the tolerance rules).
``mpcgen reproduce`` prints the table, can write it as Markdown and JSON, and
exits with 1 when a row fails.

The documents, one module each: :mod:`~mpcgen.app.reproduce.kobayashi`
(Kobayashi et al. 1999), :mod:`~mpcgen.app.reproduce.yanou` (Yanou et al.),
:mod:`~mpcgen.app.reproduce.kosaka` (Kosaka 2015) and
:mod:`~mpcgen.app.reproduce.hasegawa` (Hasegawa et al. 2004).
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

from .kobayashi import tank_step_metrics
from .table import VERDICTS, Check
from .yanou import StrongStabilityRun, square_wave, strong_stability_experiment

__all__ = ["Check", "VERDICTS", "run_checks", "markdown_table", "summary", "check_out", "write_report", "tank_step_metrics",
           "strong_stability_experiment", "StrongStabilityRun", "square_wave"]


def run_checks():
    """All rows, in the order of the documents (Kobayashi, Yanou, Kosaka, Hasegawa).

    Returns
    -------
    list of Check
    """
    from . import hasegawa, kobayashi, kosaka, yanou

    return kobayashi.checks() + yanou.checks() + kosaka.checks() + hasegawa.checks()


def _cell(text):
    return str(text).replace("|", "\\|").replace("\n", " ")


def markdown_table(checks):
    """The rows as a Markdown table."""
    lines = ["| source | quantity | paper | derived | mpcgen | tolerance | verdict | note; asserted prediction |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for c in checks:
        note = c.note
        if c.prediction:
            mark = "holds" if c.prediction_holds else "DOES NOT HOLD"
            note = (note + "; " if note else "") + f"asserted: {c.prediction} ({mark})"
        if c.reason:
            note = f"**{c.reason}**; " + note
        verdict = f"**{c.status}**" if c.failed else c.status
        lines.append("| " + " | ".join(_cell(v) for v in (c.source, c.quantity, c.paper, c.derived or "-", c.mpcgen,
                                                          c.tolerance, verdict, note)) + " |")
    return "\n".join(lines) + "\n"


def summary(checks):
    """One sentence: how many rows agree, are explained, are not reproduced, and fail."""
    n = {v: sum(c.status == v for c in checks) for v in VERDICTS + ("FAILS",)}
    return (f"{len(checks)} rows: {n['agrees']} agree, {n['explained']} differ with an explanation whose prediction "
            f"is asserted, {n['not reproduced']} are not reproduced (mpcgen's value asserted), {n['FAILS']} fail.")


_TITLE = "# The source documents' numbers, recomputed by mpcgen\n"


def _is_reproduce_json(text):
    data = json.loads(text)
    return isinstance(data, list) and all(isinstance(d, dict) and {"source", "quantity"} <= set(d) for d in data)


def check_out(out):
    """Refuse ``out`` when it holds a ``reproduce.md`` or ``reproduce.json`` that ``mpcgen reproduce`` did not write.

    Raises
    ------
    MpcgenError
        One line naming the file (:func:`mpcgen.output.refuse_foreign_files`).
    """
    from ...output import refuse_foreign_files

    refuse_foreign_files(out, {"reproduce.md": lambda text: text.startswith(_TITLE),
                               "reproduce.json": _is_reproduce_json}, "mpcgen reproduce")


def write_report(checks, out):
    """Write ``reproduce.md`` and ``reproduce.json`` into the folder ``out``.

    Files of those names that ``mpcgen reproduce`` did not write are refused (:func:`check_out`).
    """
    from ...output import atomic_write_text

    check_out(out)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    text = (_TITLE + "\n"
            "Produced by `mpcgen reproduce --out generated/reproduce`.  *paper* is only what the document prints; "
            "*derived* are values that follow from the print but are not printed in it; *mpcgen* is computed from "
            "the shipped models, controllers and problem files.  A row *agrees* within its tolerance (whose "
            "derivation it states), or it is *explained*: it differs, and the value its explanation predicts is "
            "computed and asserted, or it is *not reproduced*: it differs without an explanation of the printed "
            "value, and mpcgen's own value is asserted against an independent computation.  A row whose verdict "
            "changes, or whose assertion fails, *fails*, and `mpcgen reproduce` exits with 1 "
            "(`mpcgen/app/reproduce/table.py` states the tolerance rules).\n\n"
            f"{summary(checks)}\n\n" + markdown_table(checks))
    atomic_write_text(out / "reproduce.md", text)
    atomic_write_text(out / "reproduce.json", json.dumps([asdict(c) for c in checks], indent=1) + "\n")
