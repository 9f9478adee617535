"""Figures of closed-loop runs (matplotlib, written as PNG without a display)."""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .output import atomic_write_bytes  # noqa: E402

__all__ = ["plot_run", "save_figure"]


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
