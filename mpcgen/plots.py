"""Figures of closed-loop runs (matplotlib, written as PNG without a display)."""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .output import atomic_write_bytes  # noqa: E402

__all__ = ["plot_run", "save_figure", "plot_gain_characteristics", "plot_pole_loci"]


def save_figure(fig, path, dpi=110):
    """Save a figure as PNG atomically and close it."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def plot_run(res, title="", path=None, bounds=None):
    """Outputs with set points (top) and inputs (bottom) of a :class:`~mpcgen.sim.SimResult`.

    Parameters
    ----------
    res : SimResult
    title : str, optional
    path : str or Path, optional
        Where to write the PNG; the figure is returned when omitted.
    bounds : (float, float), optional
        Input bounds to draw as dashed lines.
    """
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    for j, name in enumerate(res.names.get("y", [])):
        ax1.plot(res.t, res.y[:, j], label=name)
        ax1.plot(res.t, res.r[:, j], "--", lw=0.8, label=f"r ({name})")
    ax1.set_ylabel("output")
    ax1.legend(loc="best", fontsize=8)
    ax1.grid(True, alpha=0.3)
    for j, name in enumerate(res.names.get("u", [])):
        ax2.step(res.t, res.u[:, j], where="post", label=name)
    if bounds is not None:
        for b in bounds:
            if b is not None:
                ax2.axhline(b, color="k", ls=":", lw=0.8)
    ax2.set_ylabel("input")
    ax2.set_xlabel("time [s]")
    ax2.legend(loc="best", fontsize=8)
    ax2.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    if path is None:
        return fig
    save_figure(fig, path)
    return None


def plot_gain_characteristics(curves, Ts, path=None, title="Gain characteristics (seed 000, Fig. 5)"):
    """The two gain plots of seed 000 Fig. 5: input sensitivity (a) and noise to input (b).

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
    if path is None:
        return fig
    save_figure(fig, path)
    return None


def plot_pole_loci(lams, loci, zeros=None, open_loop=None, path=None, title="Closed-loop poles against lambda"):
    """Pole loci of the optimal GPC over lambda (seed 000, section 2.2), with the unit circle."""
    import numpy as np

    fig, ax = plt.subplots(figsize=(5, 5))
    th = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(th), np.sin(th), "k", lw=0.6)
    sc = None
    for j in range(loci.shape[1]):
        sc = ax.scatter(loci[:, j].real, loci[:, j].imag, c=np.log10(lams), s=8, cmap="viridis")
    if zeros is not None and len(zeros):
        ax.plot(np.real(zeros), np.imag(zeros), "o", mfc="none", mec="r", label="plant zeros (lambda -> 0)")
    if open_loop is not None:
        ax.plot(np.real(open_loop), np.imag(open_loop), "x", color="r", label="eig(A) (lambda -> inf)")
    if sc is not None:
        fig.colorbar(sc, ax=ax, label="log10 lambda")
    ax.set_aspect("equal")
    ax.set_xlabel("Re")
    ax.set_ylabel("Im")
    ax.legend(fontsize=8, loc="lower left")
    ax.set_title(title, fontsize=10)
    if path is None:
        return fig
    save_figure(fig, path)
    return None
