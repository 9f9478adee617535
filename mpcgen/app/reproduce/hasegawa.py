"""Hasegawa et al. 2004 (the levitated steel plate): the printed numbers and claims, and the resonance.

Everything comes from ``models/maglev.py`` (two series coils on the amplifier,
the force calibrated to the measured F0) and the shipped problems
``problems/maglev_pd_step.toml`` (Table 1 gains, a -1 mm frame step, the
nonlinear model sampled at 0.2 ms) and ``problems/maglev_pd_random.toml``
(Table 2 gains, a 0-50 Hz periodic random frame motion of std 6.01e-5 m over
one 4 s period).  Other readings are the same files with one field or model
parameter replaced.

The random-excitation statistics are taken as in the study
``problems/studies/hasegawa2004_maglev.toml``: the first eighth of the run
dropped, std(plate) / std(frame) over the remaining 3.5 s, Welch spectra.  Their
95 % confidence intervals are those of one run of that length over the random
phases (:mod:`mpcgen.app.reproduce.multisine`).

The resonance: the paper's plate spectra peak at about 15 Hz with Table 2
No.1 and show no resonance with No.2 (Figs 15-17).  The printed model
resonates at 22 Hz (No.1) and 31 Hz (No.2), No.2 the less damped.  The table
evaluates the readings that could move it (:func:`reading`): the per-coil
input of eq 14, the sampling time and a computation delay, the measured 13 ms
time constant (by R or by L_z0), the amplifier gain, L_z0, and the frame
spectrum; none gives 15 Hz with No.1 only while keeping Table 1's offsets and
the 13 ms.
"""

from __future__ import annotations

import math

import numpy as np

from .common import built, model, problem, run
from .multisine import harmonics, window_std_stats
from .table import ABOUT, ROUNDING, Z95, Check, half_unit, num, rel, within

__all__ = ["checks", "UNCHECKED", "reading", "maglev_loop", "frequency_response", "least_damped_pair", "resonance_peak", "READINGS",
           "fig8_force_line", "largest_coil_current"]

#: Printed numbers and claims of the document that no row checks, and why.
UNCHECKED = ()

SRC = "Hasegawa et al. 2004"
STEP, RANDOM = "maglev_pd_step.toml", "maglev_pd_random.toml"
MAGLEV = "maglev.py"
# printed values (section 5.2, eq 13)
M, F0, R, L_EFF, L_LEA, Z0, I0 = 1.08, 1.06, 10.3, 1.06e-4, 0.1891, 5e-3, 0.5
MZ = M / 5
L0 = L_EFF / Z0 + L_LEA


def _gains(table, use):
    """Feedback gains (z_a, v_a) of Table 1 (the step problem) or Table 2 (the random one)."""
    g = problem(STEP if table == 1 else RANDOM).controller.gain_sets[use]
    return np.array([[g["z_a"], g["v_a"], 0.0]])


def _lin(**params):
    m = model(MAGLEV, **params)
    return m, m.linearize(m.equilibrium())


def maglev_loop(K, gain=1.0, Ts=None, delay=0, current=False, **params):
    """The PD loop of the maglev model: (Acl, E, C, Ts), continuous (Ts None) or sampled with ZOH.

    Parameters
    ----------
    K : ndarray, shape (1, 3)
        State feedback V = -K x (the PD gains, no current feedback, eq 15).
    gain : float, optional
        An amplifier gain in front of the coils.
    Ts : float, optional
        Sampling time (ZOH); None for the continuous loop.
    delay : int, optional
        0 or 1: a computation delay of one sample (the input of sample k is applied at k + 1).
    current : bool, optional
        A current-source amplifier (the paper's 電流供給用アンプ read literally): the coil current is
        the command times gain/(n R), the DC transconductance of the voltage drive, without the coil's
        lag or back-EMF; the loop keeps the plate's two states (continuous only).
    params : optional
        Model parameters (coils, R, L_lea, ...).
    """
    m, lin = _lin(**params)
    if current:
        p = m.parameter_values
        ki = gain / (p["coils"] * p["R"])
        A2 = lin.A[:2, :2] - ki * np.outer(lin.A[:2, 2], K[0, :2])
        return A2, lin.E[:2], lin.C[:, :2], None
    if Ts is None:
        return lin.A - gain * lin.B @ K, lin.E, lin.C, None
    sd = lin.discretize(Ts)
    if not delay:
        return sd.A - gain * sd.B @ K, sd.E, sd.C, Ts
    Acl = np.block([[sd.A, gain * sd.B], [-K, np.zeros((1, 1))]])
    return Acl, np.vstack([sd.E, np.zeros((1, sd.nw))]), np.hstack([sd.C, np.zeros((1, 1))]), Ts


def frequency_response(loop, f):
    """H(f) from the frame displacement w_f (with its rate w_f' = j 2 pi f w_f) to the plate z_a.

    The loop's two disturbance inputs (w_f, w_f') are evaluated by python-control
    (``control.StateSpace.__call__`` at s = j 2 pi f, or z = e^{s Ts} for a sampled loop)
    and combined as H = G_wf + j 2 pi f G_wf'.

    Parameters
    ----------
    loop : tuple
        (Acl, E, C, Ts) of :func:`maglev_loop`.
    f : array_like
        Frequencies in Hz.

    Returns
    -------
    ndarray
        Complex gains, one per frequency.
    """
    import control

    Acl, E, C, Ts = loop
    s = 2j * math.pi * np.atleast_1d(np.asarray(f, dtype=float))
    G = control.ss(Acl, E, C, np.zeros((C.shape[0], E.shape[1])), 0 if Ts is None else Ts)
    H = G(s if Ts is None else np.exp(s * Ts), squeeze=False)
    return H[0, 0] + s * H[0, 1]


def least_damped_pair(loop):
    """(f_d [Hz], zeta) of the least damped complex pole pair (discrete poles mapped by s = ln z / Ts)."""
    Acl, _, _, Ts = loop
    ev = np.linalg.eigvals(Acl)
    s = ev if Ts is None else np.log(ev.astype(complex)) / Ts
    s = s[s.imag > 1e-9]
    if Ts is not None:
        s = s[s.imag < math.pi / Ts * (1 - 1e-9)]
    if s.size == 0:
        return float("nan"), 1.0                 # real poles only: no resonance
    zeta = -s.real / np.abs(s)
    i = int(np.argmin(zeta))
    return float(s[i].imag / (2 * math.pi)), float(zeta[i])


def _offset(K, gain=1.0, current=False, **params):
    """Steady plate displacement [mm] of the linearised loop after a -1 mm frame step."""
    Acl, E, _, _ = maglev_loop(K, gain, current=current, **params)
    x = np.linalg.solve(Acl, -E @ np.array([-1e-3, 0.0]))
    return float(x[0] * 1e3)


def reading(gain=1.0, Ts=None, delay=0, current=False, **params):
    """The resonance and its side effects under one reading of the paper.

    Returns
    -------
    dict
        ``f1, z1`` and ``f2, z2``: the least damped pair with Table 2 No.1 and
        No.2; ``off1, off2``: the steady offsets [mm] after the -1 mm frame step
        with Table 1 No.1 and No.2; ``tau``: the coil's time constant L_z0/R [ms];
        ``misses``: which of the paper's findings the reading does not give.
    """
    out = {}
    for i, use in ((1, "No1"), (2, "No2")):
        out[f"f{i}"], out[f"z{i}"] = least_damped_pair(maglev_loop(_gains(2, use), gain, Ts, delay, current,
                                                                   **params))
        out[f"off{i}"] = _offset(_gains(1, use), gain, current, **params)
    _, lin = _lin(**params)
    out["tau"] = 0.0 if current else -1e3 / lin.A[2, 2]
    misses = []
    if not (math.isfinite(out["f1"]) and within(out["f1"], 15.0, ABOUT * 15.0)):
        misses.append("15 Hz")
    if not out["z2"] > out["z1"]:
        misses.append("No.1 only")
    if not (within(out["off1"], 0.5, ABOUT * 0.5) and within(out["off2"], 0.25, ABOUT * 0.25)):
        misses.append("Table 1 offsets")
    if not within(out["tau"], 13.0, ABOUT * 13.0):
        misses.append("13 ms")
    out["misses"] = misses
    return out


def _solve(fun, lo, hi):
    from scipy.optimize import brentq

    return float(brentq(fun, lo, hi, xtol=1e-12))


#: (label, what the reading changes, keyword arguments of :func:`reading` or the name of a solver)
READINGS = (
    ("the printed model, continuous loop", "", {}),
    ("eq 14 as printed: the amplifier on one coil (coils = 1)", "", {"coils": 1}),
    ("sampled at 0.2 ms, as simulated", "", {"Ts": 2e-4}),
    ("sampled at 1 ms with a one-sample computation delay", "", {"Ts": 1e-3, "delay": 1}),
    ("the measured 13 ms through R", "R = L_z0 / 13 ms", "R13"),
    ("the measured 13 ms through L_z0", "L_lea = 13 ms x R - L_eff/Z0", "L13"),
    ("a current-source amplifier (the coil current follows the command, no coil lag)", "", {"current": True}),
    ("an amplifier gain solved for 15 Hz (No.1)", "gain", "gain15"),
    ("L_z0 solved for 15 Hz (No.1)", "L_lea", "L15"),
)


def _reading_kwargs(spec):
    """The keyword arguments of a reading and the text of the value it sets."""
    if isinstance(spec, dict):
        return spec, ""
    K1 = _gains(2, "No1")
    if spec == "R13":
        v = L0 / 13e-3
        return {"R": v}, f"R = {num(v, 4)} Ohm"
    if spec == "L13":
        v = 13e-3 * R - L_EFF / Z0
        return {"L_lea": v}, f"L_lea = {num(v, 4)} H (L_z0 = {num(13e-3 * R, 4)} H)"
    if spec == "gain15":
        v = _solve(lambda g: least_damped_pair(maglev_loop(K1, g))[0] - 15.0, 0.2, 1.0)
        return {"gain": v}, f"solved: gain = {num(v, 4)}"
    if spec == "L15":
        v = _solve(lambda x: least_damped_pair(maglev_loop(K1, L_lea=x))[0] - 15.0, L_LEA, 2.0)
        return {"L_lea": v}, f"solved: L_lea = {num(v, 4)} H (L_z0 = {num(v + L_EFF / Z0, 4)} H)"
    raise ValueError(spec)


# ------------------------------------------------------------------ eq 14, section 5.2, eq 6, Fig. 8

def _eq14():
    m1, _ = _lin(coils=1)
    lin = m1.linearize(m1.equilibrium(at={"I_z": "I0"}, exact=False))
    rows = (("A_z[1,0]", "4 F0/(m_z Z0)", 4 * F0 / (MZ * Z0), lin.A[1, 0]),
            ("A_z[1,2]", "4 F0/(m_z I0)", 4 * F0 / (MZ * I0), lin.A[1, 2]),
            ("A_z[2,1]", "-(L_eff/L_z0) I0/Z0^2", -L_EFF / L0 * I0 / Z0 ** 2, lin.A[2, 1]),
            ("A_z[2,2]", "-R/L_z0", -R / L0, lin.A[2, 2]),
            ("B_z[2]", "1/L_z0 (per coil)", 1 / L0, lin.B[2, 0]),
            ("D_z[1,0]", "-4 F0/(m_z Z0)", -4 * F0 / (MZ * Z0), lin.E[1, 0]),
            ("D_z[2,1]", "(L_eff/L_z0) I0/Z0^2", L_EFF / L0 * I0 / Z0 ** 2, lin.E[2, 1]))
    return [Check(f"{SRC} eq 14", q, formula, num(ref, 7) + " (section 5.2's values)", num(got, 7),
                  f"identity: {ROUNDING:g} relative", rel(got, ref) <= ROUNDING,
                  note="linearisation of models/maglev.py at (Z0, I0), coils = 1")
            for q, formula, ref, got in rows]


def _balance():
    m, _ = _lin()
    p = m.parameter_values
    _, _, s = m.evaluate([0.0, 0.0, p["I0"]], [0.0], [0.0, 0.0])
    F = s[m.signal_names.index("F_z")]
    op = m.equilibrium()
    weight = p["m"] / p["units"] * p["g"]
    tol = half_unit("1.06") / 1.06 + half_unit("1.08") / 1.08
    return Check(f"{SRC} sec 5.2, eq 1", "static force of the two magnets vs the weight of a fifth of the plate [N]",
                 "F0 = 1.06 N, m = 1.08 kg, m_z = m/5", f"2 F0 = {num(2 * F0, 4)}, m g/5 = {num(MZ * 9.81, 4)}",
                 f"2 F_z(Z0, I0) = {num(2 * F, 4)} vs m_z g = {num(weight, 4)}",
                 f"{100 * tol:.2f} %: rounding of F0 and m", rel(2 * F, weight) <= tol,
                 note=f"models/maglev.py (g = {p['g']:g}); its equilibrium current at Z0 is {op.value('I_z'):.6g} A",
                 kind="consistency")


def _inductance_force():
    """F = -d/dZ (1/2 L I^2) at (Z0, I0) from the model's inductance (eqs 2-3, 6), and the model's force."""
    import casadi as ca

    m, _ = _lin()
    p = m.parameter_values
    x0, u0, w0 = [0.0, 0.0, p["I0"]], [0.0], [0.0, 0.0]
    J = ca.Function("J", [m.x, m.u, m.w, m.p], [ca.jacobian(m.s, m.w)])(x0, u0, w0, m.p_value)
    dpsi_dZ = float(np.array(J)[m.signal_names.index("psi_z"), m.disturbance_names.index("w_f")])  # dZ/dw_f = 1
    F_L = -0.5 * p["I0"] * dpsi_dZ
    _, _, s = m.evaluate(x0, u0, w0)
    F_model = s[m.signal_names.index("F_z")]
    tol = half_unit("1.06") / 1.06 + half_unit("1.06") / 1.06            # F0 and L_eff, both printed 1.06
    ratio = F0 / F_L
    holds = rel(F_model, p["F0"]) <= ROUNDING
    return Check(f"{SRC} eq 6", "F(Z0, I0) = -d/dZ (1/2 L I^2) with the printed L_eff [N]", "F0 = 1.06 (measured)",
                 f"L_eff I0^2/(2 Z0^2) = {num(L_EFF * I0 ** 2 / (2 * Z0 ** 2), 3)}",
                 num(F_L, 4), "half a unit of the printed 1.06", within(F_L, 1.06, half_unit("1.06")),
                 expect="not reproduced", kind="consistency",
                 note=f"the printed L_eff and the measured F0 disagree by a factor F0 / F = {ratio:.4f}, 2 within "
                      f"their rounding ({100 * tol:.2f} %): a finding about the paper, which no reading explains; the "
                      "model keeps L(Z) for the voltage (eqs 8-10) and scales the force to F0 at (Z0, I0)",
                 prediction=f"the force from the model's L(Z) (CasADi's derivative) equals the closed form "
                            f"L_eff I0^2/(2 Z0^2) (1e-12), and the model's F_z(Z0, I0) = {num(F_model, 6)} = F0 (1e-12)",
                 prediction_holds=holds and rel(F_L, L_EFF * I0 ** 2 / (2 * Z0 ** 2)) <= ROUNDING)


def fig8_force_line():
    """(slope [N/A^2], largest deviation from F = slope I^2 relative to F(0.7 A)) of the model at Z = Z0.

    Fig. 8's "force about linear in I^2 up to 0.7 A" holds for ``models/maglev.py`` by construction (its force is
    ∝ I^2): a test of the model, not a row of the table.
    """
    m, _ = _lin()
    cur = np.linspace(0.0, 0.7, 71)
    F = np.array([m.evaluate([0.0, 0.0, i], [0.0], [0.0, 0.0])[2][m.signal_names.index("F_z")] for i in cur])
    slope = F[-1] / cur[-1] ** 2
    return float(slope), float(np.max(np.abs(F - slope * cur ** 2)) / F[-1])


# ------------------------------------------------------------------ sections 5.1, 5.3

def _time_constant():
    _, lin = _lin(coils=1)
    tau = -1e3 / lin.A[2, 2]
    pred = 1e3 * L0 / R
    return Check(f"{SRC} sec 5.1, Fig. 9", "electrical time constant of one magnet [ms]", "about 13 (measured)",
                 f"L_z0/R = {num(pred, 4)} with the printed L_eff, L_lea, R (eq 10); 13 ms needs R = "
                 f"{num(L0 / 13e-3, 3)} Ohm or L_z0 = {num(13e-3 * R, 3)} H",
                 num(tau, 4), "about (10 %)", within(tau, 13.0, ABOUT * 13.0), expect="not reproduced",
                 note="-1/A_z[2,2] of the linearised models/maglev.py; the paper's parameters and its measurement "
                      "disagree, and the model keeps the parameters (the readings below try 13 ms)",
                 prediction=f"L_z0/R of the printed values, {num(pred, 4)} ms (1e-12)",
                 prediction_holds=rel(tau, pred) <= ROUNDING)


def _step(use, coils=None, plant=None):
    params = None if coils is None else {"coils": coils}
    sim = None if plant is None else {"plant": plant}
    return built(STEP, {"use": use}, sim, params), run(STEP, {"use": use}, sim, params)


def _closed_form_offset(b, use):
    """z/(-w) = 1/(f_bz Z0/(n R I) - 1) [mm per mm]: the exact steady state of the PD loop (force ∝ (I/Z)^2)."""
    p = b.model.parameter_values
    K = _gains(1, use)[0, 0]
    q = K * p["Z0"] / (p["coils"] * p["R"] * b.op.value("I_z"))
    return 1.0 / (q - 1.0)


def _remaining(b):
    """The transient of the sampled linear loop left at the end of the step run, relative to the offset."""
    sysd, K = b.sysd, b.controller.K
    Acl = sysd.A - sysd.B @ K
    sim = b.problem.simulation
    k_step = int(round(sim.disturbance["w_f"].at_time / sysd.Ts))
    m = sim.steps - 1 - k_step
    xss = np.linalg.solve(np.eye(sysd.nx) - Acl, sysd.E @ np.array([-1e-3, 0.0]))
    return float(abs((sysd.C @ np.linalg.matrix_power(Acl, m) @ xss)[0]) / abs(xss[0]))


def _offsets():
    out = []
    for use, printed in (("No1", "0.5"), ("No2", "0.25")):
        b, res = _step(use)
        z = float(res.x[-1, 0] - b.op.value("z_a")) * 1e3
        p = b.model.parameter_values
        derived = 1.0 / (_gains(1, use)[0, 0] * Z0 / (2 * R * I0) - 1.0)
        tail = res.x[int(round(0.1 / b.sysd.Ts)):, 0] * 1e3
        out.append(Check(f"{SRC} sec 5.3, Table 1, Figs 11-13", f"plate offset after the -1 mm frame step, {use} [mm]",
                         f"about +{printed} (about {int(round(float(printed) * 100))} % of the frame)",
                         f"1/(f_bz Z0/(2 R I0) - 1) = {num(derived, 3)} (eqs 12-15 at steady state, 2 coils)",
                         num(z, 3), "about (10 %)", within(z, float(printed), ABOUT * float(printed)),
                         note=f"nonlinear run of maglev_pd_step.toml (coils = {p['coils']:g}), peak "
                              f"{num(tail.max(), 3)} mm; only with the amplifier across both series coils "
                              "(Fig. 5), see the next row"))
    vals, preds, ok = [], [], True
    for use in ("No1", "No2"):
        b, res = _step(use, coils=1, plant="linear")
        z = float(res.x[-1, 0]) * 1e3
        cf = _closed_form_offset(b, use)
        vals.append(z)
        preds.append(cf)
        ok = ok and rel(z, cf) <= _remaining(b) + ROUNDING
    d = [1.0 / (_gains(1, u)[0, 0] * Z0 / (R * I0) - 1.0) for u in ("No1", "No2")]
    out.append(Check(f"{SRC} sec 5.3, eq 14", "plate offset with eq 14's per-coil input (coils = 1), No1 / No2 [mm]",
                     "about +0.5 / 0.25", f"1/(f_bz Z0/(R I0) - 1) = {num(d[0], 3)} / {num(d[1], 3)}",
                     f"{num(vals[0], 3)} / {num(vals[1], 3)}", "about (10 %)",
                     within(vals[0], 0.5, 0.05) and within(vals[1], 0.25, 0.025), expect="explained",
                     note="eq 14 is per coil, the amplifier drives the two coils in series (Fig. 5): B = 1/(2 L_z0); "
                          "maglev_pd_step.toml with coils = 1 on the linearised plant (eq 14 itself)",
                     prediction="the per-coil offsets " + " / ".join(num(v, 6) for v in preds)
                                + " mm (the steady state with n = 1), to the transient left at the end of the run",
                     prediction_holds=ok))
    return out


def _current_offsets():
    di = {}
    for use in ("No1", "No2"):
        b, res = _step(use)
        di[use] = float(res.x[-1, 2] - b.op.value("I_z"))
    d = {u: -_gains(1, u)[0, 0] * (1.0 / (_gains(1, u)[0, 0] * Z0 / (2 * R * I0) - 1.0)) * 1e-3 / (2 * R)
         for u in ("No1", "No2")}
    return Check(f"{SRC} sec 5.3, Figs 11(b), 13(b)", "coil-current offset after the frame step, No1 / No2 [A]",
                 "smaller with No.2 (with the smaller plate offset)",
                 f"-f_bz z/(2 R) = {num(d['No1'], 3)} / {num(d['No2'], 3)}",
                 f"{num(di['No1'], 3)} / {num(di['No2'], 3)}", "ordering of |offset|",
                 abs(di["No2"]) < abs(di["No1"]), note="nonlinear runs of maglev_pd_step.toml")


def _fig10():
    frac = -1e-3 / Z0
    return Check(f"{SRC} sec 5.3, Fig. 10", "frame step / gap", "-1 mm, 20 % of the 5 mm gap", "",
                 f"-1 mm / {num(Z0 * 1e3, 3)} mm = {num(100 * abs(frac), 3)} %", "exact", within(frac, -0.2, ROUNDING),
                 note="the printed step against the printed gap Z0 (the problem file's step is a test)",
                 kind="consistency")


def _plate_mass():
    """Sec 2: the 800 x 600 x 0.3 mm SS400 plate (and its pipes, about 10 % of it) against m = 1.08 kg."""
    rho = 7.85e3                                     # SS400, kg/m^3 (JIS G 3101 steel: not printed in the paper)
    plate = 0.8 * 0.6 * 0.3e-3 * rho
    rr = half_unit("800") / 800 + half_unit("600") / 600 + half_unit("0.3") / 0.3
    out = []
    for label, mass, share in (("m is the levitated object: the plate with its carbon pipes (about 10 % of the "
                                "plate's mass, section 2)", plate * 1.10, half_unit("10") / 100),
                               ("m is the plate alone", plate, 0.0)):
        tol = mass * (rr + share)
        out.append(Check(f"{SRC} sec 2, sec 5.2", "mass from the plate's printed size and material against m [kg]",
                         "800 x 600 x 0.3 mm SS400; m = 1.08 kg", f"{num(mass, 4)} (steel 7.85 g/cm^3)", "1.08",
                         f"±{num(tol, 2)} kg: the rounding of 800, 600 and 0.3 mm (worst case {100 * rr:.0f} %, the "
                         "thickness's one printed digit dominates)" + (", and of the pipes' 10 %" if share else ""),
                         within(1.08, mass, tol), group="plate mass", reading=label, kind="consistency",
                         note="the thickness printed to one digit makes this a weak check: it cannot tell the readings "
                              "apart"))
    return out


def _about_ten_percent():
    """Sec 5.4: the paper calls its simulated 2.78e-5 against the measured 3.01e-5 "an error of about 10 %"."""
    err = 100 * (3.01e-5 - 2.78e-5) / 3.01e-5
    h = half_unit("3.01e-5")
    lo = 100 * (3.01e-5 - h - (2.78e-5 + h)) / (3.01e-5 - h)
    hi = 100 * (3.01e-5 + h - (2.78e-5 - h)) / (3.01e-5 + h)
    tol = ABOUT * 10 + half_unit("10")
    return Check(f"{SRC} sec 5.4", "error of the simulated plate std against the measured, No1 [%]",
                 "about 10 % (2.78e-5 against 3.01e-5 m)", f"{err:.2f}", f"{err:.2f}",
                 f"about (10 %) of 10 plus half a unit: ±{num(tol, 2)}", within(err, 10.0, tol),
                 expect="not reproduced", kind="consistency",
                 note="the paper rounds its own 7.6 % to 'about 10 %' (the table's 10 % rule for 'about', table.ABOUT, "
                      "is that generous reading)",
                 prediction=f"the error with the printed digits' rounding propagated lies in [{lo:.2f}, {hi:.2f}] %, "
                            f"outside 10 ± {num(tol, 2)} however the digits are read",
                 prediction_holds=hi < 10 - tol)


def _fig12():
    b, res = _step("No1")
    _, lin = _step("No1", plant="linear")
    z_nl = res.x[:, 0] - b.op.value("z_a")
    z_li = lin.x[:, 0]
    dev = float(np.max(np.abs(z_nl - z_li)) / np.max(np.abs(z_li)))
    sim = b.problem.simulation
    k = int(round(sim.disturbance["w_f"].at_time / b.sysd.Ts))
    ratio = float((res.x[k + 1, 1] - b.op.value("v_a")) / lin.x[k + 1, 1])
    w = sim.disturbance["w_f"].value
    Z0m = b.model.parameter_values["Z0"]
    pred = ((Z0m / (Z0m + w)) ** 2 - 1) / (-2 * w / Z0m)
    lin_c = b.linear
    tol = 0.5 * b.sysd.Ts * float(np.max(np.abs(np.linalg.eigvals(lin_c.A - lin_c.B @ b.controller.K))))
    return Check(f"{SRC} Figs 11-12", "the linear simulation (eq 14) against the plant, No1: largest difference of "
                 "the plate transients / their peak", "good agreement (Fig. 12 against Fig. 11)", "",
                 num(dev, 3), "about (10 %)", dev <= ABOUT, expect="not reproduced",
                 note="the paper compares its linear simulation with its experiment, whose record is not in the seed; "
                      "mpcgen can only compare eq 14 with its own nonlinear model, and there the agreement fails: the "
                      "step is 20 % of the gap, so the force (I/Z)^2 jumps by (5/4)^2 - 1 = 56 % where eq 14 gives "
                      "40 %; the steady states agree exactly (maglev_pd_step.toml, nonlinear and linearised, both "
                      "sampled at 0.2 ms)",
                 prediction=f"the plate's acceleration right after the step, nonlinear / eq 14 = "
                            f"((Z0/(Z0 - 1 mm))^2 - 1)/(2 x 1 mm/Z0) = {num(pred, 5)}: from the velocities one "
                            f"sample later {num(ratio, 5)}, "
                            f"to first order in Ts (Ts |lambda|max / 2 = {100 * tol:.2g} %)",
                 prediction_holds=rel(ratio, pred) <= tol)


def largest_coil_current():
    """The largest coil current [A] of the step and random runs, No1 and No2: a sanity check (a test), not a row."""
    top = []
    for use in ("No1", "No2"):
        top.append(float(np.max(_step(use)[1].x[:, 2])))
        top.append(float(np.max(run(RANDOM, {"use": use}).x[:, 2])))
    return max(top)


# ------------------------------------------------------------------ section 5.4, Figs 14-17

def _random(use, plant=None):
    sim = None if plant is None else {"plant": plant}
    return built(RANDOM, {"use": use}, sim), run(RANDOM, {"use": use}, sim)


def _random_stats(use):
    """The run's ratio and std over the window, their CIs, the flat-spectrum predictions and the Welch PSD."""
    from ..study.figures import welch_psd

    b, res = _random(use)
    bl, rl = _random(use, "linear")
    iw = list(res.names["w"]).index("w_f")
    y = res.y[:, 0] - b.op.y[0]
    w = res.w[:, iw] - b.op.w[iw]
    yl = rl.y[:, 0]
    T = y.size
    skip = T // 8
    Ts = b.sysd.Ts
    om, W = harmonics(w, Ts)
    loop_d = (b.sysd.A - b.sysd.B @ b.controller.K, b.sysd.E, b.sysd.C, Ts)
    Hd = frequency_response(loop_d, om / (2 * math.pi))
    st = window_std_stats(Hd * W, W, om, T - skip, Ts)
    lin = b.linear
    Hc = frequency_response((lin.A - lin.B @ b.controller.K, lin.E, lin.C, None), om / (2 * math.pi))
    psd = welch_psd(y[skip:], 1.0 / Ts, (0.0, 50.0))
    f = psd["f"]
    low = (f >= 1.0) & (f <= 5.0)
    fd = least_damped_pair(loop_d)[0]
    psd_peak = resonance_peak(f, psd["psd"], fd)
    i = int(np.argmin(np.abs(f - psd_peak))) if math.isfinite(psd_peak) else int(np.argmax(psd["psd"]))
    fine = np.arange(0.5, 50.0 + 1e-9, 0.01)
    Hfine = np.abs(frequency_response(loop_d, fine))
    Z0m = b.model.parameter_values["Z0"]
    return {"ratio": float(np.std(y[skip:]) / np.std(w[skip:])), "std": float(np.std(y[skip:])),
            "ratio_lin": float(np.std(yl[skip:]) / np.std(w[skip:])), "std_lin": float(np.std(yl[skip:])),
            "nonlinear": float(np.max(np.abs(res.x[:, 0] - b.op.value("z_a") - w)) / Z0m),
            "sd_log_ratio": st["sd_log_ratio"], "sd_log_std": st["sd_log_std"],
            "expect_sampled": st["ratio"],
            "expect_cont": float(np.sqrt(np.sum(np.abs(Hc * W) ** 2) / np.sum(np.abs(W) ** 2))),
            "om": om, "W": W, "Hd": Hd, "T": T, "skip": skip, "Ts": Ts, "window": (T - skip) * Ts,
            "psd_peak": psd_peak, "psd_res": psd["resolution"],
            "psd_prominence": float(psd["psd"][i] / np.mean(psd["psd"][low])),
            "h_peak": resonance_peak(fine, Hfine, fd),
            "h_prominence": float((Hfine.max() / np.sqrt(np.mean(Hfine[(fine >= 1) & (fine <= 5)] ** 2))) ** 2),
            "pair": least_damped_pair(loop_d), "frame_std": float(np.std(w))}


def _ci(value, sd_log):
    lo, hi = value * math.exp(-Z95 * sd_log), value * math.exp(Z95 * sd_log)
    return lo, hi, max(hi - value, value - lo)


def _std_ratios(st):
    """Table 2's std ratios and Fig. 16's simulated std: No1's two rows, then No2's quantity with its readings."""
    out = []
    printed = {"No1": ("3.01e-5", "about 50 %"), "No2": ("1.54e-5", "about 25 %")}
    p_meas = _fit_slope(st, 3.01e-5 / 6.01e-5)
    p_sim = _fit_slope(st, 2.78e-5 / 6.01e-5)
    flat = "a flat 0-50 Hz frame spectrum (the problem file's; the paper's measured record of Fig. 14 is not in the seed)"
    slopes = (f"readings tried: a frame spectrum falling as f^-p gives this number only with p fitted to it "
              f"(p = {num(p_meas, 3)}), and the paper's simulated 2.78e-5 needs another slope (p = {num(p_sim, 3)}): "
              "one slope does not explain both, so the spectrum is not an explanation")
    rows = {}
    for use in ("No1", "No2"):
        s = st[use]
        paper = float(printed[use][0]) / 6.01e-5
        lo, hi, half = _ci(s["ratio"], s["sd_log_ratio"])
        tol = ABOUT * paper + half
        ok = within(s["ratio"], paper, tol)
        pred = (f"the linearised sampled loop on the same flat-spectrum record, {num(s['ratio_lin'], 4)}, within the "
                f"neglected second-order terms (largest gap change / Z0 = {num(100 * s['nonlinear'], 2)} %)")
        holds = rel(s["ratio"], s["ratio_lin"]) <= s["nonlinear"]
        note = (f"nonlinear run of maglev_pd_random.toml ({s['T']} samples of {s['Ts'] * 1e3:g} ms, one period of the "
                f"frame motion; std over the last {num(s['window'], 3)} s); flat-spectrum expectation over the random "
                f"phases: {num(s['expect_sampled'], 3)} sampled, {num(s['expect_cont'], 3)} continuous")
        kw = dict(reading=flat)
        if use == "No1":
            kw.update(expect="not reproduced")
            note = slopes + ". " + note
        else:
            kw.update(group="No2 ratio", reading=flat + ", sampled at 0.2 ms (the paper prints no sampling time)")
        rows[use] = Check(f"{SRC} sec 5.4, Table 2, Figs 15, 17", f"plate std / frame std, {use}",
                          f"{printed[use][1]} ({printed[use][0]} / 6.01e-5 m)", f"{num(paper, 4)}",
                          f"{num(s['ratio'], 4)} [95 % CI {num(lo, 4)}, {num(hi, 4)}]",
                          f"about (10 %) plus the 95 % CI of one run (±{num(100 * half / s['ratio'], 2)} %)", ok,
                          note=note, prediction=pred, prediction_holds=holds, **kw)
    out.append(rows["No1"])
    s = st["No1"]
    lo, hi, half = _ci(s["std"], s["sd_log_std"])
    out.append(Check(f"{SRC} sec 5.4, Fig. 16", "simulated plate std, No1 [m]", "2.78e-5 (the paper's simulation)", "",
                     f"{num(s['std'], 4)} [95 % CI {num(lo, 3)}, {num(hi, 3)}]",
                     "half a unit of the last printed digit plus the 95 % CI of one run",
                     within(s["std"], 2.78e-5, half_unit("2.78e-5") + half), expect="not reproduced", reading=flat,
                     note=f"the paper's simulation is driven by the measured frame record of Fig. 14; a frame spectrum "
                          f"falling as f^-{num(p_sim, 3)} gives 2.78e-5 with this model, but the measured ratio of the "
                          f"row above needs f^-{num(p_meas, 3)}",
                     prediction=f"the linearised sampled loop on the same record, {num(s['std_lin'], 4)} m, within the "
                                f"neglected second-order terms ({num(100 * s['nonlinear'], 2)} %)",
                     prediction_holds=rel(s["std"], s["std_lin"]) <= s["nonlinear"]))
    out.append(rows["No2"])
    s2 = st["No2"]
    paper2 = 1.54e-5 / 6.01e-5
    tol2 = ABOUT * paper2
    common = dict(group="No2 ratio")
    out.append(Check(f"{SRC} sec 5.4, Table 2", "plate std / frame std, No2: expectation over the random phases",
                     "about 25 % (1.54e-5 / 6.01e-5 m)", num(paper2, 4), num(s2["expect_cont"], 4), "about (10 %)",
                     within(s2["expect_cont"], paper2, tol2), reading="a flat spectrum, the continuous loop",
                     note="the printed gains as a continuous PD law", **common))
    Ts_alt = 1e-3
    lin = st["No2"]["lin"]
    sd_alt = lin.discretize(Ts_alt)
    loop_alt = (sd_alt.A - sd_alt.B @ _gains(2, "No2"), sd_alt.E, sd_alt.C, Ts_alt)
    H_alt = frequency_response(loop_alt, s2["om"] / (2 * math.pi))
    alt = float(np.sqrt(np.sum(np.abs(H_alt * s2["W"]) ** 2) / np.sum(np.abs(s2["W"]) ** 2)))
    alt_ctrl = _expectation_resolvent(loop_alt, s2["om"], s2["W"])
    out.append(Check(f"{SRC} sec 5.4, Table 2", "plate std / frame std, No2: expectation over the random phases",
                     "about 25 % (1.54e-5 / 6.01e-5 m)", num(paper2, 4), num(alt, 4), "about (10 %)",
                     within(alt, paper2, tol2), expect="not reproduced", reading="a flat spectrum, sampled at 1 ms",
                     note="at 1 ms Table 2's No.2 gains leave a lightly damped discrete pair: the verdict of this "
                          "quantity depends on the sampling time, which the paper does not print",
                     prediction=f"the same expectation from the 1 ms loop's resolvent solved directly, "
                                f"{num(alt_ctrl, 4)} (1e-9)", prediction_holds=rel(alt, alt_ctrl) <= 1e-9, **common))
    r2 = _slope_ratio(st["No2"], p_meas)
    r_lo, r_hi = _slope_ratio(st["No2"], 0.0), _slope_ratio(st["No2"], 1.0)
    out.append(Check(f"{SRC} sec 5.4, Table 2, Fig. 14", "plate std / frame std, No2: expectation over the random "
                     "phases", "about 25 % (1.54e-5 / 6.01e-5 m)", num(paper2, 4), f"{num(r2, 4)} (p = {num(p_meas, 3)})",
                     "about (10 %)", within(r2, paper2, ABOUT * paper2),
                     reading=f"a frame spectrum falling as f^-p, p fitted to No.1's measured ratio",
                     note=f"this confirms nothing about the slope: p = 0 gives {num(r_lo, 4)} and p = 1 gives "
                          f"{num(r_hi, 4)}, both within the tolerance as well", **common))
    return out


def _expectation_resolvent(loop, om, W):
    """sqrt(sum |H W|^2 / sum |W|^2) with H = C (z I - A_cl)^-1 E [1, j om] solved directly (an implementation
    independent of :func:`frequency_response`, which uses python-control)."""
    Acl, E, C, Ts = loop
    n = Acl.shape[0]
    H = np.array([(C @ np.linalg.solve(np.exp(1j * w * Ts) * np.eye(n) - Acl, E @ np.array([1.0, 1j * w])))[0]
                  for w in om])
    return float(np.sqrt(np.sum(np.abs(H * W) ** 2) / np.sum(np.abs(W) ** 2)))


def _slope_ratio(s, p):
    f = s["om"] / (2 * math.pi)
    wgt = np.abs(s["W"]) ** 2 * f ** (-p)
    return float(np.sqrt(np.sum(np.abs(s["Hd"]) ** 2 * wgt) / np.sum(wgt)))


def _fit_slope(st, target):
    return _solve(lambda p: _slope_ratio(st["No1"], p) - target, 0.0, 4.0)


def resonance_peak(f, mag, f_d):
    """The frequency of the largest local maximum of ``mag`` within [f_d / 2, 2 f_d] (NaN if none or f_d is NaN).

    A peak finder that tracks the resonance it means: a global argmax over a band jumps to the band's edge
    when the low-frequency gain rises above the resonance.
    """
    f, mag = np.asarray(f, dtype=float), np.asarray(mag, dtype=float)
    if not math.isfinite(f_d):
        return float("nan")
    loc = [i for i in range(1, mag.size - 1) if mag[i] > mag[i - 1] and mag[i] >= mag[i + 1]
           and f_d / 2 <= f[i] <= 2 * f_d]
    return float(f[max(loc, key=lambda i: mag[i])]) if loc else float("nan")


def _spectrum_row(st, p):
    """The resonance under the f^-p frame spectrum: a reading of the 15 Hz quantity."""
    peaks, ok = [], True
    fine = np.arange(5.0, 50.0 + 1e-9, 0.01)
    for use in ("No1", "No2"):
        b = built(RANDOM, {"use": use})
        loop = (b.sysd.A - b.sysd.B @ b.controller.K, b.sysd.E, b.sysd.C, b.sysd.Ts)
        P = np.abs(frequency_response(loop, fine)) ** 2 * fine ** (-p)
        fd, zeta = st[use]["pair"]
        fp = resonance_peak(fine, P, fd)
        peaks.append(fp)
        ok = ok and abs(fp - st[use]["h_peak"]) <= zeta * fd
    return Check(f"{SRC} Figs 15(b), 16(b)", "peak of the plate PSD, No1 / No2 [Hz]", "about 15 (No1)",
                 "", f"{num(peaks[0], 3)} / {num(peaks[1], 3)} (p = {num(p, 3)})", "about (10 %)",
                 within(peaks[0], 15.0, 1.5), expect="not reproduced", group="15 Hz",
                 reading="a frame spectrum falling as f^-p, p fitted to No.1's measured std ratio",
                 note="the spectrum's slope weights the low frequencies, not the resonance",
                 prediction="each peak within the resonance's half-width zeta f_d of the flat-spectrum peak of |H| ("
                            + " / ".join(num(st[u]["h_peak"], 3) for u in ("No1", "No2")) + " Hz)",
                 prediction_holds=ok)


def _resonance(st):
    s1, s2 = st["No1"], st["No2"]
    peak15 = Check(f"{SRC} Figs 15(b), 16(b)", "peak of the plate PSD, No1 [Hz]", "about 15", "",
                   f"{num(s1['psd_peak'], 3)} (Welch, resolution {num(s1['psd_res'], 3)} Hz)",
                   "about (10 %) plus one Welch bin", within(s1["psd_peak"], 15.0, 1.5 + s1["psd_res"]),
                   expect="not reproduced", group="15 Hz",
                   reading="the printed model, a flat 0-50 Hz frame spectrum, sampled at 0.2 ms (the problem file's)",
                   note=f"the printed model's loop resonates at {num(s1['pair'][0], 3)} Hz (zeta "
                        f"{num(s1['pair'][1], 3)} sampled); no reading of the paper investigated here gives 15 Hz (the "
                        "sub-rows)",
                   prediction=f"the peak of |H| of the sampled linearised loop near its least damped pair, "
                              f"{num(s1['h_peak'], 3)} Hz, within one bin",
                   prediction_holds=abs(s1["psd_peak"] - s1["h_peak"]) <= s1["psd_res"])
    z1, z2 = s1["pair"][1], s2["pair"][1]
    holds = (s2["psd_prominence"] > s1["psd_prominence"]) == (s2["h_prominence"] > s1["h_prominence"]) and \
        abs(s2["psd_peak"] - s2["h_peak"]) <= s2["psd_res"]
    only1 = Check(f"{SRC} Figs 15-17", "resonance with No.1 only: zeta of the least damped pair, No1 / No2; "
                  "PSD peak / its 1-5 Hz level", "a resonance with No.1, none with No.2 (Fig. 17)", "",
                  f"zeta {num(z1, 3)} / {num(z2, 3)}; {num(s1['psd_prominence'], 3)} / "
                  f"{num(s2['psd_prominence'], 3)} "
                  f"at {num(s1['psd_peak'], 3)} / {num(s2['psd_peak'], 3)} Hz", "ordering",
                  z2 > z1 and s2["psd_prominence"] < s1["psd_prominence"], expect="not reproduced",
                  note="with the printed parameters No.2's pair is the less damped one (continuous: "
                       f"{num(st['cont'][0][1], 3)} / {num(st['cont'][1][1], 3)}); the reading sub-rows of the "
                       "15 Hz quantity test this finding too",
                  prediction="the simulated PSDs order as the linearised loop's |H| (peak / 1-5 Hz level "
                             f"{num(s1['h_prominence'], 3)} / {num(s2['h_prominence'], 3)}), No2's peak within one "
                             f"bin of {num(s2['h_peak'], 3)} Hz", prediction_holds=holds)
    return peak15, only1


def _readings():
    """The readings that could move the resonance: sub-rows of the 15 Hz quantity.

    Each row's own value is asserted against an independent computation: the least damped pair's frequency
    (from the eigenvalues) is the peak of the loop's |H| within the pair's half-width (or, with real poles only,
    |H| has no resonance peak).  Which findings a reading misses is computed, not asserted here (a test pins
    the documented misses).
    """
    out = []
    fine = np.arange(2.0, 80.0 + 1e-9, 0.01)

    def pair(f, z):
        if not math.isfinite(f):
            return "no resonance (real poles)"
        return f"{num(f, 3)} Hz (zeta {num(z, 3)}{', unstable' if z < 0 else ''})"

    for label, _, spec in READINGS:
        kw, text = _reading_kwargs(spec)
        r = reading(**kw)
        solved = ""
        if text.startswith("solved: "):
            solved, text = text[len("solved: "):] + "; ", ""
        cell = (f"{solved}No.1 {pair(r['f1'], r['z1'])}, No.2 {pair(r['f2'], r['z2'])}; offsets "
                f"{num(r['off1'], 3)} / {num(r['off2'], 3)} mm; tau {num(r['tau'], 3)} ms")
        loop = maglev_loop(_gains(2, "No1"), **kw)          # the loop reading() evaluates for No.1
        mag = np.abs(frequency_response(loop, fine))
        fp = resonance_peak(fine, mag, r["f1"])
        if math.isfinite(r["f1"]):
            pred = (f"No.1's |H| peaks at {num(fp, 3)} Hz, within the half-width zeta f_d = "
                    f"{num(abs(r['z1']) * r['f1'], 2)} Hz of the pair")
            holds = math.isfinite(fp) and abs(fp - r["f1"]) <= abs(r["z1"]) * r["f1"] + 0.01
        else:
            interior = [i for i in range(1, mag.size - 1) if mag[i] > mag[i - 1] and mag[i] >= mag[i + 1]]
            pred = "No.1's |H| has no peak between 2 and 80 Hz (real poles)"
            holds = not interior
        out.append(Check(f"{SRC} Figs 15-17", "peak of the plate PSD, No1 [Hz]",
                         "about 15 Hz with No.1 only; Table 1 offsets about 0.5 / 0.25 mm; tau about 13 ms",
                         text, cell, "about (10 %) each; No.1 only: No.2's pair better damped than No.1's",
                         not r["misses"], expect="not reproduced", group="15 Hz", reading=label,
                         note="misses: " + ", ".join(r["misses"]), prediction=pred, prediction_holds=holds))
    return out


def checks():
    """The rows of Hasegawa et al. 2004, in the order of the paper (a quantity's readings follow it)."""
    st = {use: _random_stats(use) for use in ("No1", "No2")}
    for use in ("No1", "No2"):
        st[use]["lin"] = built(RANDOM, {"use": use}).linear
    st["cont"] = [least_damped_pair(maglev_loop(_gains(2, u))) for u in ("No1", "No2")]
    peak15, only1 = _resonance(st)
    return (_plate_mass() + _eq14() + [_inductance_force(), _balance(), _time_constant(), _fig10()] + _offsets()
            + [_current_offsets(), _fig12()] + _std_ratios(st) + [_about_ten_percent()]
            + [peak15, _spectrum_row(st, _fit_slope(st, 3.01e-5 / 6.01e-5))] + _readings() + [only1])
