"""The report of a study: ``runs.csv``, the response and metric plots, the activity and ``report.md``.

Everything is in the runs' absolute frame (bounds shifted by the operating
point, see :func:`mpcgen.app.scenario.problem_bounds`), with each channel's
unit and the model's time unit.  A study of a plant with several outputs or
inputs gets a column per channel in ``runs.csv`` and the tables, a panel per
channel in the response plots and a row per input in the activity figure; it
ranks its settings by the aggregates of :data:`mpcgen.app.scenario.AGGREGATES`
(for one output and one input, that channel's numbers).
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from ...output import atomic_write_text
from ..metrics import bound_mask
from .sections import FigureSection, fmt, table

__all__ = ["LOWER_IS_BETTER", "write_study_outputs", "activity_section"]

LOWER_IS_BETTER = ("iae", "overshoot_pct", "settling_time", "rise_time", "abs_offset", "u_range", "std")

#: Metrics of one input channel (the others are of one output channel).
_INPUT_METRICS = ("u_min", "u_max", "u_range")
#: The short name of each aggregate in a column header (see :data:`mpcgen.app.scenario.AGGREGATES`).
_AGG_SHORT = {"iae": "sum", "offset": "largest |offset|", "u_min": "min"}


def _unit(u):
    return f" [{u}]" if u else ""


def _names(runs):
    r = runs[0]
    return r["names"]["y"], r["names"]["u"]


def _channels(metric, runs):
    """The channels a metric is computed on (inputs or outputs) and the key of their metrics in a run."""
    ynames, unames = _names(runs)
    return (unames, "inputs") if metric in _INPUT_METRICS else (ynames, "outputs")


def _mean(values):
    vals = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.mean(vals)) if vals else (None if all(v is None for v in values) else float("nan"))


def _setting_runs(runs):
    out = {}
    for r in runs:
        out.setdefault(r["setting"], []).append(r)
    return out


def _setting_means(runs):
    """Per setting, the mean over its seeds of the aggregate activity and of every input's and output's activity."""
    means = {}
    for s, rs in _setting_runs(runs).items():
        m = {"activity": {k: _mean([r["activity"][k] for r in rs]) for k in rs[0]["activity"]},
             "inputs": {n: {k: _mean([r["inputs"][n].get(k) for r in rs]) for k in rs[0]["inputs"][n]}
                        for n in rs[0]["inputs"]},
             "outputs": {n: {"y_outside_pct": _mean([r["outputs"][n].get("y_outside_pct") for r in rs])}
                         for n in rs[0]["outputs"]}}
        means[s] = m
    return means


def _ranking_sentence(values, what, fmt_value):
    """"`a` most ... and `b` least", naming ties, or one phrase when every setting has the same value."""
    vals = {s: v for s, v in values.items() if v is not None and math.isfinite(v)}
    if not vals:
        return None
    hi, lo = max(vals.values()), min(vals.values())
    close = 1e-9 * max(1.0, abs(hi))
    if hi - lo <= close:
        return f"{what[2]} {fmt_value(hi)}" + (" with every setting." if len(vals) > 1 else ".")
    most = [s for s, v in vals.items() if hi - v <= close]
    least = [s for s, v in vals.items() if v - lo <= close]

    def names(ss):
        return ", ".join(f"`{s}`" for s in ss[:4]) + (f" and {len(ss) - 4} more" if len(ss) > 4 else "")

    return (f"{what[0]} {names(most)} ({fmt_value(hi)}) and {what[1]} {names(least)} ({fmt_value(lo)}).")


def activity_section(study, runs, out):
    """The input and constraint activity of every setting: ``activity.png``, a table and a sentence.

    The input is compared with its bounds in the frame of the run (absolute
    values, absolute bounds); a plant with several inputs has a row per
    setting and input in the figure and a column per input in the table.

    Parameters
    ----------
    study : StudyFile
    runs : list of dict
    out : pathlib.Path
        The output folder.

    Returns
    -------
    FigureSection
    """
    from ..plots import plot_activity

    settings = [r for r in runs if r["seed"] == 0]
    means = _setting_means(runs)
    ynames, unames = _names(runs)
    uunits = runs[0]["units"]["u"]
    mimo_u = len(unames) > 1
    T = max(len(r["t"]) for r in settings)
    t = next(r["t"] for r in settings if len(r["t"]) == T)
    rows = len(settings) * len(unames)
    du = np.full((rows, T), np.nan)
    mask = np.zeros((rows, T), dtype=int)
    labels = []
    bounded = False
    for i, r in enumerate(settings):
        for j, name in enumerate(unames):
            row = i * len(unames) + j
            u = np.asarray(r["u"][j], dtype=float)
            du[row, 1:u.size] = np.abs(np.diff(u))
            lo, hi = r["bounds"]["u"][j]
            bounded = bounded or lo is not None or hi is not None
            one = hi if hi is not None else lo
            scale = None if one is None else max(1.0, abs(one - r["op"]["u"][j]))
            mask[row, :u.size] = bound_mask(u, lo, hi, scale=scale)
            labels.append(f"{r['setting']} · {name}" if mimo_u else r["setting"])
    plot_activity(labels, t, mask if bounded else None, du, out / "activity.png",
                  f"{study.name}: input and constraint activity (absolute bounds)",
                  time_unit=runs[0].get("time_unit", "s"))
    cols = []          # (header, getter)
    for j, name in enumerate(unames):
        pre = f"{name} " if mimo_u else "u "
        for key, text in (("u_at_max_pct", "at upper bound (%)"), ("u_at_min_pct", "at lower bound (%)"),
                          ("du_at_bound_pct", "Δu at a rate bound (%)")):
            if any(m["inputs"][name].get(key) is not None for m in means.values()):
                head = pre + text if key != "du_at_bound_pct" else (f"{name} " if mimo_u else "") + text
                cols.append((head, lambda m, n=name, k=key: m["inputs"][n].get(k)))
    for name in ynames:
        if any(m["outputs"][name]["y_outside_pct"] is not None for m in means.values()):
            head = f"{name} outside its bounds (%)" if len(ynames) > 1 else "y outside its bounds (%)"
            cols.append((head, lambda m, n=name: m["outputs"][n]["y_outside_pct"]))
    du_unit = uunits[0] if len(set(uunits)) == 1 else ""
    if mimo_u:
        for name, unit in zip(unames, uunits):
            cols.append((f"Σ|Δ{name}|{_unit(unit)}", lambda m, n=name: m["inputs"][n]["sum_abs_du"]))
        cols.append((f"max |Δu|{_unit(du_unit)}", lambda m: m["activity"]["max_abs_du"]))
    else:
        cols += [(f"Σ|Δu|{_unit(du_unit)}", lambda m: m["activity"]["sum_abs_du"]),
                 (f"max |Δu|{_unit(du_unit)}", lambda m: m["activity"]["max_abs_du"])]
    trows = [[s] + [fmt(get(m)) for _, get in cols] for s, m in means.items()]
    text = []
    if bounded:
        share = {s: m["activity"]["u_at_bound_pct"] for s, m in means.items()}
        which = "An input" if mimo_u else "The input"
        text.append(_ranking_sentence(share, (f"{which} sits at a bound longest with", "least with",
                                              f"{which} sits at a bound for"),
                                      lambda v: f"{v:.3g} % of the samples"))
        if mimo_u:
            text.append("(The share is that of the input at a bound longest; the table has every input.)")
    else:
        text.append("No setting has input bounds; the figure shows how much the input moves.")
    moves = {s: m["activity"]["sum_abs_du"] for s, m in means.items()}
    what = ("The inputs move most (Σ|Δu| summed over them) with", "least with", "The inputs move by") if mimo_u \
        else ("The input moves most with", "least with", "The input moves by")
    sentence = _ranking_sentence(moves, what, lambda v: f"Σ|Δu| = {v:.4g}{' ' + du_unit if du_unit else ''}")
    if sentence is not None:
        text.append(sentence)
    text = [" ".join(text), ""] + table(["setting"] + [c[0] for c in cols], trows)
    data = {s: {"activity": m["activity"], "inputs": m["inputs"], "outputs": m["outputs"]} for s, m in means.items()}
    return FigureSection("activity", "Input and constraint activity", text,
                         [("input and constraint activity", "activity.png")], {"settings": data})


def _value_cell(v):
    """A swept value as CSV text: numbers and strings as written, tables and lists as compact JSON."""
    if isinstance(v, str):
        return v
    if isinstance(v, bool):
        return json.dumps(v)
    if isinstance(v, (int, float)):
        return repr(v)
    return json.dumps(v, separators=(",", ":"), sort_keys=False)


def _num(v):
    return "" if v is None else f"{v:.10g}"


def _csv(study, runs):
    """runs.csv: per run its swept values and labels, the aggregate metrics, every channel's metrics and activity."""
    keys = list(study.sweep.fields)
    metric_names = list(runs[0]["metrics"]) if runs else []
    r0 = runs[0]
    ynames, unames = _names(runs)
    units, cu = r0["metric_units"], r0["channel_units"]
    head = ["index", "setting", "seed"]
    for k in keys:
        head += [k, f"{k} label"]
    head += [m + _unit(units[m]) for m in metric_names]
    out_keys = [k for k in r0["outputs"][ynames[0]] if k != "segment"]
    in_keys = list(r0["inputs"][unames[0]])
    head += [f"{k}_{n}" + _unit(cu["outputs"][n].get(k, "%")) for n in ynames for k in out_keys]
    head += [f"{k}_{n}" + _unit(cu["inputs"][n].get(k, "")) for n in unames for k in in_keys]
    head += ["qp_failures", "qp_failure_statuses"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(head)
    for r in runs:
        row = [r["index"], r["setting"], r["seed"]]
        for k in keys:
            row += [_value_cell(r["overrides"][k]), r["labels"][k]]
        row += [_num(r["metrics"][m]) for m in metric_names]
        row += [_num(r["outputs"][n].get(k)) for n in ynames for k in out_keys]
        row += [_num(r["inputs"][n].get(k)) for n in unames for k in in_keys]
        row += [int(r.get("qp_failures", 0)),
                "; ".join(f"{st} {c}" for st, c in (r.get("qp_failure_statuses") or {}).items())]
        w.writerow(row)
    return buf.getvalue()


def _qp_failure_lines(settings):
    """The report's account of the QPs that were not solved: per setting, the samples and their statuses."""
    bad = {s: d for s, d in settings.items() if any(r.get("qp_failures", 0) for r in d["runs"])}
    if not bad:
        return []
    lines = ["## QP failures", "",
             "The controller's QP was not solved at some samples (the controller applied its fallback input "
             "there; the per-run counts are the `qp_failures` column of runs.csv):", ""]
    for s, d in bad.items():
        runs = d["runs"]
        total = sum(int(r.get("qp_failures", 0)) for r in runs)
        steps = sum(int(r.get("steps", 0)) for r in runs)
        statuses = {}
        for r in runs:
            for st, c in (r.get("qp_failure_statuses") or {}).items():
                statuses[st] = statuses.get(st, 0) + c
        of = f" of {steps} samples" if steps else " samples"
        lines.append(f"- `{s}`: {total}{of} over {len(runs)} run(s)"
                     + (f" ({', '.join(f'{st}: {c}' for st, c in statuses.items())})" if statuses else ""))
    return lines + [""]


def _settings(study, runs):
    """Mean metrics per setting (over seeds), aggregate and per channel, in order of first appearance."""
    out = {}
    for s, rs in _setting_runs(runs).items():
        d = {"runs": rs, "labels": rs[0]["labels"], "mean": {}, "outputs": {}, "inputs": {}}
        for m in rs[0]["metrics"]:
            d["mean"][m] = _nan_mean([r["metrics"][m] for r in rs])
        for n in rs[0]["outputs"]:
            d["outputs"][n] = {k: _nan_mean([r["outputs"][n][k] for r in rs])
                               for k in rs[0]["outputs"][n] if k not in ("segment", "y_outside_pct")}
        for n in rs[0]["inputs"]:
            d["inputs"][n] = {k: _nan_mean([r["inputs"][n][k] for r in rs]) for k in _INPUT_METRICS}
        out[s] = d
    return out


def _nan_mean(values):
    vals = np.array([np.nan if v is None else v for v in values], dtype=float)
    vals = vals[np.isfinite(vals)]
    return float(vals.mean()) if vals.size else float("nan")


def _channel_value(d, metric, name, runs):
    _, key = _channels(metric, runs)
    return d[key][name][metric]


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

#: How a bar chart marks a setting without a value (NaN or None) of a metric: its tag and what it means.
_MISSING = {"settling_time": ("n/s", "did not settle"), "rise_time": ("n/r", "did not rise to 90 %"),
            "overshoot_pct": ("n/a", "no set-point step")}


def _plots(study, runs, out):
    """Overlaid responses with their bounds, then one bar chart per metric; returns (label, file) pairs."""
    from ..plots import plot_responses, save_figure

    names = []
    r0 = runs[0]
    for gi, (glabel, rs, first) in enumerate(_response_groups(study, runs)):
        traces = []
        for r in rs:
            rest = " | ".join(v for k, v in r["labels"].items() if k != first) if first else r["setting"]
            traces.append({"label": rest or r["setting"], "t": r["t"], "y": r["y"], "u": r["u"], "r": r["r"],
                           "u_bounds": [tuple(b) for b in r["bounds"]["u"]],
                           "y_bounds": [tuple(b) for b in r["bounds"]["y"]]})
        name = f"responses_{gi}.png"
        plot_responses(traces, f"{study.name}: {glabel}", out / name, output_names=r0["names"]["y"],
                       input_names=r0["names"]["u"], output_units=r0["units"]["y"], input_units=r0["units"]["u"],
                       time_unit=r0.get("time_unit", "s"))
        names.append((glabel, name))
    import matplotlib.pyplot as plt

    settings = _settings(study, runs)
    labels = list(settings)
    for m in study.report.metrics:
        chans, _ = _channels(m, runs)
        series = [("aggregate", [settings[s]["mean"][m] for s in labels])]
        if len(chans) > 1:
            series = [(n, [_channel_value(settings[s], m, n, runs) for s in labels]) for n in chans] + \
                [(f"{_AGG_SHORT.get(m, 'max')} over the {'inputs' if m in _INPUT_METRICS else 'outputs'}",
                  series[0][1])]
        k = len(series)
        fig, ax = plt.subplots(figsize=(7, (0.35 if k == 1 else 0.22 * k + 0.15) * len(labels) + 1.2))
        height = 0.8 / k
        finite = [v for _, vals in series for v in vals if v is not None and np.isfinite(v)]
        span = max([abs(v) for v in finite] + [0.0]) or 1.0
        tag, meaning = _MISSING.get(m, ("n/a", "no value"))
        missing = 0
        for i, (sname, vals) in enumerate(series):
            pos = np.arange(len(labels)) + (i - (k - 1) / 2) * height
            vals = [np.nan if v is None else v for v in vals]
            ax.barh(pos, vals, height=height, color=f"C{i}",
                    label=sname if k > 1 else None, hatch="//" if k > 1 and i == k - 1 else None)
            for y, v in zip(pos, vals):   # a bar without a value: a hatched stub and its tag at the baseline
                if not np.isfinite(v):
                    missing += 1
                    ax.barh(y, 0.03 * span, height=height * 0.9, left=0.0, facecolor="none", edgecolor="0.45",
                            hatch="xxx", linewidth=0.6)
                    ax.text(0.04 * span, y, tag, va="center", ha="left", fontsize=7, color="0.25")
        ax.set_yticks(range(len(labels)))
        ax.set_yticklabels(labels, fontsize=7)
        ax.invert_yaxis()
        ax.set_xlabel(m + _unit(r0["metric_units"].get(m, ""))
                      + (f"  ({tag}: {meaning})" if missing else ""))
        ax.grid(True, axis="x", alpha=0.3)
        if k > 1:        # beside the axes, never over the bars
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False)
        fig.suptitle(f"{study.name}: {m}")
        save_figure(fig, out / f"metric_{m}.png")
        names.append((m, f"metric_{m}.png"))
    return names


def _section_lines(sec):
    lines = [f"## {sec.title}", ""] + list(sec.text) + [""]
    for alt, name in sec.images:
        lines += [f"![{alt}]({name})", ""]
    return lines


def _winner(vals, m):
    vals = {s: v for s, v in vals.items() if v is not None and np.isfinite(v)}
    if not vals:
        return None
    opt = min(vals.values()) if m in LOWER_IS_BETTER else max(vals.values())
    close = [s for s in vals if abs(vals[s] - opt) <= 1e-9 * max(1.0, abs(opt))]   # in the study's order
    return close[0], vals[close[0]], close[1:]


def _frame_sentence(runs):
    """Which frame and units the report is in: absolute values, the operating point, the time unit."""
    r0 = runs[0]
    ops = {json.dumps(r["op"]) for r in runs}

    def vals(kind):
        return ", ".join(f"{n} = {v:.6g}{(' ' + u) if u else ''}"
                         for n, v, u in zip(r0["names"][kind], r0["op"][kind], r0["units"][kind]))

    op = (f"the operating point is {vals('y')} and {vals('u')}" if len(ops) == 1
          else "the operating point differs between settings")
    return (f"Values are absolute ({op}); the bounds of the problem file, deviations from that point, are drawn "
            f"and compared in the same absolute frame.  Times are in {r0.get('time_unit', 's')}.")


def write_study_outputs(study, runs, out):
    """Write runs.csv, the plots and report.md (and figures.json with ``report.extra``) into ``out``.

    The folder is written whole or not at all (:func:`mpcgen.folders.install_folder`): files
    the user added to an earlier report stay, a folder mpcgen did not write is refused.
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
    mpcgen.folders.FolderError
        ``out`` is not an mpcgen folder, or cannot be written.
    """
    from ...folders import install_folder

    return install_folder(out, lambda tmp: _write_into(study, runs, tmp), "study", legacy=_legacy_study_folder)


def _legacy_study_folder(path):
    """A study folder written before manifests: its report and its table."""
    return (path / "report.md").is_file() and (path / "runs.csv").is_file()


def _write_into(study, runs, out):
    from ..scenario import AGGREGATES
    from .figures import extra_sections

    extras = extra_sections(study, runs, out)        # first: a study that cannot give them writes nothing
    atomic_write_text(out / "runs.csv", _csv(study, runs))
    pics = _plots(study, runs, out)
    activity = activity_section(study, runs, out)
    settings = _settings(study, runs)
    metrics = study.report.metrics
    ynames, unames = _names(runs)
    units = runs[0]["metric_units"]
    cu = runs[0]["channel_units"]
    mimo = len(ynames) > 1 or len(unames) > 1
    lines = [f"# Study {study.name}", "", study.description, "",
             f"{len(runs)} runs ({len(settings)} settings x {study.monte_carlo.seeds} seed(s)); "
             "metrics are means over the seeds.  " + _frame_sentence(runs), ""]
    if mimo:
        used = [m for m in metrics if len(_channels(m, runs)[0]) > 1]
        lines += [f"The plant has {len(ynames)} outputs ({', '.join(ynames)}) and {len(unames)} inputs "
                  f"({', '.join(unames)}); each metric is given per channel, and the settings are ranked by "
                  "its aggregate: " + "; ".join(f"{m}: {AGGREGATES[m]}" for m in used) + ".  Step metrics "
                  "(rise, overshoot, settling) are those of each output's first set-point segment, from the "
                  "change to the next event of the scenario.", ""]
    else:
        lines += ["Step metrics (rise, overshoot, settling) are those of the first set-point segment, from the "
                  "change to the next event of the scenario (another set-point change, a disturbance onset).", ""]
    tu = runs[0].get("time_unit", "s")
    segs = [(n, o["segment"]) for n, o in runs[0]["outputs"].items() if o.get("segment")]
    if segs:
        def until(seg):
            return "the end of the run" if seg["until"] == "end of the run" else \
                f"the {seg['until']} at {seg['t_end']:g} {tu}"

        lines += ["Here (first setting): " + "; ".join(
            (f"{n}: " if mimo else "") + f"from the {seg['cause']} at {seg['t_start']:g} {tu} to {until(seg)}"
            for n, seg in segs) + ".", ""]
    lines += _qp_failure_lines(settings)
    lines += ["## Which setting won", ""]
    for m in metrics:
        w = _winner({s: d["mean"][m] for s, d in settings.items()}, m)
        better = "lower" if m in LOWER_IS_BETTER else "higher"
        chans, _ = _channels(m, runs)
        per = ""
        if len(chans) > 1:
            parts = []
            for n in chans:
                vals = {s: _channel_value(d, m, n, runs) for s, d in settings.items()}
                wn = _winner(vals, m)
                if wn is None:
                    parts.append(f"{n}: no finite value")
                elif len(wn[2]) == len(vals) - 1 and len(vals) > 1:
                    parts.append(f"{n}: {wn[1]:.4g} with every setting")
                else:
                    parts.append(f"{n}: `{wn[0]}` with {wn[1]:.4g}")
            per = f"; per channel, {'; '.join(parts)}"
        if w is None:
            lines.append(f"- **{m}** ({better} is better): no finite value{per}")
            continue
        best, val, ties = w
        tie = f" (tied with {', '.join(f'`{t}`' for t in ties)})" if ties else ""
        agg = f" ({AGGREGATES[m]})" if len(chans) > 1 else ""
        unit = f" {units[m]}" if units[m] and units[m] != "%" else units[m]
        lines.append(f"- **{m}**{agg} ({better} is better): `{best}` with {val:.4g}{unit}{tie}{per}")
    head, getters = ["setting"], []
    for m in metrics:
        chans, key = _channels(m, runs)
        if len(chans) > 1:
            for n in chans:
                head.append(f"{m} {n}{_unit(cu[key][n][m])}")
                getters.append(lambda d, m=m, n=n: _channel_value(d, m, n, runs))
            head.append(f"{m} ({_AGG_SHORT.get(m, 'max')}){_unit(units[m])}")
        else:
            head.append(m + _unit(units[m]))
        getters.append(lambda d, m=m: d["mean"][m])
    lines += ["", "## Metrics", ""] + table(head, [[s] + [f"{g(d):.4g}" for g in getters]
                                                  for s, d in settings.items()])
    lines += ["", "## Responses", "",
              "Set points dashed, input and output bounds dotted (absolute, like the signals); one seed per setting"
              + ("; one panel per output and input." if mimo else "."), ""]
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
    lines.append("All runs: [runs.csv](runs.csv) (each swept value and its label, the aggregate metrics and those of "
                 "every channel, with units)." + (" The numbers of the figures: [figures.json](figures.json)."
                                                  if extras else ""))
    if extras:
        atomic_write_text(out / "figures.json",
                          json.dumps({sec.name: sec.data for sec in extras}, indent=1, allow_nan=True) + "\n")
    atomic_write_text(out / "report.md", "\n".join(lines) + "\n")
    return out
