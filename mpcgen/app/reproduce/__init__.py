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
from .table import KINDS, VERDICTS, Check
from .yanou import StrongStabilityRun, square_wave, strong_stability_experiment

__all__ = ["Check", "VERDICTS", "KINDS", "run_checks", "quantities", "as_dicts", "unchecked", "markdown_table", "summary",
           "check_out", "write_report", "tank_step_metrics",
           "strong_stability_experiment", "StrongStabilityRun", "square_wave"]


def run_checks():
    """All rows, in the order of the documents (Kobayashi, Yanou, Kosaka, Hasegawa).

    Returns
    -------
    list of Check
        The rows of a group (one printed quantity under several readings) are consecutive, its default
        reading first (:func:`quantities` checks it).
    """
    from . import hasegawa, kobayashi, kosaka, yanou

    checks = kobayashi.checks() + yanou.checks() + kosaka.checks() + hasegawa.checks()
    quantities(checks)
    return checks


def quantities(checks):
    """The rows grouped into printed quantities, and each row's label (``R3``, ``R3b``, ``C1``).

    Parameters
    ----------
    checks : list of Check

    Returns
    -------
    list of (str, list of Check)
        One entry per independent printed quantity, in order: its label and its rows (the default
        reading first).  Reproductions are numbered R1, R2, ..., consistency checks C1, C2, ...

    Raises
    ------
    ValueError
        When the rows of a group are not consecutive or mix kinds.
    """
    out, seen = [], set()
    count = {"reproduction": 0, "consistency": 0}
    for c in checks:
        if c.group and out and out[-1][1][0].group == c.group:
            if out[-1][1][0].kind != c.kind:
                raise ValueError(f"group {c.group!r} mixes kinds")
            out[-1][1].append(c)
            continue
        if c.group:
            if c.group in seen:
                raise ValueError(f"the rows of group {c.group!r} are not consecutive")
            seen.add(c.group)
        count[c.kind] += 1
        out.append((f"{'R' if c.kind == 'reproduction' else 'C'}{count[c.kind]}", [c]))
    return out


def _labels(checks):
    labels = {}
    for label, rows in quantities(checks):
        for i, c in enumerate(rows):
            labels[id(c)] = label + ("" if i == 0 else chr(ord("a") + i))
    return labels


def _cell(text):
    return str(text).replace("|", "\\|").replace("\n", " ")


def markdown_table(checks):
    """The rows as Markdown: the reproductions, then the consistency checks of the papers."""
    labels = _labels(checks)
    parts = []
    for kind, title in (("reproduction", "Reproductions: mpcgen's pipeline against a printed result"),
                        ("consistency", "Consistency checks of the papers: printed numbers against each other "
                                        "(not counted as reproductions)")):
        rows = [c for c in checks if c.kind == kind]
        if not rows:
            continue
        lines = [f"### {title}", "",
                 "| # | source | quantity | reading | paper | derived | mpcgen | tolerance | verdict | "
                 "note; asserted prediction |",
                 "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for c in rows:
            note = c.note
            if c.prediction:
                mark = "holds" if c.prediction_holds else "DOES NOT HOLD"
                note = (note + "; " if note else "") + f"asserted: {c.prediction} ({mark})"
            if c.reason:
                note = f"**{c.reason}**; " + note
            verdict = f"**{c.status}**" if c.failed else c.status
            lines.append("| " + " | ".join(_cell(v) for v in (labels[id(c)], c.source, c.quantity, c.reading or "-",
                                                              c.paper, c.derived or "-", c.mpcgen, c.tolerance,
                                                              verdict, note)) + " |")
        parts.append("\n".join(lines) + "\n")
    return "\n".join(parts)


def _counts(groups):
    n = {v: 0 for v in VERDICTS + ("FAILS",)}
    for _, rows in groups:
        n[rows[0].status] += 1
    return n


def summary(checks):
    """What the table shows, in two sentences: the reproduced quantities and the consistency checks.

    Each printed quantity counts once, with the verdict of its default reading; a quantity whose
    readings give different verdicts "depends on the reading".  A failing row anywhere is counted.
    """
    groups = quantities(checks)
    rep = [g for g in groups if g[1][0].kind == "reproduction"]
    con = [g for g in groups if g[1][0].kind == "consistency"]
    nr, nc = _counts(rep), _counts(con)
    depends = sum(len({c.status for c in rows}) > 1 for _, rows in rep)
    fails = sum(c.failed for c in checks)
    n_rows = sum(len(rows) for _, rows in rep)
    return (f"Reproductions: {len(rep)} printed quantities ({n_rows} rows with their readings): {nr['agrees']} agree, "
            f"{nr['explained']} differ with an explanation whose prediction is asserted, {nr['not reproduced']} are "
            f"not reproduced (mpcgen's value asserted); the verdict of {depends} depends on the reading.  "
            f"Consistency checks of the papers: {len(con)} ({nc['agrees']} consistent, "
            f"{nc['explained'] + nc['not reproduced']} not).  {fails} rows fail.")


_TITLE = "# The source documents' numbers, recomputed by mpcgen\n"


def _is_reproduce_json(text):
    data = json.loads(text)
    return isinstance(data, list) and all(isinstance(d, dict) and {"source", "quantity"} <= set(d) for d in data)


def check_out(out):
    """Refuse ``out`` when it holds a ``reproduce.md``, ``reproduce.json`` or ``sensitivity.*`` that mpcgen did not write.

    Raises
    ------
    MpcgenError
        One line naming the file (:func:`mpcgen.output.refuse_foreign_files`).
    """
    from ...output import refuse_foreign_files

    refuse_foreign_files(out, {"reproduce.md": lambda text: text.startswith(_TITLE),
                               "reproduce.json": _is_reproduce_json,
                               "sensitivity.md": lambda text: text.startswith("# Sensitivity of the reproduction table"),
                               "sensitivity.json": _is_sensitivity_json}, "mpcgen reproduce")


def _is_sensitivity_json(text):
    data = json.loads(text)
    return isinstance(data, list) and all(isinstance(d, dict) and {"noticed_by", "moved_by"} <= set(d) for d in data)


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
            "computed and asserted (a computation that could have failed), or it is *not reproduced*: it differs "
            "without an explanation of the printed value, and mpcgen's own value is asserted against an independent "
            "computation.  A row whose verdict changes, or whose assertion fails, *fails*, and `mpcgen reproduce` "
            "exits with 1 (`mpcgen/app/reproduce/table.py` states the tolerance rules).\n\n"
            "Rows are of two kinds, counted apart: *reproductions* (mpcgen's pipeline against a printed result) and "
            "*consistency checks* of the papers (a printed number against other printed numbers).  Checks of "
            "mpcgen's own construction (a model against its own definition) are tests, not rows.  Each printed "
            "quantity is counted once (`R3`); the rows that report it under other readings of the paper are its "
            "sub-rows (`R3b`, `R3c`), and the *reading* column names the reading a row makes where the paper is "
            "ambiguous; the first row of a quantity is the reading the text supports.\n\n"
            f"{summary(checks)}\n\n" + markdown_table(checks) + _unchecked_text())
    atomic_write_text(out / "reproduce.md", text)
    atomic_write_text(out / "reproduce.json", json.dumps(as_dicts(checks), indent=1) + "\n")


def unchecked():
    """The printed numbers and claims no row checks, with the reason: (document, where, what, why)."""
    from . import hasegawa, kobayashi, kosaka, yanou

    return [(mod.SRC, *item) for mod in (kobayashi, yanou, kosaka, hasegawa) for item in mod.UNCHECKED]


def _unchecked_text():
    items = unchecked()
    if not items:
        return ""
    lines = ["", "### Printed numbers no row checks, and why", ""]
    lines += [f"- {src} {where}: {what}: {why}." for src, where, what, why in items]
    return "\n".join(lines) + "\n"


def as_dicts(checks):
    """The rows as JSON-ready dicts, each with its ``label`` (``R3``, ``R3b``, ``C1``: :func:`quantities`)."""
    labels = _labels(checks)
    return [dict(asdict(c), label=labels[id(c)]) for c in checks]
