"""Constrained GPC studies: sweeps over problem fields, metrics per run, tables, plots, a report.

A study file (``problems/studies/NAME.toml``) names a base problem and a
sweep::

    name = "tank_constrained"
    base = "../tank_ogpc_constrained.toml"      # relative to the study file

    [sweep]
    mode = "grid"                                # every combination ("list": the i-th of each)
    fields = { "constraints.u_max" = [0.6, 0.8], "controller.lam" = [0.1, 1.0] }
    labels = { "controller.lam" = ["lam 0.1", "lam 1"] }   # optional, per field

    [monte_carlo]
    seeds = 3                                    # runs per setting with simulation.seed = 0, 1, 2

    [report]
    metrics = ["iae", "overshoot_pct", "settling_time"]
    extra = ["pole_loci", "gain_characteristics"]  # optional analysis figures

A swept value may be a whole table (``"controller" = [{type = "ogpc", ...},
{type = "clarke", ...}]``).  Each run rebuilds the problem from the base file
with the overrides, validates it with the problem schema (errors name the
study file, the run and the key), simulates it and computes its metrics.

Runs go to local processes (``workers``) or to an existing Dask distributed
cluster (``scheduler``); results are ordered by run index, so both give the
same table.  The output folder gets ``runs.csv``, PNG plots and ``report.md``:
the responses of every setting overlaid (grouped by the first swept field),
with the input and output bounds drawn, the input and constraint activity
(when the input sits at a bound, how much it moves), bars of the metrics,
and the figures named in ``report.extra`` (see
:data:`mpcgen.study_figures.EXTRA_FIGURES`), each with a sentence computed
from its numbers; those numbers also go to ``figures.json``.
"""

from __future__ import annotations

import copy
import csv
import io
import itertools
import tomllib
from pathlib import Path
from typing import Any, Dict, List, Literal, Optional

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, field_validator

from .errors import MpcgenError
from .output import atomic_write_text

__all__ = ["StudyError", "StudyFile", "load_study", "expand_runs", "run_study", "write_study_outputs",
           "LOWER_IS_BETTER"]

LOWER_IS_BETTER = ("iae", "overshoot_pct", "settling_time", "rise_time", "abs_offset", "u_range", "std")


class StudyError(MpcgenError, ValueError):
    """A study file that cannot be read, or a run whose overrides do not make a valid problem."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class SweepSection(_Strict):
    """``[sweep]``: the fields to vary (dotted key paths of the problem file)."""

    mode: Literal["grid", "list"] = "grid"
    fields: Dict[str, List[Any]]
    labels: Dict[str, List[str]] = Field(default_factory=dict)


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

        from .study_figures import EXTRA_FIGURES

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

    name: str
    description: str = ""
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
    from .problem import read_toml_file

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
    from .scenario import METRIC_NAMES

    for m in study.report.metrics:
        if m not in METRIC_NAMES:
            raise StudyError(f"{path}: report.metrics: unknown metric {m!r}; expected one of {', '.join(METRIC_NAMES)}")
    return study, path.resolve(), tomllib.loads(base.read_text()), base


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


def expand_runs(study):
    """The runs of a study: a list of dicts with index, overrides, labels and seed."""
    keys = list(study.sweep.fields)
    values = [study.sweep.fields[k] for k in keys]
    if study.sweep.mode == "grid":
        combos = list(itertools.product(*[list(enumerate(v)) for v in values]))
    else:
        combos = [tuple((i, v[i]) for v in values) for i in range(len(values[0]))]
    runs = []
    for combo in combos:
        for seed in range(study.monte_carlo.seeds):
            overrides = {k: v for k, (_, v) in zip(keys, combo)}
            labels = {k: _label(study, k, i, v) for k, (i, v) in zip(keys, combo)}
            runs.append({"index": len(runs), "overrides": overrides, "labels": labels, "seed": seed,
                         "setting": " | ".join(labels.values())})
    return runs


def run_problem_of(base_data, overrides, seed, where="study"):
    """The validated :class:`~mpcgen.problem.Problem` of one run: the base with the overrides and the seed."""
    from .problem import Problem, _format_error

    data = copy.deepcopy(base_data)
    for k, v in overrides.items():
        _set(data, k, v, where)
    data.setdefault("simulation", {})["seed"] = seed
    try:
        return Problem.model_validate(data)
    except ValidationError as exc:
        raise StudyError(_format_error(f"{where} ({', '.join(f'{k}={v}' for k, v in overrides.items())})",
                                       exc.errors()[0], data)) from None


def _first(bound):
    return None if bound is None else float(np.atleast_1d(bound)[0])


def run_one(base_data, base_path, overrides, seed, steps=None, where="study"):
    """Build and simulate one run; returns its metrics and trajectories (plain data, picklable).

    Besides the metrics and the first output, input and set point, the result
    holds the bounds of the first channels, the input and constraint activity
    (:func:`mpcgen.study_figures.input_activity`), the disturbances ``w`` (one
    list per channel) and, for a self-tuning controller, its estimates
    θ̂(t) after each sample.
    """
    from .problem import build
    from .scenario import run_problem, scenario_metrics
    from .study_figures import EstimateRecorder, input_activity

    problem = run_problem_of(base_data, overrides, seed, where)
    built = build(problem, Path(base_path))
    recorder = EstimateRecorder.wrap(built)
    res = run_problem(built, steps)
    m = scenario_metrics(res)
    c = problem.constraints
    bounds = {key: [None, None] if c is None else [_first(getattr(c, f"{key}_min")), _first(getattr(c, f"{key}_max"))]
              for key in ("u", "du", "y")}
    out = {"metrics": m, "t": res.t.tolist(), "y": res.y[:, 0].tolist(), "u": res.u[:, 0].tolist(),
           "r": res.r[:, 0].tolist(), "u_bounds": bounds["u"], "bounds": bounds,
           "activity": input_activity(res.u[:, 0], bounds, res.y[:, 0]),
           "w": res.w.T.tolist(), "w_names": list(res.names.get("w", []))}
    if recorder is not None:
        out["estimates"] = recorder.estimates
    return out


def _run_tuple(args):
    return run_one(*args)


def run_study(study_path, workers=None, scheduler=None, client=None, progress=None):
    """Run every run of a study, locally or on a Dask cluster.

    Parameters
    ----------
    study_path : str or Path
    workers : int, optional
        Local worker processes (default: the CPU count); 1 runs in this process.
    scheduler : str, optional
        Address of an existing Dask distributed scheduler (``tcp://HOST:PORT``).
    client : distributed.Client, optional
        An existing client (used by the tests with a LocalCluster).
    progress : callable, optional
        Called with (done, total) after each run.

    Returns
    -------
    (StudyFile, list of dict)
        The study and the runs with their results, ordered by index.
    """
    study, path, base_data, base_path = load_study(study_path)
    runs = expand_runs(study)
    args = [(base_data, str(base_path), r["overrides"], r["seed"], study.steps, str(path)) for r in runs]
    results = [None] * len(runs)
    if scheduler is not None or client is not None:
        from distributed import Client, as_completed

        own = client is None
        client = client or Client(scheduler)
        try:
            futures = {client.submit(_run_tuple, a, pure=False): i for i, a in enumerate(args)}
            for done, fut in enumerate(as_completed(futures), 1):
                results[futures[fut]] = fut.result()
                if progress:
                    progress(done, len(runs))
        finally:
            if own:
                client.close()
    elif workers == 1 or len(runs) == 1:
        for i, a in enumerate(args):
            results[i] = _run_tuple(a)
            if progress:
                progress(i + 1, len(runs))
    else:
        from concurrent.futures import ProcessPoolExecutor, as_completed as cf_completed

        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(_run_tuple, a): i for i, a in enumerate(args)}
            for done, fut in enumerate(cf_completed(futures), 1):
                results[futures[fut]] = fut.result()
                if progress:
                    progress(done, len(runs))
    for r, res in zip(runs, results):
        r.update(res)
    return study, runs


def _csv(study, runs):
    keys = list(study.sweep.fields)
    metric_names = list(runs[0]["metrics"]) if runs else []
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["index", "setting", "seed"] + keys + metric_names)
    for r in runs:
        vals = [r["labels"][k] for k in keys]
        w.writerow([r["index"], r["setting"], r["seed"]] + vals + [f"{r['metrics'][m]:.10g}" for m in metric_names])
    return buf.getvalue()


def _settings(study, runs):
    """Mean metrics per setting (over seeds), in order of first appearance."""
    out = {}
    for r in runs:
        s = out.setdefault(r["setting"], {"runs": [], "labels": r["labels"]})
        s["runs"].append(r)
    for s in out.values():
        s["mean"] = {}
        for m in s["runs"][0]["metrics"]:
            vals = np.array([r["metrics"][m] for r in s["runs"]], dtype=float)
            vals = vals[np.isfinite(vals)]
            s["mean"][m] = float(vals.mean()) if vals.size else float("nan")
    return out


def _response_groups(study, runs):
    """Seed-0 runs grouped by the label of the first swept field; one group of all when each would hold one."""
    first = list(study.sweep.fields)[0]
    groups = {}
    for r in runs:
        if r["seed"] == 0:
            groups.setdefault(r["labels"][first], []).append(r)
    if len(groups) > 1 and all(len(rs) == 1 for rs in groups.values()):
        rs = [r for g in groups.values() for r in g]
        chunks = [rs[i:i + _OVERLAY_MAX] for i in range(0, len(rs), _OVERLAY_MAX)]
        return [("all settings" if len(chunks) == 1 else f"settings {i * _OVERLAY_MAX + 1}-"
                 f"{i * _OVERLAY_MAX + len(c)}", c, None) for i, c in enumerate(chunks)]
    return [(label, rs, first) for label, rs in groups.items()]


_OVERLAY_MAX = 8


def _plots(study, runs, out):
    """Overlaid responses with their bounds, then one bar chart per metric; returns (label, file) pairs."""
    from .plots import plot_responses, save_figure

    names = []
    for gi, (glabel, rs, first) in enumerate(_response_groups(study, runs)):
        traces = []
        for r in rs:
            rest = " | ".join(v for k, v in r["labels"].items() if k != first) if first else r["setting"]
            b = r.get("bounds", {"u": r["u_bounds"]})
            traces.append({"label": rest or r["setting"], "t": r["t"], "y": r["y"], "u": r["u"], "r": r["r"],
                           "u_bounds": b.get("u"), "y_bounds": b.get("y")})
        name = f"responses_{gi}.png"
        plot_responses(traces, f"{study.name}: {glabel}", out / name)
        names.append((glabel, name))
    import matplotlib.pyplot as plt

    settings = _settings(study, runs)
    for m in study.report.metrics:
        fig, ax = plt.subplots(figsize=(7, 0.35 * len(settings) + 1.2))
        labels = list(settings)
        vals = [settings[s]["mean"][m] for s in labels]
        ax.barh(range(len(labels)), vals)
        ax.set_yticks(range(len(labels)))
        ax.set_yticklabels(labels, fontsize=7)
        ax.invert_yaxis()
        ax.set_xlabel(m)
        ax.grid(True, axis="x", alpha=0.3)
        fig.suptitle(f"{study.name}: {m}")
        save_figure(fig, out / f"metric_{m}.png")
        names.append((m, f"metric_{m}.png"))
    return names


def _section_lines(sec):
    lines = [f"## {sec.title}", ""] + list(sec.text) + [""]
    for alt, name in sec.images:
        lines += [f"![{alt}]({name})", ""]
    return lines


def write_study_outputs(study, runs, out):
    """Write runs.csv, the plots and report.md (and figures.json with ``report.extra``) into ``out``.

    The figures of ``report.extra`` rebuild the settings' problems from the
    study file (``study.source``, set by :func:`load_study`).

    Returns
    -------
    pathlib.Path
        The folder.

    Raises
    ------
    StudyError
        A figure of ``report.extra`` that none of the settings can give (it
        names the study file, the key and the figure).
    """
    import json

    from .study_figures import activity_section, extra_sections

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    extras = extra_sections(study, runs, out)        # first: a study that cannot give them writes nothing
    atomic_write_text(out / "runs.csv", _csv(study, runs))
    pics = _plots(study, runs, out)
    activity = activity_section(study, runs, out)
    settings = _settings(study, runs)
    metrics = study.report.metrics
    lines = [f"# Study {study.name}", "", study.description, "",
             f"{len(runs)} runs ({len(settings)} settings x {study.monte_carlo.seeds} seed(s)); "
             "metrics are means over the seeds.", "", "## Which setting won", ""]
    for m in metrics:
        vals = {s: d["mean"][m] for s, d in settings.items() if np.isfinite(d["mean"][m])}
        if not vals:
            lines.append(f"- {m}: no finite value")
            continue
        best = min(vals, key=vals.get) if m in LOWER_IS_BETTER else max(vals, key=vals.get)
        ties = [s for s in vals if s != best and abs(vals[s] - vals[best]) <= 1e-9 * max(1.0, abs(vals[best]))]
        tie = f" (tied with {', '.join(f'`{t}`' for t in ties)})" if ties else ""
        lines.append(f"- **{m}** ({'lower' if m in LOWER_IS_BETTER else 'higher'} is better): "
                     f"`{best}` with {vals[best]:.4g}{tie}")
    lines += ["", "## Metrics", "", "| setting | " + " | ".join(metrics) + " |",
              "| --- | " + " | ".join("---" for _ in metrics) + " |"]
    for s, d in settings.items():
        cell = s.replace("|", "\\|")
        lines.append(f"| {cell} | " + " | ".join(f"{d['mean'][m]:.4g}" for m in metrics) + " |")
    lines += ["", "## Responses", "",
              "Set points dashed, input and output bounds dotted; one seed per setting.", ""]
    for label, name in pics:
        if name.startswith("responses_"):
            lines += [f"![{label}]({name})", ""]
    lines += _section_lines(activity)
    lines += ["## Metrics per setting", ""]
    for label, name in pics:
        if name.startswith("metric_"):
            lines += [f"![{label}]({name})", ""]
    for sec in extras:
        lines += _section_lines(sec)
    lines.append("All runs: [runs.csv](runs.csv)." + (" The numbers of the figures: [figures.json](figures.json)."
                                                      if extras else ""))
    if extras:
        atomic_write_text(out / "figures.json",
                          json.dumps({sec.name: sec.data for sec in extras}, indent=1, allow_nan=True) + "\n")
    atomic_write_text(out / "report.md", "\n".join(lines) + "\n")
    return out
