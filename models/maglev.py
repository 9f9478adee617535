"""Electromagnetic levitation of a thin steel plate, one of five magnet units.

Source: seed ``003_f2c2f5c7046d203d.txt`` (Hasegawa, Oshinoya, Ishibashi 2004,
*Vibration isolation control of an electromagnetic levitation system for thin
steel plate*), section 3, eqs (1)-(14), parameters of section 5.2.

One fifth of the plate (m_z = m/5, eq 1) hangs under a unit of two E-core
electromagnets whose coils are connected in series to one amplifier (Fig. 5).
States: absolute plate displacement z_a (up positive, from the levitation
position), its velocity v_a, and the coil current I_z (the full current, not
the deviation).  Input: the amplifier voltage V.  Disturbances: the frame
displacement w_f and velocity wdot_f (eq 11: z_a - w_f = -z_gamma, so the gap
is Z = Z0 - (z_a - w_f)).

Per magnet (eqs 2, 3, 8):  L(Z) = L_eff/Z + L_lea,
F(Z, I) = -d/dZ (1/2 L(Z) I^2) (attraction, upwards), coil voltage
R I + d/dt (L(Z) I).  Plate: m_z dv_a/dt = 2 F - m_z g (eq 1 plus gravity).

Two inconsistencies of the printed parameters, and what this model does:

1. Force calibration.  With the printed L_eff = 1.06e-4 H m, eq (6) gives
   F(Z0, I0) = L_eff I0^2/(2 Z0^2) = 0.53 N, half the measured F0 = 1.06 N
   (while 2 F0 = m_z g = 2.119 N holds).  Eq (14) is written in the measured
   F0, so the force derived from L(Z) is scaled by
   k_F = F0 / (L_eff I0^2 / (2 Z0^2)) (= 2.0 with the defaults): the force law
   has the shape of eq (3) and the measured value at (Z0, I0).  The inductance
   in the voltage equation keeps the printed L_eff: it sets the back-EMF term
   of eq (9) and L_z0 = L_eff/Z0 + L_lea of eq (10) exactly as printed.  (A
   third mismatch, left as printed: L_z0/R = 20 ms, while section 5.1 measures
   an electrical time constant of about 13 ms for one magnet.)

2. Coil voltage vs amplifier voltage.  Eq (14) is per coil (B_z = 1/L_z0), but
   the amplifier drives both coils in series, so V = coils * (R I + dpsi/dt)
   with ``coils = 2``: the input gain seen by the PD law of Tables 1-2 is
   1/(2 L_z0).  Only then does a -1 mm frame step move the plate by about
   +0.5 mm (Table 1 No.1) and +0.25 mm (No.2) as section 5.3 reports; with
   ``coils=1`` the input is the voltage of one coil and B equals eq (14).

Linearised at (Z0, I0) (``at={"I_z": "I0"}``) the model gives eq (14) exactly;
that point is an equilibrium only within the rounding of the printed F0 and m
(2 F0 = 2.12 N vs m_z g = 2.119 N).  The default equilibrium fixes the gap at
Z0 and solves for the current that carries m_z g: I_z = I0 sqrt(m_z g/(2 F0)).
"""

import casadi as ca

from mpcgen import ModelBuilder


def make_model(m=1.08, F0=1.06, R=10.3, L_eff=1.06e-4, L_lea=0.1891, Z0=5e-3, I0=0.5,
               g=9.81, units=5, coils=2):
    b = ModelBuilder("maglev", time="continuous")
    m = b.parameter("m", m, unit="kg", doc="mass of the plate (section 5.2)")
    F0 = b.parameter("F0", F0, unit="N", doc="measured static force per magnet at (Z0, I0)")
    R = b.parameter("R", R, unit="Ohm", doc="resistance of one coil")
    L_eff = b.parameter("L_eff", L_eff, unit="H m", doc="gap-dependent inductance coefficient (eq 2)")
    L_lea = b.parameter("L_lea", L_lea, unit="H", doc="leakage inductance (eq 2)")
    Z0 = b.parameter("Z0", Z0, unit="m", doc="nominal gap")
    I0 = b.parameter("I0", I0, unit="A", doc="nominal coil current")
    g = b.parameter("g", g, unit="m/s^2", doc="gravitational acceleration")
    units = b.parameter("units", units, unit="1", doc="magnet units carrying the plate (m_z = m/units)")
    coils = b.parameter("coils", coils, unit="1", doc="coils in series on the amplifier (Fig. 5)")

    z_a = b.state("z_a", unit="m", doc="absolute plate displacement, up positive")
    v_a = b.state("v_a", unit="m/s", doc="absolute plate velocity")
    I_z = b.state("I_z", unit="A", doc="coil current")
    V = b.input("V", unit="V", doc="amplifier voltage across the series coils")
    w_f = b.disturbance("w_f", unit="m", doc="frame displacement")
    wdot_f = b.disturbance("wdot_f", unit="m/s", doc="frame velocity")

    m_z = m / units
    Z = Z0 - (z_a - w_f)                      # eqs (4), (11)
    Zdot = -(v_a - wdot_f)
    Zs = ca.SX.sym("Zs")                      # helper for derivatives in Z
    L_of = L_eff / Zs + L_lea                 # eq (2)
    dL_of = ca.jacobian(L_of, Zs)
    F_of = -ca.jacobian(0.5 * L_of * I_z**2, Zs)   # eq (3)
    k_F = F0 / (L_eff * I0**2 / (2 * Z0**2))  # calibration to the measured F0, eq (6)
    L = ca.substitute(L_of, Zs, Z)
    dL = ca.substitute(dL_of, Zs, Z)
    F = k_F * ca.substitute(F_of, Zs, Z)

    b.dynamics(
        z_a=v_a,
        v_a=(2 * F - m_z * g) / m_z,                          # eq (1) with gravity
        I_z=(V / coils - R * I_z - I_z * dL * Zdot) / L,      # eq (8), coils in series
    )
    b.output("z_a", z_a, unit="m", doc="absolute plate displacement (sensor + frame sensor)")
    b.signal("F_z", F, unit="N", doc="attractive force of one magnet (eq 3, calibrated)")
    b.signal("psi_z", L * I_z, unit="Wb", doc="flux linkage of one coil, L(Z) I")
    b.signal("gap", Z, unit="m", doc="gap between magnet and plate")
    b.operating_point(
        fixed={"z_a": 0.0, "v_a": 0.0},
        solve={"I_z": I0 * ca.sqrt(m_z * g / (2 * F0)), "V": coils * R * I_z},
    )
    return b.build()
