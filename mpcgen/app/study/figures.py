"""The analysis figures of a study report (``[report] extra``) and the input activity of every study.

A study file may ask for figures beyond the responses and metric bars::

    [report]
    metrics = ["iae", "overshoot_pct"]
    extra = ["pole_loci", "gain_characteristics"]

Each name in :data:`EXTRA_FIGURES` is a function here that takes the study's
settings (their seed-0 runs, and their problems rebuilt from the study file),
computes what the figure shows, draws it with :mod:`mpcgen.app.plots` and returns
a :class:`FigureSection`: the report's section title, a sentence or two and a
table computed from the numbers, the PNG files and the numbers themselves
(written to ``figures.json``).  A figure that none of the settings can give
(``pole_loci`` without an ``ogpc`` controller, ...) is a
:class:`~mpcgen.app.study.StudyError` naming the study file, the key and the figure.
"""

from __future__ import annotations

import math

import numpy as np

from ...errors import StudyError
from .schema import load_study, run_problem_of
from .sections import FigureSection, complex_list, fmt, fmt_poles, num, table, y_op

__all__ = ["StudyContext", "extra_sections", "pole_loci_section", "gain_characteristics_section",
           "strong_stability_section", "parameter_estimates_section", "spectra_section", "stabilizing_limits",
           "settled_level", "welch_psd", "closed_loop_resonance"]

class StudyContext:
    """The study, its runs, and the problems of its settings rebuilt from the study file.

    Parameters
    ----------
    study : StudyFile
        As read by :func:`mpcgen.app.study.load_study` (its ``source`` is needed).
    runs : list of dict
        As returned by :func:`mpcgen.app.study.run_study`.

    Attributes
    ----------
    path : pathlib.Path
        The study file.
    settings : list of dict
        The seed-0 run of each setting, in order.
    """

    def __init__(self, study, runs):
        if study.source is None:
            raise StudyError(f"study {study.name}: report.extra: the figures rebuild the settings' problems "
                             "from the study file; read the study with load_study")
        _, self.path, self.base_data, self.base_path = load_study(study.source)
        self.study = study
        self.runs = runs
        self.settings = [r for r in runs if r["seed"] == 0]
        self._problems = {}
        self._built = {}

    def problem(self, run):
        """The validated problem of a run (base file, overrides, seed)."""
        if run["index"] not in self._problems:
            self._problems[run["index"]] = run_problem_of(self.base_data, run["overrides"], run["seed"],
                                                          str(self.path))
        return self._problems[run["index"]]

    def built(self, run):
        """The :class:`~mpcgen.app.problem.BuiltProblem` of a run (cached)."""
        from ..problem import build

        if run["index"] not in self._built:
            self._built[run["index"]] = build(self.problem(run), self.base_path)
        return self._built[run["index"]]

    def error(self, figure, message):
        """A StudyError naming the study file, ``report.extra`` and the figure."""
        return StudyError(f"{self.path}: report.extra: {figure!r} {message}")

    def controller_types(self):
        """The controller types of the settings, in order, without repeats (for error messages)."""
        return ", ".join(dict.fromkeys(self.problem(r).controller.type for r in self.settings))


# ------------------------------------------------------------------------------------------ helpers

# ------------------------------------------------------------------------------------------ pole loci

def stabilizing_limits(sysd, N, lams, d=None, rtol=1e-4):
    """The stabilising ranges of lambda from a sweep, with the limits inside the sweep refined by bisection.

    Parameters
    ----------
    sysd : DiscreteLTI
    N : int
    lams : array_like
        The sweep (positive).
    d : int, optional
    rtol : float, optional
        Relative width to which a limit is bisected (in log lambda).

    Returns
    -------
    list of dict
        Each with ``low`` and ``high``: a limit (the last stable lambda of
        the bisection), or None where the range reaches the end of the sweep;
        and ``sweep``, the (first, last) stable swept values.
    """
    from ...control.ogpc import OptimalGPC, stabilizing_lambda_range

    lams = np.sort(np.asarray(lams, dtype=float))

    def stable(lam):
        return OptimalGPC(sysd, N, lam, d).is_stable()

    def bisect(good, bad):
        while max(good, bad) / min(good, bad) > 1 + rtol:
            mid = math.sqrt(good * bad)
            good, bad = (mid, bad) if stable(mid) else (good, mid)
        return good

    out = []
    for lo, hi in stabilizing_lambda_range(sysd, N, lams, d):
        i, j = int(np.searchsorted(lams, lo)), int(np.searchsorted(lams, hi))
        out.append({"low": None if i == 0 else bisect(lo, lams[i - 1]),
                    "high": None if j == lams.size - 1 else bisect(hi, lams[j + 1]), "sweep": (lo, hi)})
    return out


def pole_loci_section(ctx, out):
    """``pole_loci``: A - BF over lambda for the first ogpc setting (Kobayashi et al. 1999, section 2.2).

    The loci over lambda = 1e-12 ... 1e6 (181 values), the limits as lambda
    -> 0 (the plant zeros and d poles at the origin, eq 27) and lambda -> inf
    (eig A, eq 28), the design poles, and the stabilising range with its
    limits bisected.
    """
    from ...control.ogpc import OptimalGPC, pole_loci
    from ..plots import plot_pole_loci

    cands = [r for r in ctx.settings if ctx.problem(r).controller.type == "ogpc"]
    if not cands:
        raise ctx.error("pole_loci", f"needs a setting with an ogpc controller; the settings have "
                                     f"{ctx.controller_types()}")
    run = cands[0]
    c = ctx.problem(run).controller
    sysd = ctx.built(run).sysd
    lams = np.logspace(-12, 6, 181)
    loci = pole_loci(sysd, c.N, lams, c.d)
    design = OptimalGPC(sysd, c.N, c.lam, c.d)
    d = design.d
    zeros = np.concatenate([np.atleast_1d(sysd.zeros()), np.zeros(d)]) if sysd.nu == 1 and sysd.ny == 1 else None
    eig_a = np.linalg.eigvals(sysd.A)
    limits = stabilizing_limits(sysd, c.N, lams, c.d)
    marks = {f"design lambda = {c.lam:g}": design.poles()} if np.isscalar(c.lam) else {}
    for lim in limits:
        for side in ("low", "high"):
            if lim[side] is not None:
                marks[f"stability limit lambda = {lim[side]:.4g}"] = OptimalGPC(sysd, c.N, lim[side], c.d).poles()
    plot_pole_loci(lams, loci, zeros, eig_a, out / "pole_loci.png",
                   f"{ctx.study.name}: poles of A - BF against lambda (N = {c.N})", marks)
    radius = float(np.max(np.abs(design.poles())))
    if not limits:
        stab = f"No swept λ from {lams[0]:g} to {lams[-1]:g} stabilises the loop (N = {c.N})."
    elif len(limits) == 1 and limits[0]["low"] is None and limits[0]["high"] is None:
        stab = (f"Every swept λ from {lams[0]:g} to {lams[-1]:g} stabilises the loop (N = {c.N}): the largest pole "
                f"modulus over the sweep is {np.abs(loci).max():.4g}.")
    else:
        parts = []
        for lim in limits:
            lo = f"{lams[0]:g} (the smallest swept)" if lim["low"] is None else f"{lim['low']:.4g}"
            hi = f"{lams[-1]:g} (the largest swept)" if lim["high"] is None else f"{lim['high']:.4g}"
            parts.append(f"{lo} ≤ λ ≤ {hi}")
        stab = (f"The loop is stable for {' and '.join(parts)} (N = {c.N}; limits inside the sweep bisected to "
                "1e-4 relative; beyond them a pole leaves the unit circle).")
    limit0 = ("the plant zeros and the origin, " + fmt_poles(zeros) if zeros is not None
              else "the transmission zeros and the origin")
    asym = (f"As λ → 0 the poles approach {limit0} "
            f"(at λ = {lams[0]:g}: {fmt_poles(loci[0])}); as λ → ∞ they approach eig(A) = {fmt_poles(eig_a)} "
            f"(at λ = {lams[-1]:g}: {fmt_poles(loci[-1])}).")
    des = (f"At the design λ = {c.lam} of `{run['setting']}` the poles are {fmt_poles(design.poles())} "
           f"(largest modulus {radius:.4g}; A - BF does not depend on ξ or the observer).")
    data = {"setting": run["setting"], "N": c.N, "d": d, "lam_design": c.lam,
            "lam_sweep": [float(lams[0]), float(lams[-1]), int(lams.size)],
            "stable_ranges": [{"low": lim["low"], "high": lim["high"], "sweep": [float(v) for v in lim["sweep"]]}
                              for lim in limits],
            "design_poles": complex_list(design.poles()), "design_radius": radius,
            "max_radius": float(np.abs(loci).max()),
            "poles_smallest_lam": complex_list(loci[0]), "poles_largest_lam": complex_list(loci[-1]),
            "zeros_and_origin": None if zeros is None else complex_list(zeros), "eig_A": complex_list(eig_a)}
    return FigureSection("pole_loci", "Pole loci against λ (Kobayashi et al. 1999, section 2.2)", [" ".join([stab, asym, des])],
                         [("pole loci", "pole_loci.png")], data)


# ------------------------------------------------------------------------------------------ Fig. 5

def gain_characteristics_section(ctx, out):
    """``gain_characteristics``: |S_i| and the noise-to-input gain of every linear SISO loop (Kobayashi et al. 1999, Fig. 5).

    Eligible settings: the optimal GPC with its Kalman predictor (and
    integrator) and Clarke's GPC without constraints; the others are listed
    as skipped.  Frequencies: four decades up to the Nyquist frequency pi/Ts.
    """
    from ...control.frequency import gain_characteristics
    from ..plots import plot_gain_characteristics

    curves, rows, skipped, per = {}, [], [], {}
    Ts = None
    for r in ctx.settings:
        built = ctx.built(r)
        c, sysd = built.controller, built.sysd
        if sysd.nu != 1 or sysd.ny != 1:
            skipped.append(r["setting"])
            continue
        K = c.feedback_controller()
        if K is None:
            skipped.append(r["setting"])
            continue
        Ts = Ts or sysd.Ts
        wn = math.pi / sysd.Ts
        w = np.logspace(math.log10(wn) - 4, math.log10(wn), 401)
        w[-1] = wn
        g = gain_characteristics(sysd, K, w)
        curves[r["setting"]] = g
        k = int(np.argmax(g["input_sensitivity_db"]))
        per[r["setting"]] = {"omega_low": float(w[0]), "si_low_db": float(g["input_sensitivity_db"][0]),
                             "si_peak_db": float(g["input_sensitivity_db"][k]), "si_peak_omega": float(w[k]),
                             "noise_low_db": float(g["noise_to_input_db"][0]),
                             "nyquist": wn, "noise_nyquist_db": float(g["noise_to_input_db"][-1])}
    if not curves:
        raise ctx.error("gain_characteristics", "needs a SISO setting with an unconstrained ogpc controller with "
                                                "observer = 'kalman' or a clarke controller; the settings have "
                                                f"{ctx.controller_types()}")
    plot_gain_characteristics(curves, Ts, out / "gain_characteristics.png",
                              f"{ctx.study.name}: gain characteristics (Kobayashi et al. 1999, Fig. 5)")
    for s, v in per.items():
        rows.append([s, f"{v['si_low_db']:.1f}", f"{v['si_peak_db']:.1f} at {v['si_peak_omega']:.3g} rad/s",
                     f"{v['noise_low_db']:.1f}", f"{v['noise_nyquist_db']:.1f}"])
    low = {s: v["si_low_db"] for s, v in per.items()}
    nyq = {s: v["noise_nyquist_db"] for s, v in per.items()}
    w0 = next(iter(per.values()))["omega_low"]
    wn = next(iter(per.values()))["nyquist"]
    best, noisy = min(low, key=low.get), max(nyq, key=nyq.get)
    quiet = min(nyq, key=nyq.get)
    text = [f"At ω = {w0:.3g} rad/s the input sensitivity |S_i| is "
            + ", ".join(f"{v:.1f} dB (`{s}`)" for s, v in low.items())
            + f": `{best}` rejects a disturbance at the plant input best.  At the Nyquist frequency "
            f"π/Ts = {wn:.4g} rad/s the gain from observation noise to the input is "
            + ", ".join(f"{v:.1f} dB (`{s}`)" for s, v in nyq.items())
            + f": `{noisy}` passes the most measurement noise to the input and `{quiet}` the least "
            "(the trade-off of Kobayashi et al. 1999, Fig. 5)."
            + (f"  Not linear SISO loops, so not shown: {', '.join(f'`{s}`' for s in skipped)}." if skipped else ""),
            ""] + table(["setting", "|S_i| at the lowest ω (dB)", "peak |S_i| (dB)",
                          "noise gain at the lowest ω (dB)", "noise gain at Nyquist (dB)"], rows)
    return FigureSection("gain_characteristics", "Gain characteristics (Kobayashi et al. 1999, Fig. 5)", text,
                         [("gain characteristics", "gain_characteristics.png")],
                         {"settings": per, "skipped": skipped})


# ------------------------------------------------------------------------------------------ Yanou et al.

def settled_level(y, w, cut, min_len=10):
    """Mean of y / w over the second half of each constant stretch of w from sample ``cut`` on.

    Parameters
    ----------
    y, w : array_like
        Output and set point (deviations from the operating point).
    cut : int
        First sample to consider (the feedback cut).
    min_len : int, optional
        Stretches shorter than this are ignored.

    Returns
    -------
    (float, int)
        The level (NaN if no sample qualifies) and the number of samples averaged.
    """
    y = np.asarray(y, dtype=float)
    w = np.asarray(w, dtype=float)
    T = w.size
    starts = [cut] + [k for k in range(cut + 1, T) if w[k] != w[k - 1]]
    ends = starts[1:] + [T]
    idx = [k for a, b in zip(starts, ends) if b - a >= min_len for k in range(a + (b - a) // 2, b) if w[k] != 0]
    if not idx:
        return float("nan"), 0
    idx = np.array(idx)
    return float(np.mean(y[idx] / w[idx])), int(idx.size)


_TYPE_NAMES = {"strong": "known-model", "stc": "self-tuning"}


def strong_stability_section(ctx, out):
    """``strong_stability``: the output after the feedback cut against s(alpha) (Yanou et al., eq 16, Figs 5-6).

    Eligible settings: ``strong`` and ``stc`` controllers with a
    ``simulation.feedback_cut`` inside the run.  s(alpha) is that of the
    strongly stable GPC designed on the true (problem) model; the measured
    level is :func:`settled_level` after the cut.
    """
    from ...control import StronglyStableGPC
    from ..plots import plot_strong_stability

    cands = []
    for r in ctx.settings:
        p = ctx.problem(r)
        cut = None if p.simulation is None else p.simulation.feedback_cut
        if p.controller.type in ("strong", "stc") and cut is not None and cut < len(r["t"]):
            cands.append((r, p, cut))
    if not cands:
        raise ctx.error("strong_stability", "needs a setting with a strong or stc controller and a "
                                            "simulation.feedback_cut inside the run; the settings have "
                                            f"{ctx.controller_types()}")
    per, traces, groups = {}, [], {}
    first = None
    for r, p, cut in cands:
        c = p.controller
        built = ctx.built(r)
        law = StronglyStableGPC.from_lti(built.sysd, c.N1, c.N2, c.Nu, c.lam, c.alpha)
        first = law if first is None else first
        y0 = y_op(built)
        s = float(law.strong_stability_rate())
        level, n = settled_level(np.asarray(r["y"][0]) - y0, np.asarray(r["r"][0]) - y0, cut)
        per[r["setting"]] = {"type": c.type, "alpha": float(c.alpha), "s": s, "level": num(level), "samples": n,
                             "cut": cut, "cut_time": float(r["t"][cut])}
        g = groups.setdefault(c.type, ([], []))
        g[0].append(float(c.alpha))
        g[1].append(level)
    shown = "strong" if "strong" in groups else next(iter(groups))
    for r, p, cut in cands:
        if p.controller.type == shown:
            y0 = y_op(ctx.built(r))               # deviations: s(alpha) scales the set point's change
            traces.append({"label": f"alpha = {p.controller.alpha:g}", "t": r["t"],
                           "y": (np.asarray(r["y"][0]) - y0).tolist(), "r": (np.asarray(r["r"][0]) - y0).tolist(),
                           "s": per[r["setting"]]["s"]})
    alphas = np.linspace(0.0, 1.0, 101)
    rates = [first.strong_stability_rate(a) for a in alphas]
    cut_time = per[cands[0][0]["setting"]]["cut_time"]
    levels = [(_TYPE_NAMES[k].replace("-", " "), v[0], v[1]) for k, v in groups.items()]
    first_run = cands[0][0]
    plot_strong_stability(traces, alphas, rates, levels, cut_time, out / "strong_stability.png",
                          f"{ctx.study.name}: strong stability rate after the feedback cut (Yanou et al.)",
                          time_unit=first_run.get("time_unit", "s"), y_unit=(first_run.get("units") or {}).get(
                              "y", [""])[0])
    srates = {}
    for v in per.values():
        srates.setdefault(v["alpha"], v["s"])
    safest = min(srates, key=lambda a: abs(srates[a] - 1))
    parts = [f"After the feedback cut at t = {cut_time:g} the output settles at s(α) times the set point "
             "(Yanou et al., eq 16): " + ", ".join(f"s({a:g}) = {s:.4g}" for a, s in srates.items()) + "."]
    for typ, (al, lv) in groups.items():
        dev = max(abs(v - srates[a]) for a, v in zip(al, lv) if math.isfinite(v)) if any(
            math.isfinite(v) for v in lv) else float("nan")
        noisy = any(ctx.problem(r).simulation.noise_std or ctx.problem(r).simulation.process_noise_std
                    for r, p, _ in cands if p.controller.type == typ)
        parts.append(f"The {_TYPE_NAMES[typ]} runs settle at "
                     + ", ".join(f"{v:.4g} (α = {a:g})" for a, v in zip(al, lv))
                     + f", at most {dev:.2g} from s(α)" + (" (with noise: a mean over the samples after the cut)"
                                                           if noisy else "") + ".")
    parts.append(f"Only α = {safest:g} (s = {srates[safest]:.4g}) keeps the output at the set point once the "
                 "feedback is lost.")
    rows = [[s, f"{v['alpha']:g}", f"{v['s']:.4g}", fmt(v["level"]), v["samples"]] for s, v in per.items()]
    text = [" ".join(parts), ""] + table(["setting", "α", "s(α)", "settled y / w after the cut",
                                           "samples averaged"], rows)
    return FigureSection("strong_stability", "Strong stability rate after the feedback cut (Yanou et al., Figs 5-6)",
                         text, [("strong stability", "strong_stability.png")], {"settings": per})


def _true_parameters(sysd):
    from ...control import ClarkeGPC

    A, B = ClarkeGPC.polynomials_from_lti(sysd)
    delay = int(np.argmax(np.abs(B) > 0)) + 1
    return np.concatenate([A[1:], B[delay - 1:]]), A.size - 1, B.size - delay


def parameter_estimates_section(ctx, out):
    """``parameter_estimates``: θ̂(t) of every self-tuning setting against the true model (Yanou et al., Fig. 7).

    The estimates are recorded during the run (:class:`EstimateRecorder`);
    the true parameters come from the problem's model.  The numbers: θ̂ at
    the start, just before the feedback cut and at the end, the largest final
    error and the first time after which every estimate stays within 5 % of
    its true value.
    """
    from ..plots import plot_parameter_estimates

    cands = [r for r in ctx.settings if r.get("estimates")]
    if not cands:
        raise ctx.error("parameter_estimates", "needs a setting with an stc (self-tuning) controller; the settings "
                                               f"have {ctx.controller_types()}")
    truth, n, m = _true_parameters(ctx.built(cands[0]).sysd)
    names = [f"a_{i + 1}" for i in range(n)] + [f"b_{j}" for j in range(m + 1)]
    per, series = {}, {}
    for r in cands:
        est = np.asarray(r["estimates"], dtype=float)
        p = ctx.problem(r)
        cut = p.simulation.feedback_cut if p.simulation is not None else None
        err = np.abs(est - truth)
        within = np.all(err <= 0.05 * np.abs(truth), axis=1)
        outside = np.flatnonzero(~within)
        k5 = 0 if outside.size == 0 else (int(outside[-1]) + 1 if outside[-1] + 1 < len(within) else None)
        label = f"alpha = {p.controller.alpha:g}" if p.controller.type == "stc" else r["setting"]
        series[label] = est
        per[r["setting"]] = {"alpha": float(p.controller.alpha), "start": est[0].tolist(),
                             "before_cut": None if cut is None or cut < 1 or cut > len(est) else est[cut - 1].tolist(),
                             "final": est[-1].tolist(), "final_max_error": float(err[-1].max()),
                             "within_5pct_from": None if k5 is None else float(r["t"][k5])}
    t = cands[0]["t"]
    cut = ctx.problem(cands[0]).simulation.feedback_cut
    plot_parameter_estimates(t, series, truth, names, None if cut is None or cut >= len(t) else t[cut],
                             out / "parameter_estimates.png",
                             f"{ctx.study.name}: parameter estimates of the self-tuning GPC (Yanou et al., Fig. 7)",
                             time_unit=cands[0].get("time_unit", "s"))

    def vec(v):
        return "[" + ", ".join(f"{x:.4g}" for x in v) + "]"

    start = next(iter(per.values()))["start"]
    worst = max(per, key=lambda s: per[s]["final_max_error"])
    conv = ", ".join(f"t = {fmt(v['within_5pct_from'])} (α = {v['alpha']:g})" for v in per.values())
    text = [f"The estimates θ̂ = [{', '.join(names)}] start at {vec(start)} and approach the true {vec(truth)}: "
            f"every estimate stays within 5 % of its true value from {conv}.  At the end the largest error is "
            f"{per[worst]['final_max_error']:.3g} (`{worst}`).", ""]
    text += table(["setting", "θ̂ before the cut", "θ̂ at the end", "largest final error", "within 5 % from t ="],
                   [[s, "-" if v["before_cut"] is None else vec(v["before_cut"]), vec(v["final"]),
                     f"{v['final_max_error']:.3g}", fmt(v["within_5pct_from"])] for s, v in per.items()])
    return FigureSection("parameter_estimates", "Parameter estimates of the self-tuning runs (Yanou et al., Fig. 7)",
                         text, [("parameter estimates", "parameter_estimates.png")],
                         {"names": names, "truth": truth.tolist(), "settings": per})


# ------------------------------------------------------------------------------------------ Hasegawa et al. 2004

def welch_psd(x, fs, band=None):
    """Welch PSD (Hann, segments of the largest power of 2 up to a quarter of the samples) and its peak.

    Parameters
    ----------
    x : array_like
    fs : float
        Sampling frequency (Hz).
    band : (float, float), optional
        Where to look for the peak (Hz; the whole axis above 0 by default).

    Returns
    -------
    dict
        ``f``, ``psd``, ``nperseg``, ``resolution`` (Hz) and ``peak`` (Hz,
        refined by a parabola through the log PSD at the largest bin and its
        neighbours).
    """
    from scipy.signal import welch

    x = np.asarray(x, dtype=float)
    nper = int(2 ** math.floor(math.log2(max(8, x.size // 4))))
    f, P = welch(x, fs=fs, nperseg=min(nper, x.size))
    sel = (f > 0) if band is None else (f > max(band[0], 0.0)) & (f <= band[1])
    if not np.any(sel):
        sel = f > 0
    i = int(np.flatnonzero(sel)[np.argmax(P[sel])])
    peak = float(f[i])
    if 0 < i < f.size - 1 and np.all(P[i - 1:i + 2] > 0):
        a, b, c = np.log(P[i - 1:i + 2])
        den = a - 2 * b + c
        if den < 0:
            peak += 0.5 * (a - c) / den * (f[1] - f[0])
    return {"f": f, "psd": P, "nperseg": int(min(nper, x.size)), "resolution": float(f[1] - f[0]), "peak": peak}


def closed_loop_resonance(built):
    """The least damped complex pole pair of the linearised closed loop, or None.

    For static state feedback (the PD laws) the loop is A - B K, for the
    optimal GPC with the state measured A - B F; each discrete pole z is
    mapped to s = ln(z) / Ts.

    Returns
    -------
    dict or None
        ``f_n`` (natural frequency |s| / 2 pi, Hz), ``f_d`` (Im s / 2 pi) and
        ``zeta`` (-Re s / |s|).
    """
    Acl = built.controller.closed_loop_matrix()
    sysd = built.sysd
    if Acl is None:
        return None
    z = np.linalg.eigvals(Acl)
    z = z[z.imag > 1e-12]
    if z.size == 0:
        return None
    s = np.log(z) / sysd.Ts
    zeta = -s.real / np.abs(s)
    i = int(np.argmin(zeta))
    return {"f_n": float(abs(s[i]) / (2 * math.pi)), "f_d": float(s[i].imag / (2 * math.pi)), "zeta": float(zeta[i])}


def _random_excitation(problem):
    """(name of the first random disturbance, its band) or (None, band of another random signal or None)."""
    sim = problem.simulation
    if sim is None:
        return None, None, False
    for name, spec in sim.disturbance.items():
        if spec.type == "random":
            return name, tuple(spec.band), True
    for spec in (sim.setpoint, sim.input_disturbance, sim.output_disturbance):
        if spec is not None and spec.type == "random":
            return None, tuple(spec.band), True
    return None, None, bool(sim.noise_std or sim.process_noise_std)


def spectra_section(ctx, out):
    """``spectra``: the random-excitation runs, their output PSDs and the closed-loop resonance (Hasegawa et al. 2004, Figs 14-17).

    Eligible settings: a ``random`` signal in the scenario, or measurement
    or process noise.  The first eighth of each run is dropped as transient;
    the PSDs are :func:`welch_psd` of the output (deviation from the
    operating point) and of the random disturbance; the resonance is
    :func:`closed_loop_resonance`; the ratio is std(output) / std(excitation).
    """
    from ..plots import plot_spectra

    cands = []
    for r in ctx.settings:
        name, band, random = _random_excitation(ctx.problem(r))
        if random:
            cands.append((r, name, band))
    if not cands:
        raise ctx.error("spectra", "needs a setting with a random signal (type = 'random') or noise in its "
                                   "simulation; none of the settings has one")
    per, spectra, window, res = {}, {}, [], {}
    excitation, fmax = None, None
    for r, name, band in cands:
        built = ctx.built(r)
        fs = 1.0 / built.sysd.Ts
        y = np.asarray(r["y"][0], dtype=float) - y_op(built)
        skip = y.size // 8
        psd = welch_psd(y[skip:], fs, band)
        label = " | ".join(v for k, v in r["labels"].items() if len({c[0]["labels"][k] for c in cands}) > 1) \
            or r["setting"]
        spectra[label] = (psd["f"], psd["psd"])
        reso = closed_loop_resonance(built)
        res[label] = None if reso is None else reso["f_n"]
        entry = {"label": label, "peak_hz": psd["peak"], "resolution_hz": psd["resolution"],
                 "nperseg": psd["nperseg"], "resonance": reso, "std": float(np.std(y[skip:])),
                 "excitation": name, "std_ratio": None}
        nwin = max(y.size // 10, min(y.size, 200))
        t = np.asarray(r["t"], dtype=float)
        window.append({"label": label, "t": t[-nwin:], "y": y[-nwin:]})
        if name is not None:
            x = np.asarray(r["w"][r["w_names"].index(name)], dtype=float)
            x = x - x[skip:].mean()
            entry["std_ratio"] = float(np.std(y[skip:]) / np.std(x[skip:]))
            if excitation is None:
                ex = welch_psd(x[skip:], fs, band)
                excitation = (f"excitation {name}", ex["f"], ex["psd"])
                window.insert(0, {"label": f"excitation {name}", "t": t[-nwin:], "y": x[-nwin:],
                                  "excitation": True})
        if band is not None:
            fmax = max(fmax or 0.0, min(fs / 2, 2 * band[1]))
        per[r["setting"]] = entry
    plot_spectra(window, spectra, excitation, res, fmax, out / "spectra.png",
                 f"{ctx.study.name}: random excitation, responses and power spectra",
                 time_unit=cands[0][0].get("time_unit", "s"), y_unit=(cands[0][0].get("units") or {}).get("y", [""])[0])
    parts = []
    for s, v in per.items():
        p = f"With `{v['label']}` the output PSD peaks at {v['peak_hz']:.3g} Hz"
        if v["resonance"] is not None:
            p += (f", where the sampled linearised closed loop has its least damped pole pair, f_n = "
                  f"{v['resonance']['f_n']:.3g} Hz (ζ = {v['resonance']['zeta']:.3g})")
        if v["std_ratio"] is not None:
            p += f"; output std / excitation std = {v['std_ratio']:.3g}"
        parts.append(p + ".")
    ratios = {v["label"]: v["std_ratio"] for v in per.values() if v["std_ratio"] is not None}
    if len(ratios) > 1:
        best = min(ratios, key=ratios.get)
        parts.append(f"`{best}` isolates the excitation best.")
    v0 = next(iter(per.values()))
    parts.append(f"(Welch, Hann window, {v0['nperseg']} samples per segment: resolution {v0['resolution_hz']:.3g} Hz; "
                 "the first eighth of each run is dropped as transient.)")
    rows = [[s, f"{v['peak_hz']:.3g}", "-" if v["resonance"] is None else f"{v['resonance']['f_n']:.3g}",
             "-" if v["resonance"] is None else f"{v['resonance']['zeta']:.3g}", f"{v['std']:.3g}",
             fmt(v["std_ratio"], 3)] for s, v in per.items()]
    text = [" ".join(parts), ""] + table(["setting", "PSD peak (Hz)", "closed-loop f_n (Hz)", "ζ", "output std",
                                           "std ratio"], rows)
    return FigureSection("spectra", "Random excitation and power spectra (Hasegawa et al. 2004, Figs 14-17)", text,
                         [("random excitation and power spectra", "spectra.png")], {"settings": per})


_SECTIONS = {"pole_loci": pole_loci_section, "gain_characteristics": gain_characteristics_section,
             "strong_stability": strong_stability_section, "parameter_estimates": parameter_estimates_section,
             "spectra": spectra_section}


def extra_sections(study, runs, out):
    """The sections of ``study.report.extra``, in the order named (PNGs written into ``out``).

    Returns
    -------
    list of FigureSection
    """
    if not study.report.extra:
        return []
    ctx = StudyContext(study, runs)
    return [_SECTIONS[name](ctx, out) for name in study.report.extra]
