"""Exothermic CSTR: first-order irreversible A -> B with a cooling jacket.

Source: the textbook parameter set of the non-isothermal CSTR in D. E. Seborg,
T. F. Edgar, D. A. Mellichamp, *Process Dynamics and Control* (Wiley), also
used by B. W. Bequette, *Process Control: Modeling, Design and Simulation*
(Prentice Hall 2003) and in many MPC benchmarks (the numbers below; the
example number in either book was not checked):

    q = 100 L/min, V = 100 L, CAf = 1 mol/L, Tf = 350 K, rho = 1000 g/L,
    Cp = 0.239 J/(g K), -dH = 5e4 J/mol, E/R = 8750 K, k0 = 7.2e10 1/min,
    UA = 5e4 J/(min K).

Model (perfect mixing, constant volume and properties, jacket temperature Tc
as the manipulated input):

    dCA/dt = q/V (CAf - CA) - k(T) CA
    dT/dt  = q/V (Tf - T) + (-dH)/(rho Cp) k(T) CA + UA/(V rho Cp) (Tc - T)
    k(T)   = k0 exp(-E/(R T))

TIME IS IN MINUTES: the derivatives are per minute, and the model says so
(``ModelBuilder("cstr", time_unit="min")``), so the sampling time of a problem
file, ``at_time`` of its signals and every time in its results (simulate's
text, CSV, plots, study reports) are minutes and are labelled as such.

States: CA (mol/L), T (K).  Input: the coolant (jacket) temperature Tc (K,
absolute).  No disturbance inputs: the feed temperature Tf and concentration CAf
are parameters (``--param Tf=...``); the input disturbance of the problem files
acts on Tc.
Output: the reactor temperature T (K); CA is a signal (``CA_out``) only, so the
loop is SISO.

Operating point: with Tc = 300 K the reactor has three steady states, and the
middle one, T = 350 K, CA = 0.5 mol/L, is open-loop UNSTABLE.  At T = 350 K,
k = 0.99996 1/min, so the mass balance gives CA = q/V CAf / (q/V + k) = 0.50002
mol/L and the heat balance (with T = Tf) Tc = T - (-dH) k CA V / UA = 300.0017
K.  Since several equilibria share Tc = 300 K, the default point FIXES the
temperature at T_op = 350 K and solves for CA and Tc (closed-form guesses, so
the symbolic linearisation is written in the parameters).  Its Jacobian has
eigenvalues +2.834 and -0.454 1/min (the unstable mode has a time constant of
0.35 min = 21 s).
"""

import casadi as ca

from mpcgen import ModelBuilder


def make_model(q=100.0, V=100.0, CAf=1.0, Tf=350.0, rho=1000.0, Cp=0.239, mdH=5e4,
               EoverR=8750.0, k0=7.2e10, UA=5e4, T_op=350.0):
    b = ModelBuilder("cstr", time="continuous", time_unit="min")
    q = b.parameter("q", q, unit="L/min", doc="volumetric feed and outlet flow")
    V = b.parameter("V", V, unit="L", doc="reactor volume")
    CAf = b.parameter("CAf", CAf, unit="mol/L", doc="feed concentration of A")
    Tf = b.parameter("Tf", Tf, unit="K", doc="feed temperature")
    rho = b.parameter("rho", rho, unit="g/L", doc="density of the reacting mixture")
    Cp = b.parameter("Cp", Cp, unit="J/(g K)", doc="heat capacity of the reacting mixture")
    mdH = b.parameter("mdH", mdH, unit="J/mol", doc="heat of reaction, -dH (exothermic: positive)")
    EoverR = b.parameter("EoverR", EoverR, unit="K", doc="activation energy over the gas constant, E/R")
    k0 = b.parameter("k0", k0, unit="1/min", doc="pre-exponential factor")
    UA = b.parameter("UA", UA, unit="J/(min K)", doc="jacket heat-transfer coefficient times area")
    T_op = b.parameter("T_op", T_op, unit="K", doc="reactor temperature of the operating point")

    CA = b.state("CA", unit="mol/L", doc="concentration of A in the reactor")
    T = b.state("T", unit="K", doc="reactor temperature")
    Tc = b.input("Tc", unit="K", doc="coolant (jacket) temperature, absolute")

    def rate_constant(temp):
        return k0 * ca.exp(-EoverR / temp)

    k = rate_constant(T)
    b.dynamics(
        CA=q / V * (CAf - CA) - k * CA,
        T=q / V * (Tf - T) + mdH / (rho * Cp) * k * CA + UA / (V * rho * Cp) * (Tc - T),
    )
    b.output("T", T, unit="K", doc="reactor temperature (measured)")
    b.signal("CA_out", CA, unit="mol/L", doc="concentration of A (not measured by the controller)")
    b.signal("r", k * CA, unit="mol/(L min)", doc="reaction rate k(T) CA")

    # Closed-form steady state at T = T_op: the mass balance gives CA, the heat balance Tc.
    k_op = rate_constant(T_op)
    CA_op = q / V * CAf / (q / V + k_op)
    Tc_op = T_op - (q / V * (Tf - T_op) + mdH / (rho * Cp) * k_op * CA_op) * (V * rho * Cp) / UA
    b.operating_point(fixed={"T": T_op}, solve={"CA": CA_op, "Tc": Tc_op})
    return b.build()
