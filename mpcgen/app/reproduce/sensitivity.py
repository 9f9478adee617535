"""The table's sensitivity: which rows notice when a model parameter moves by a few per cent.

A reproduction that keeps its verdict whatever the model's parameters are tests nothing about the
model.  :func:`sensitivity` scales each parameter of each shipped model the table uses by a factor
(5 % by default), reruns that document's rows (:func:`mpcgen.app.reproduce.common.perturbed`) and
records the rows whose verdict changes (their status becomes ``FAILS``: they noticed) and those
whose value changes without a change of verdict.  A printed quantity that no perturbation makes
fail is reported as such: the table cannot tell that part of the model from another.
"""

from __future__ import annotations

from importlib import import_module

__all__ = ["DOCUMENTS", "sensitivity", "markdown", "write_sensitivity"]

#: (module of the document, its model file, the parameters perturbed)
DOCUMENTS = (
    ("kobayashi", "two_tank.py", ("a11", "a12", "a22", "b2")),
    ("yanou", "first_order.py", ("a", "b")),
    ("hasegawa", "maglev.py", ("m", "F0", "R", "L_eff", "L_lea", "Z0", "I0")),
)


def _key(c):
    return (c.source, c.quantity, c.reading)


def sensitivity(factor=1.05, documents=None):
    """Rerun each document's rows with each parameter of its model scaled by ``factor``.

    Parameters
    ----------
    factor : float, optional
        The scale of one parameter (1.05: +5 %).
    documents : iterable of str, optional
        Module names of :data:`DOCUMENTS` to run (all by default).

    Returns
    -------
    list of dict
        One per row of the documents run: ``source``, ``quantity``, ``reading``, ``noticed_by`` (the
        parameters whose change makes the row fail) and ``moved_by`` (those that change its value
        but not its verdict).
    """
    from .common import perturbed

    out = []
    for name, model_file, params in DOCUMENTS:
        if documents is not None and name not in documents:
            continue
        mod = import_module(f"{__package__}.{name}")
        base = mod.checks()
        rows = {_key(c): {"source": c.source, "quantity": c.quantity, "reading": c.reading, "noticed_by": [],
                          "moved_by": []} for c in base}
        values = {_key(c): c.mpcgen for c in base}
        for p in params:
            with perturbed(model_file, **{p: factor}):
                for c in mod.checks():
                    row = rows.get(_key(c))
                    if row is None:
                        continue
                    if c.failed:
                        row["noticed_by"].append(p)
                    elif c.mpcgen != values[_key(c)]:
                        row["moved_by"].append(p)
        out += list(rows.values())
    return out


def markdown(rows, factor=1.05):
    """The sensitivity as a Markdown table, rows that notice nothing marked."""
    lines = [f"# Sensitivity of the reproduction table: each model parameter scaled by {factor:g}\n",
             "Produced by `mpcgen reproduce --sensitivity --out generated/reproduce`.  A row *notices* a parameter "
             "when scaling it makes the row fail (its verdict or its assertion changes); it *moves* when only its "
             "value changes.  A row that notices nothing cannot tell the perturbed model from the shipped one.\n",
             f"{sum(bool(r['noticed_by']) for r in rows)} of {len(rows)} rows notice at least one parameter; "
             f"{sum(not r['noticed_by'] and not r['moved_by'] for r in rows)} neither notice nor move.\n",
             "| source | quantity | reading | noticed by | moved by |", "| --- | --- | --- | --- | --- |"]
    for r in rows:
        cells = (r["source"], r["quantity"], r["reading"] or "-", ", ".join(r["noticed_by"]) or "**nothing**",
                 ", ".join(r["moved_by"]) or "-")
        lines.append("| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |")
    return "\n".join(lines) + "\n"


def write_sensitivity(out, factor=1.05):
    """Run :func:`sensitivity` and write ``sensitivity.md`` and ``sensitivity.json`` into the folder ``out``."""
    import json
    from pathlib import Path

    from ...output import atomic_write_text

    rows = sensitivity(factor)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "sensitivity.md", markdown(rows, factor))
    atomic_write_text(out / "sensitivity.json", json.dumps(rows, indent=1) + "\n")
    return rows
