"""The standard deviation of a periodic random (multisine) run over a window, and its uncertainty.

The frame motion of ``problems/maglev_pd_random.toml`` is a periodic random
wave (:func:`mpcgen.app.problem.signal_from_spec`): harmonics of the run length
with equal amplitudes and independent, uniformly distributed phases (drawn
from the seed).  A linear loop answers each harmonic k with the complex
amplitude S_k = H(ω_k) W_k.  Over a window of N_w samples (after the
transient) the mean square Q = mean(y²) is

    Q = ½ Σ|S_k|² + Re Σ_k ½ S_k² c_k² K(2ω_k)
        + Re Σ_{k<l} [S_k S_l* c_k c_l* K(ω_k - ω_l) + S_k S_l c_k c_l K(ω_k + ω_l)],

with c_k = e^{jφ_k} and the window kernel K(Ω) = (1/N_w) Σ_n e^{jΩ n Ts}.  The
products of phases are zero-mean, unit-modulus and uncorrelated, so over the
phases E[Q] = ½ Σ|S_k|² and the covariance of two such mean squares (of y
and of the frame motion w) is a double sum over the harmonics
(:func:`mean_square_covariance`).  The delta method gives the standard
deviation of the logarithm of a window std, or of a ratio of two (they
fluctuate together), from which the 95 % confidence interval of one run
follows (the uncertainty is that of the phases: the run length, through the
window and the harmonic spacing, sets it).  Over a whole number of periods
the kernel vanishes off zero and the statistic is exact; the shipped window
(7/8 of one period) is not.
"""

from __future__ import annotations

import numpy as np

__all__ = ["harmonics", "window_kernel", "mean_square_covariance", "window_std_stats"]


def harmonics(w, Ts, rel=1e-6):
    """The harmonics of one period of a periodic signal: (angular frequencies, complex amplitudes).

    ``w`` is sampled over exactly one period (``len(w)`` samples of ``Ts``), so
    its DFT gives the amplitudes W_k with w(n) = Re Σ W_k e^{j ω_k n Ts}.
    Bins below ``rel`` times the largest are dropped.
    """
    w = np.asarray(w, dtype=float)
    N = w.size
    X = np.fft.rfft(w) * 2.0 / N
    X[0] /= 2.0
    k = np.flatnonzero(np.abs(X) > rel * np.abs(X).max())
    k = k[k > 0]
    return 2 * np.pi * k / (N * Ts), X[k]


def window_kernel(Om, Nw, Ts):
    """|K(Ω)| = |(1/N_w) Σ_{n<N_w} e^{jΩ n Ts}| (1 at Ω = 0)."""
    x = np.asarray(Om, dtype=float) * Ts / 2
    out = np.ones_like(x)
    s = np.sin(x)
    nz = np.abs(s) > 1e-14
    out[nz] = np.sin(Nw * x[nz]) / (Nw * s[nz])
    return np.abs(out)


def mean_square_covariance(Sa, Sb, om, Nw, Ts):
    """Cov over the random phases of the window mean squares of two multisine responses a, b.

    Parameters
    ----------
    Sa, Sb : ndarray, complex
        Complex amplitudes of a and b at the angular frequencies ``om`` (the same phases).
    om : ndarray
    Nw : int
        Window length in samples.
    Ts : float
    """
    Sa, Sb, om = np.asarray(Sa), np.asarray(Sb), np.asarray(om, dtype=float)
    c = np.sum(np.real(Sa ** 2 * np.conj(Sb ** 2)) * window_kernel(2 * om, Nw, Ts) ** 2) / 8
    iu = np.triu_indices(om.size, 1)
    dm = window_kernel(om[iu[0]] - om[iu[1]], Nw, Ts) ** 2
    dp = window_kernel(om[iu[0]] + om[iu[1]], Nw, Ts) ** 2
    a1 = np.real(Sa[iu[0]] * np.conj(Sa[iu[1]]) * np.conj(Sb[iu[0]] * np.conj(Sb[iu[1]])))
    a2 = np.real(Sa[iu[0]] * Sa[iu[1]] * np.conj(Sb[iu[0]] * Sb[iu[1]]))
    return float(c + 0.5 * np.sum(a1 * dm) + 0.5 * np.sum(a2 * dp))


def window_std_stats(Sy, Sw, om, Nw, Ts):
    """Expectation and uncertainty of std(y)/std(w) and of std(y) over a window of one run.

    Returns
    -------
    dict
        ``ratio`` (sqrt(E Q_y / E Q_w), the expectation over the phases to first
        order), ``std`` (sqrt(E Q_y)), ``sd_log_ratio`` and ``sd_log_std``
        (standard deviations of their logarithms, delta method).
    """
    Ey = 0.5 * float(np.sum(np.abs(Sy) ** 2))
    Ew = 0.5 * float(np.sum(np.abs(Sw) ** 2))
    vyy = mean_square_covariance(Sy, Sy, om, Nw, Ts)
    vww = mean_square_covariance(Sw, Sw, om, Nw, Ts)
    vyw = mean_square_covariance(Sy, Sw, om, Nw, Ts)
    var_log_ratio = 0.25 * (vyy / Ey ** 2 + vww / Ew ** 2 - 2 * vyw / (Ey * Ew))
    return {"ratio": float(np.sqrt(Ey / Ew)), "std": float(np.sqrt(Ey)),
            "sd_log_ratio": float(np.sqrt(max(var_log_ratio, 0.0))), "sd_log_std": float(0.5 * np.sqrt(vyy) / Ey)}
