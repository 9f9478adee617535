"""Figures of closed-loop runs and of the analyses behind them (matplotlib without a display).

The functions here only draw: they take arrays (and labels) and write a PNG, SVG or PDF
(the format the file name's suffix says, :data:`FIGURE_FORMATS`),
or return the figure when no path is given.  What to compute and which runs to
show is decided by their callers (:mod:`mpcgen.app.study`, :mod:`mpcgen.app.study.figures`).
"""

from __future__ import annotations

import io

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..errors import MpcgenError  # noqa: E402
from ..output import atomic_write_bytes  # noqa: E402

__all__ = ["FIGURE_FORMATS", "figure_format", "plot_run", "save_figure", "plot_gain_characteristics",
           "plot_pole_loci", "plot_responses", "plot_activity", "plot_strong_stability", "plot_parameter_estimates", "plot_spectra"]


#: The formats a figure is written in, by the suffix of its file name.
FIGURE_FORMATS = ("png", "svg", "pdf")

#: No creation date in the file: the same figure gives the same bytes.
_NO_DATE = {"png": None, "svg": {"Date": None}, "pdf": {"CreationDate": None}}


def figure_format(path, what="figure"):
    """The format of a figure file from its suffix (``.png``, ``.svg`` or ``.pdf``, any case).

    Parameters
    ----------
    path : str or Path
    what : str, optional
        What names the file in the error (a command-line option, say).

    Returns
    -------
    str
        One of :data:`FIGURE_FORMATS`.

    Raises
    ------
    MpcgenError
        Any other suffix, or none.
    """
    from pathlib import Path

    suffix = Path(str(path)).suffix.lower().lstrip(".")
    if suffix not in FIGURE_FORMATS:
        got = f"suffix '.{suffix}'" if suffix else "no suffix"
        raise MpcgenError(f"{what} {path}: {got} is not a supported figure format; expected a name ending in "
                          + ", ".join(f".{f}" for f in FIGURE_FORMATS))
    return suffix


def save_figure(fig, path, dpi=110):
    """Save a figure atomically in the format its suffix names (:func:`figure_format`) and close it."""
    buf = io.BytesIO()
    try:
        fmt = figure_format(path)
        fig.savefig(buf, format=fmt, dpi=dpi, bbox_inches="tight", metadata=_NO_DATE[fmt])
    finally:
        plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def _finish(fig, path):
    """The figure itself when ``path`` is None, else write it to ``path`` (and close it) and return None."""
    if path is None:
        return fig
    save_figure(fig, path)
    return None


def _label(name, unit):
    return f"{name} [{unit}]" if unit else name


def _time_label(time_unit):
    return f"time [{time_unit or 's'}]"


def _channel_bounds(bounds, n):
    """Bounds as one (lower, upper) pair per channel: from None, one pair for all, or a list of pairs."""
    if bounds is None:
        return [(None, None)] * n
    bounds = list(bounds)
    if len(bounds) == 2 and all(b is None or np.isscalar(b) for b in bounds):
        return [tuple(bounds)] * n
    if len(bounds) != n:
        raise ValueError(f"bounds for {len(bounds)} channels, expected {n}")
    return [tuple(b) if b is not None else (None, None) for b in bounds]


def plot_run(res, title="", path=None, bounds=None):
    """Every output with its set point, then every input, of a :class:`~mpcgen.app.sim.SimResult`, one panel each.

    The axes say each channel's unit and the time unit of the run; bounds are
    drawn dotted in the frame of the run (absolute for problem files, see
    :func:`mpcgen.app.scenario.problem_bounds`).

    Parameters
    ----------
    res : SimResult
    title : str, optional
    path : str or Path, optional
        Where to write the PNG; the figure is returned when omitted.
    bounds : dict or (float, float), optional
        ``{"u": [(lo, hi) per input], "y": [(lo, hi) per output]}`` (None for a
        missing bound); a single pair is the bound of every input.
    """
    ynames, unames = list(res.names.get("y", [])), list(res.names.get("u", []))
    if bounds is not None and not isinstance(bounds, dict):
        bounds = {"u": bounds}
    bounds = bounds or {}
    ub = _channel_bounds(bounds.get("u"), len(unames))
    yb = _channel_bounds(bounds.get("y"), len(ynames))
    n = len(ynames) + len(unames)
    fig, axes = plt.subplots(n, 1, sharex=True, squeeze=False, figsize=(7, 1.9 * n + 1.2))
    axes = axes[:, 0]
    for j, name in enumerate(ynames):
        ax = axes[j]
        ax.plot(res.t, res.y[:, j], label=name)
        ax.plot(res.t, res.r[:, j], "k--", lw=0.8, label="set point")
        _bound_lines(ax, yb[j])
        if any(b is not None for b in yb[j]):
            ax.plot([], [], "k:", lw=0.9, label="bound")
        ax.set_ylabel(_label(name, res.unit("y", j)))
        ax.legend(loc="best", fontsize=7)
        ax.grid(True, alpha=0.3)
    for i, name in enumerate(unames):
        ax = axes[len(ynames) + i]
        ax.step(res.t, res.u[:, i], where="post", label=name)
        _bound_lines(ax, ub[i])
        if any(b is not None for b in ub[i]):
            ax.plot([], [], "k:", lw=0.9, label="bound")
        ax.set_ylabel(_label(name, res.unit("u", i)))
        ax.legend(loc="best", fontsize=7)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel(_time_label(res.time_unit))
    if title:
        fig.suptitle(title)
    return _finish(fig, path)


def plot_gain_characteristics(curves, Ts, path=None, title="Gain characteristics (Kobayashi et al. 1999, Fig. 5)"):
    """The two gain plots of Kobayashi et al. 1999 Fig. 5: input sensitivity (a) and noise to input (b).

    Parameters
    ----------
    curves : dict
        label -> the dict of :func:`mpcgen.control.frequency.gain_characteristics`.
    Ts : float
        Sampling time (the frequency axis ends at the Nyquist frequency pi/Ts).
    path : str or Path, optional
        PNG to write; the figure is returned when omitted.
    """
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    for label, g in curves.items():
        ax1.semilogx(g["omega"], g["input_sensitivity_db"], label=label)
        ax2.semilogx(g["omega"], g["noise_to_input_db"], label=label)
    for ax, sub in ((ax1, "(a) input sensitivity"), (ax2, "(b) observation noise to input")):
        ax.set_xlabel("frequency [rad/s]")
        ax.set_ylabel("gain [dB]")
        ax.set_title(sub, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.axvline(3.141592653589793 / Ts, color="k", lw=0.6, ls=":")
    ax2.legend(fontsize=8)
    fig.suptitle(title)
    return _finish(fig, path)


def plot_pole_loci(lams, loci, zeros=None, open_loop=None, path=None, title="Closed-loop poles against lambda",
                   marks=None):
    """Pole loci of the optimal GPC over lambda (Kobayashi et al. 1999, section 2.2), with the unit circle.

    Parameters
    ----------
    lams : array_like
        The swept weights (colour scale, log10).
    loci : ndarray, shape (len(lams), nx)
        Closed-loop poles for each lambda (:func:`mpcgen.control.ogpc.pole_loci`).
    zeros : array_like, optional
        The limit as lambda -> 0 (the plant zeros and d poles at the origin).
    open_loop : array_like, optional
        The limit as lambda -> inf (eig A).
    path : str or Path, optional
        PNG to write; the figure is returned when omitted.
    title : str, optional
    marks : dict, optional
        label -> poles to mark (e.g. the design lambda, a stability limit).
    """
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    th = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(th), np.sin(th), "k", lw=0.6)
    sc = None
    for j in range(loci.shape[1]):
        sc = ax.scatter(loci[:, j].real, loci[:, j].imag, c=np.log10(lams), s=8, cmap="viridis")
    if zeros is not None and len(zeros):
        ax.plot(np.real(zeros), np.imag(zeros), "o", mfc="none", mec="r", label="zeros, origin (lambda -> 0)")
    if open_loop is not None:
        ax.plot(np.real(open_loop), np.imag(open_loop), "x", color="r", label="eig(A) (lambda -> inf)")
    for (label, poles), marker in zip((marks or {}).items(), "sD^v<>"):
        ax.plot(np.real(poles), np.imag(poles), marker, mfc="none", mec="k", ms=8, label=label)
    if sc is not None:
        fig.colorbar(sc, ax=ax, label="log10 lambda")
    ax.set_aspect("equal")
    ax.set_xlabel("Re")
    ax.set_ylabel("Im")
    ax.legend(fontsize=8, loc="lower left")
    ax.set_title(title, fontsize=10)
    return _finish(fig, path)


def _bound_lines(ax, bounds, color="k"):
    for b in bounds or ():
        if b is not None:
            ax.axhline(b, color=color, ls=":", lw=0.9)


def _rows(values):
    """A trace's signal as rows, one per channel (a 1-D list is one channel)."""
    arr = np.asarray(values, dtype=float)
    return arr.reshape(1, -1) if arr.ndim == 1 else arr


def plot_responses(traces, title="", path=None, ylabel="output", ulabel="input", output_names=None,
                   input_names=None, output_units=None, input_units=None, time_unit="s"):
    """Every output (one panel each, top) and every input (below) of several runs overlaid, with their bounds.

    Parameters
    ----------
    traces : list of dict
        Each with ``label``, ``t``, ``y``, ``u`` (one list per channel, or one
        list for a single channel) and optionally ``r`` (set points, like
        ``y``; dashed), ``u_bounds`` and ``y_bounds`` (one (lower, upper) pair
        per channel, or one pair for a single channel; None for a missing
        side; dotted), all in the same frame.  Bounds shared by every trace
        are drawn in black, others in the colour of their trace.
    title : str, optional
    path : str or Path, optional
        PNG to write; the figure is returned when omitted.
    ylabel, ulabel : str, optional
        Axis labels when the channels have no names.
    output_names, input_names, output_units, input_units : list of str, optional
        Channel names and units for the axis labels.
    time_unit : str, optional
    """
    ys = [_rows(tr["y"]) for tr in traces]
    us = [_rows(tr["u"]) for tr in traces]
    ny, nu = ys[0].shape[0], us[0].shape[0]
    onames = list(output_names) if output_names else ([ylabel] if ny == 1 else [f"{ylabel} {j + 1}" for j in range(ny)])
    inames = list(input_names) if input_names else ([ulabel] if nu == 1 else [f"{ulabel} {i + 1}" for i in range(nu)])
    ounits = list(output_units) if output_units else [""] * ny
    iunits = list(input_units) if input_units else [""] * nu
    n = ny + nu
    fig, axes = plt.subplots(n, 1, sharex=True, squeeze=False, figsize=(7, 5 if n == 2 else 1.8 * n + 1.2))
    axes = axes[:, 0]
    yb = [_channel_bounds(tr.get("y_bounds"), ny) for tr in traces]
    ub = [_channel_bounds(tr.get("u_bounds"), nu) for tr in traces]
    colors = []
    for i, tr in enumerate(traces):
        color = None
        for j in range(ny):
            (line,) = axes[j].plot(tr["t"], ys[i][j], color=color, label=tr["label"] if j == 0 else None)
            color = line.get_color()
        for k in range(nu):
            axes[ny + k].step(tr["t"], us[i][k], where="post", color=color)
        colors.append(color)
    for kind, nchan, allb, offset_ in (("y", ny, yb, 0), ("u", nu, ub, ny)):
        for j in range(nchan):
            ax = axes[offset_ + j]
            pairs = [b[j] for b in allb]
            same = len(set(pairs)) <= 1
            for i, pair in enumerate(pairs):
                if not same or i == 0:
                    _bound_lines(ax, pair, "k" if same else colors[i])
            if any(any(v is not None for v in pair) for pair in pairs):
                ax.plot([], [], "k:", lw=0.9, label="output bounds" if kind == "y" else "input bounds")
    for j in range(ny):
        setpoints = []
        for i, tr in enumerate(traces):
            r = tr.get("r")
            if r is None:
                continue
            rj = _rows(r)[j]
            if not any(len(rj) == len(s_[1]) and np.array_equal(rj, s_[1]) for s_ in setpoints):
                setpoints.append((tr["t"], rj, colors[i]))
        for i, (t, r, color) in enumerate(setpoints):
            axes[j].plot(t, r, "--", lw=0.8, color="k" if i == 0 else color, label="set point" if i == 0 else None)
    for j, ax in enumerate(axes):
        name, unit = (onames[j], ounits[j]) if j < ny else (inames[j - ny], iunits[j - ny])
        ax.set_ylabel(_label(name, unit))
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="best")
    axes[-1].set_xlabel(_time_label(time_unit))
    if title:
        fig.suptitle(title)
    return _finish(fig, path)


def plot_activity(labels, t, at_bound=None, du=None, path=None, title="Input and constraint activity",
                  time_unit="s"):
    """Where each run's input sits at a bound, and how much it moves, over time.

    Parameters
    ----------
    labels : list of str
        One per row of each panel: a run, or a run and one of its inputs.
    t : array_like
        Time of the samples.
    at_bound : ndarray, shape (len(labels), len(t)), optional
        +1 where the input is at its upper bound, -1 at its lower bound, 0
        elsewhere; the top panel is left out when None.
    du : ndarray, shape (len(labels), len(t)), optional
        |u(k) - u(k-1)|, drawn on a logarithmic colour scale (NaN, e.g. after
        the end of a shorter run, in grey).
    path : str or Path, optional
        PNG to write; the figure is returned when omitted.
    title : str, optional
    time_unit : str, optional
    """
    from matplotlib.colors import ListedColormap, LogNorm

    panels = [p for p in (at_bound, du) if p is not None]
    n = len(labels)
    fig, axes = plt.subplots(len(panels), 1, sharex=True, squeeze=False, constrained_layout=True,
                             figsize=(8, len(panels) * (0.28 * n + 1.0) + 0.8))
    axes = axes[:, 0]
    t = np.asarray(t, dtype=float)
    dt = t[1] - t[0] if t.size > 1 else 1.0
    extent = (t[0], t[-1] + dt, n - 0.5, -0.5)
    k = 0
    if at_bound is not None:
        cmap = ListedColormap(["tab:blue", "white", "tab:red"])
        axes[k].imshow(np.asarray(at_bound, dtype=float), aspect="auto", interpolation="nearest", cmap=cmap,
                       vmin=-1.5, vmax=1.5, extent=extent)
        axes[k].set_title("input at its bound (red: upper, blue: lower)", fontsize=9)
        k += 1
    if du is not None:
        d = np.asarray(du, dtype=float)
        pos = d[d > 0]
        hi = float(pos.max()) if pos.size else 1.0
        lo = max(float(pos.min()) if pos.size else hi * 1e-6, hi * 1e-6)
        cmap = plt.get_cmap("magma_r").with_extremes(bad="0.85")   # runs shorter than the longest: grey
        im = axes[k].imshow(np.ma.masked_invalid(np.where(np.isnan(d), np.nan, np.maximum(d, lo))), aspect="auto",
                            interpolation="nearest", cmap=cmap, norm=LogNorm(vmin=lo, vmax=hi), extent=extent)
        axes[k].set_title("input moves |u(k) - u(k-1)|", fontsize=9)
        fig.colorbar(im, ax=axes[k], pad=0.01, label="|Δu|")
    for ax in axes:
        ax.set_yticks(range(n))
        ax.set_yticklabels(labels, fontsize=7)
    axes[-1].set_xlabel(_time_label(time_unit))
    fig.suptitle(title)
    return _finish(fig, path)


def plot_strong_stability(traces, alphas, rates, levels, cut_time, path=None,
                          title="Strong stability rate after the feedback cut (Yanou et al.)", time_unit="s",
                          y_unit=""):
    """Responses around the feedback cut with s(alpha) w (a) and the settled level against alpha (b).

    Parameters
    ----------
    traces : list of dict
        Each with ``label``, ``t``, ``y``, ``r`` and ``s`` (its s(alpha)); the
        dashed line s r is drawn after the cut.
    alphas, rates : array_like
        The curve s(alpha) of the design (eq 16).
    levels : list of (str, list of float, list of float)
        Per group of runs: label, alphas and the measured levels y / w after
        the cut.
    cut_time : float
        Time of the cut (a vertical line in (a)).
    path : str or Path, optional
        PNG to write; the figure is returned when omitted.
    title : str, optional
    time_unit, y_unit : str, optional
        For the axis labels.
    """
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2), gridspec_kw={"width_ratios": [1.6, 1]})
    for tr in traces:
        t = np.asarray(tr["t"], dtype=float)
        (line,) = a1.plot(t, tr["y"], lw=1.0, label=tr["label"])
        after = t >= cut_time
        a1.plot(t[after], tr["s"] * np.asarray(tr["r"], dtype=float)[after], "--", lw=0.9, color=line.get_color())
    if traces:
        a1.plot(traces[0]["t"], traces[0]["r"], "k:", lw=0.8, label="set point w")
    a1.axvline(cut_time, color="k", lw=0.6)
    a1.set_xlabel(_time_label(time_unit))
    a1.set_ylabel(_label("output y", y_unit) + " (dashed: s(alpha) w)")
    a1.set_title("(a) responses; the feedback is cut at the vertical line", fontsize=9)
    a1.legend(fontsize=7)
    a1.grid(True, alpha=0.3)
    a2.plot(alphas, rates, "k", lw=1.0, label="s(alpha), eq 16")
    for (label, al, lv), marker in zip(levels, "ox+s^"):
        a2.plot(al, lv, marker, ms=7, mfc="none", label=label)
    a2.axhline(1.0, color="k", lw=0.5, ls=":")
    a2.set_xlabel("alpha")
    a2.set_ylabel("settled y / w after the cut")
    a2.set_title("(b) level after the cut", fontsize=9)
    a2.legend(fontsize=7)
    a2.grid(True, alpha=0.3)
    fig.suptitle(title)
    return _finish(fig, path)


def plot_parameter_estimates(t, series, truth, names, cut_time=None, path=None,
                             title="Parameter estimates of the self-tuning GPC (Yanou et al., Fig. 7)",
                             time_unit="s"):
    """Each estimated parameter against time (one panel each), with its true value dashed.

    Parameters
    ----------
    t : array_like
    series : dict
        label -> ndarray (len(t), n_params) of estimates.
    truth : array_like
        The true parameters (n_params,).
    names : list of str
        Parameter names (panel labels).
    cut_time : float, optional
        Time of the feedback cut (a vertical line).
    path : str or Path, optional
        PNG to write; the figure is returned when omitted.
    title : str, optional
    time_unit : str, optional
    """
    n = len(names)
    fig, axes = plt.subplots(n, 1, sharex=True, squeeze=False, figsize=(7, 2.2 * n + 0.8))
    axes = axes[:, 0]
    for label, est in series.items():
        est = np.asarray(est, dtype=float)
        for j, ax in enumerate(axes):
            ax.plot(t, est[:, j], lw=1.0, label=label)
    for j, ax in enumerate(axes):
        ax.axhline(truth[j], color="k", ls="--", lw=0.9, label="true value")
        if cut_time is not None:
            ax.axvline(cut_time, color="k", lw=0.6)
        ax.set_ylabel(names[j])
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel(_time_label(time_unit))
    fig.suptitle(title)
    return _finish(fig, path)


def plot_spectra(window, spectra, excitation=None, resonances=None, fmax=None, path=None,
                 title="Random excitation: responses and power spectra", time_unit="s", y_unit=""):
    """Time traces over a window (a) and Welch power spectral densities (b) of several runs.

    Parameters
    ----------
    window : list of dict
        Each with ``label``, ``t`` and ``y`` (drawn in (a)); a trace with
        ``excitation=True`` is drawn in black.
    spectra : dict
        label -> (f, Pxx) of the outputs.
    excitation : (str, f, Pxx), optional
        The PSD of the excitation (black).
    resonances : dict, optional
        label -> frequency (Hz) of the closed-loop resonance (dotted, in the
        colour of the run).
    fmax : float, optional
        Upper end of the frequency axis.
    path : str or Path, optional
        PNG to write; the figure is returned when omitted.
    title : str, optional
    time_unit, y_unit : str, optional
        The time unit (frequencies are per it: Hz for seconds) and the unit of the outputs.
    """
    freq = "Hz" if time_unit in ("s", "", None) else f"1/{time_unit}"
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 7), constrained_layout=True)
    colors = {}
    for tr in window:
        if tr.get("excitation"):
            a1.plot(tr["t"], tr["y"], "k", lw=0.8, label=tr["label"])
        else:
            (line,) = a1.plot(tr["t"], tr["y"], lw=1.0, label=tr["label"])
            colors[tr["label"]] = line.get_color()
    a1.set_xlabel(_time_label(time_unit))
    a1.set_ylabel(_label("deviation", y_unit))
    a1.set_title("(a) the last part of each run", fontsize=9)
    a1.legend(fontsize=7)
    a1.grid(True, alpha=0.3)
    def shown(f, P):              # without the (detrended) 0 Hz bin, up to fmax
        f, P = np.asarray(f), np.asarray(P)
        keep = (f > 0) & (f <= (fmax if fmax is not None else f[-1]))
        return f[keep], P[keep]

    if excitation is not None:
        label, f, P = excitation
        a2.semilogy(*shown(f, P), "k", lw=0.8, label=label)
    for label, (f, P) in spectra.items():
        a2.semilogy(*shown(f, P), lw=1.0, color=colors.get(label), label=label)
        if resonances and resonances.get(label) is not None:
            a2.axvline(resonances[label], color=colors.get(label, "k"), ls=":", lw=1.0)
    if fmax is not None:
        a2.set_xlim(0, fmax)
    a2.set_xlabel(f"frequency [{freq}]")
    a2.set_ylabel(f"PSD [{y_unit or 'unit'}^2/{freq}]")
    a2.set_title("(b) power spectral density (Welch); dotted: closed-loop resonance", fontsize=9)
    a2.legend(fontsize=7)
    a2.grid(True, which="both", alpha=0.3)
    fig.suptitle(title)
    return _finish(fig, path)
