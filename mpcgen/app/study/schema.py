"""Study files: the schema of ``problems/studies/*.toml`` and the runs it defines.

:func:`load_study` validates a study file (errors name the file and the key);
:func:`expand_runs` lists its runs (grid or list of the swept fields, times the
Monte Carlo seeds); :func:`run_problem_of` makes the validated problem of one
run from the base problem and the run's overrides.
"""

from __future__ import annotations

import copy
import itertools
from pathlib import Path
from typing import Any, Dict, List, Literal, Optional

from pydantic import Field, PrivateAttr, ValidationError, field_validator

from ...errors import StudyError
from ..toml_schema import Name, StrictModel, Text, format_validation_error, read_toml_data, read_toml_file

__all__ = ["StudyFile", "EXTRA_FIGURES", "load_study", "expand_runs", "setting_names", "run_problem_of",
           "label_problem", "MAX_LABEL"]

#: The longest label of a swept value (a table cell, a legend entry, a CSV field).
MAX_LABEL = 100
#: What a label may hold besides letters and digits: it reaches Markdown tables, CSV files and plot legends, so
#: no '|', backquote, '<', '>', '\\', '&', '*', '$' and no control characters.
_LABEL_PUNCTUATION = set(" _.,:;=+-/()[]{}%^'\"#~?!")
#: A label may not start with these: a spreadsheet reads a CSV cell starting so as a formula.
_FORMULA_START = ("=", "+", "-", "@")


def label_problem(label):
    """What is wrong with a setting's label, or ``None``.

    A label is at most :data:`MAX_LABEL` characters of letters, digits, spaces and
    ``_.,:;=+-/()[]{}%^'"#~?!``, not starting with ``=``, ``+``, ``-`` or ``@`` (a CSV formula)
    nor with a space.

    Parameters
    ----------
    label : str

    Returns
    -------
    str or None
    """
    if not isinstance(label, str) or not label:
        return "expected a non-empty text"
    if len(label) > MAX_LABEL:
        return f"longer than {MAX_LABEL} characters ({len(label)})"
    for i, ch in enumerate(label):
        if not (ch.isalnum() or ch in _LABEL_PUNCTUATION):
            return (f"character {i + 1} is {ch!r}; a label holds letters, digits, spaces and "
                    f"{''.join(sorted(_LABEL_PUNCTUATION - {' '}))}")
    if label.startswith(_FORMULA_START):
        return f"starts with {label[0]!r}, which a spreadsheet reads as a formula"
    if label != label.strip():
        return "starts or ends with a space"
    return None

#: The analysis figures a study may ask for in ``[report] extra`` (:mod:`mpcgen.app.study.figures` draws them).
EXTRA_FIGURES = {
    "pole_loci": "closed-loop poles of the optimal GPC against lambda and the stabilising range "
                 "(Kobayashi et al. 1999, section 2.2)",
    "gain_characteristics": "input sensitivity |S_i| and noise-to-input gain against frequency "
                            "(Kobayashi et al. 1999, Fig. 5)",
    "strong_stability": "responses around the feedback cut and the settled level against s(alpha) "
                        "(Yanou et al., Figs 5-6)",
    "parameter_estimates": "the RLS estimates of the self-tuning runs against time (Yanou et al., Fig. 7)",
    "spectra": "random-excitation responses, their Welch power spectra and the closed-loop resonance "
               "(Hasegawa et al. 2004, Figs 14-17)",
}


_Strict = StrictModel


class SweepSection(_Strict):
    """``[sweep]``: the fields to vary (dotted key paths of the problem file)."""

    mode: Literal["grid", "list"] = "grid"
    fields: Dict[str, List[Any]]
    labels: Dict[str, List[str]] = Field(default_factory=dict)

    @field_validator("fields")
    @classmethod
    def _some_values(cls, fields):
        if not fields:
            raise ValueError("no field to sweep; give at least one dotted key with a list of values")
        for key, values in fields.items():
            if not values:
                raise ValueError(f"{key}: an empty list; give at least one value to sweep")
        return fields


class MonteCarloSection(_Strict):
    """``[monte_carlo]``: how many seeds per setting (sets ``simulation.seed``)."""

    seeds: int = Field(1, ge=1)


class ReportSection(_Strict):
    """``[report]``: the metrics of the tables and plots, and extra analysis figures."""

    metrics: List[str] = Field(default_factory=lambda: ["iae", "overshoot_pct", "settling_time"])
    title: Optional[str] = None
    extra: List[str] = Field(default_factory=list)

    @field_validator("extra")
    @classmethod
    def _known_figures(cls, names):
        import difflib

        for name in names:
            if name not in EXTRA_FIGURES:
                hint = difflib.get_close_matches(str(name), list(EXTRA_FIGURES), n=1)
                raise ValueError(f"unknown figure {name!r}; expected one of {', '.join(EXTRA_FIGURES)}"
                                 + (f" (did you mean {hint[0]!r}?)" if hint else ""))
        if len(set(names)) != len(names):
            raise ValueError(f"each figure may be named once, got {names}")
        return names


class StudyFile(_Strict):
    """A whole study file."""

    name: Name
    description: Text = ""
    base: str
    steps: Optional[int] = Field(None, ge=1)
    sweep: SweepSection
    monte_carlo: MonteCarloSection = Field(default_factory=MonteCarloSection)
    report: ReportSection = Field(default_factory=ReportSection)
    _source: Optional[Path] = PrivateAttr(default=None)

    @property
    def source(self):
        """The study file this was read from (set by :func:`load_study`; None when built in code)."""
        return self._source


def load_study(path):
    """Read and validate a study file; returns (StudyFile, resolved path, base problem dict)."""

    study, _ = read_toml_file(path, StudyFile, StudyError, "study")
    path = Path(path)
    study._source = path.resolve()
    base = (path.parent / study.base).resolve()
    if not base.is_file():
        raise StudyError(f"{path}: base: problem file {study.base!r} not found (relative to {path.parent})")
    if study.sweep.mode == "list":
        lengths = {len(v) for v in study.sweep.fields.values()}
        if len(lengths) > 1:
            raise StudyError(f"{path}: sweep.fields: mode 'list' needs lists of equal length, got "
                             f"{ {k: len(v) for k, v in study.sweep.fields.items()} }")
    for key, labels in study.sweep.labels.items():
        if key not in study.sweep.fields:
            raise StudyError(f"{path}: sweep.labels.{key}: not a swept field")
        if len(labels) != len(study.sweep.fields[key]):
            raise StudyError(f"{path}: sweep.labels.{key}: {len(labels)} labels for "
                             f"{len(study.sweep.fields[key])} values")
    base_data = read_toml_data(base, StudyError, "problem")
    _check_runs(study, path, base_data)
    from ..scenario import METRIC_NAMES

    for m in study.report.metrics:
        if m not in METRIC_NAMES:
            raise StudyError(f"{path}: report.metrics: unknown metric {m!r}; expected one of {', '.join(METRIC_NAMES)}")
    return study, path.resolve(), base_data, base


def _run_limit(base_data):
    """``[limits] runs`` of the base problem (the default when it gives none or an invalid one: the problem's
    own validation reports that)."""
    from ..limits import SizeLimits

    limits = base_data.get("limits") if isinstance(base_data, dict) else None
    value = limits.get("runs") if isinstance(limits, dict) else None
    return value if type(value) is int and value >= 1 else SizeLimits.runs


def _check_runs(study, path, base_data):
    """Refuse a study beyond ``[limits] runs`` (counted, not listed), labels that are not safe, and two
    settings with one label (their runs would be merged and averaged as if they were seeds)."""
    fields = study.sweep.fields
    sizes = [len(v) for v in fields.values()]
    settings = 1
    if study.sweep.mode == "grid":
        for n in sizes:
            settings *= n
    else:
        settings = sizes[0]
    seeds = study.monte_carlo.seeds
    runs = settings * seeds
    limit = _run_limit(base_data)
    if runs > limit:
        shape = " x ".join(str(n) for n in sizes) if study.sweep.mode == "grid" else str(settings)
        raise StudyError(f"{path}: sweep: {runs:,} runs ({shape} settings x {seeds:,} seeds) is beyond the limit "
                         f"of {limit:,} runs; sweep fewer values or seeds, or raise [limits] runs in the base "
                         f"problem {study.base}")
    for key, values in fields.items():
        for i, value in enumerate(values):
            label = _label(study, key, i, value)
            where = (f"sweep.labels.{key}[{i}]" if key in study.sweep.labels else f"sweep.fields.{key}[{i}] (its "
                     f"label)")
            problem = label_problem(label)
            if problem is not None:
                raise StudyError(f"{path}: {where}: {label!r}: {problem}")
    seen = {}
    for r in expand_runs(study, seeds=1):
        if r["setting"] in seen:
            raise StudyError(f"{path}: sweep: settings {seen[r['setting']] + 1} and {r['index'] + 1} have the same "
                             f"label {r['setting']!r} (their runs would be merged and averaged as seeds); give "
                             "distinct values or sweep.labels")
        seen[r["setting"]] = r["index"]


def _set(data, dotted, value, where):
    keys = dotted.split(".")
    node = data
    for k in keys[:-1]:
        if k not in node or not isinstance(node[k], dict):
            node[k] = {} if k not in node else node[k]
            if not isinstance(node[k], dict):
                raise StudyError(f"{where}: sweep field {dotted!r}: {k!r} is not a table in the base problem")
        node = node[k]
    node[keys[-1]] = copy.deepcopy(value)


def _label(study, key, i, value):
    labels = study.sweep.labels.get(key)
    if labels:
        return labels[i]
    if isinstance(value, dict):
        inner = ",".join(f"{k}={v}" for k, v in value.items() if k != "type")
        return f"{value.get('type', key)}({inner})"
    return f"{key.split('.')[-1]}={value}"


def expand_runs(study, seeds=None):
    """The runs of a study: a list of dicts with index, overrides, labels and seed.

    Parameters
    ----------
    study : StudyFile
    seeds : int, optional
        Seeds per setting; ``study.monte_carlo.seeds`` by default.

    Returns
    -------
    list of dict
    """
    keys = list(study.sweep.fields)
    values = [study.sweep.fields[k] for k in keys]
    if study.sweep.mode == "grid":
        combos = list(itertools.product(*[list(enumerate(v)) for v in values]))
    else:
        combos = [tuple((i, v[i]) for v in values) for i in range(len(values[0]))]
    runs = []
    for combo in combos:
        for seed in range(study.monte_carlo.seeds if seeds is None else seeds):
            overrides = {k: v for k, (_, v) in zip(keys, combo)}
            labels = {k: _label(study, k, i, v) for k, (i, v) in zip(keys, combo)}
            runs.append({"index": len(runs), "overrides": overrides, "labels": labels, "seed": seed,
                         "setting": " | ".join(labels.values())})
    return runs


def setting_names(runs):
    """The settings of a study's runs, once each, in the order of the study file (not sorted)."""
    return list(dict.fromkeys(r["setting"] for r in runs))


def run_problem_of(base_data, overrides, seed, where="study"):
    """The validated :class:`~mpcgen.app.problem.Problem` of one run: the base with the overrides and the seed."""
    from ..problem import CONTROLLER_SCHEMAS, Problem

    data = copy.deepcopy(base_data)
    for k, v in overrides.items():
        _set(data, k, v, where)
    data.setdefault("simulation", {})["seed"] = seed
    try:
        problem = Problem.model_validate(data)
        problem._study_run = True
        return problem
    except ValidationError as exc:
        raise StudyError(format_validation_error(f"{where} ({', '.join(f'{k}={v}' for k, v in overrides.items())})",
                                       exc.errors()[0], data, Problem, CONTROLLER_SCHEMAS)) from None
