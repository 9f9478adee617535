"""Permanent-magnet DC motor: armature circuit and rotor.

Source: the textbook of seed ``002_24933dd0bdb5b497.txt`` (Kosaka 2015),
chapter 5.1 "DC motor modelling" (its contents list; the chapter's text is not
in the seed).  The model is the standard one:

    L di/dt = V - R i - Ke omega        (armature circuit)
    J domega/dt = Kt i - b omega - tau_L (rotor)
    dtheta/dt = omega

Parameters are typical of a small 12 V brushed motor with a light load (not
from the book, which is not in the seed): R = 2 Ohm, L = 1 mH, Kt = Ke =
0.05 N m/A, J = 2e-5 kg m^2, b = 1e-5 N m s.  The electrical time constant
L/R is 0.5 ms, the mechanical one J R/(Kt Ke) about 16 ms.  The load torque
tau_L is a disturbance.
"""

from mpcgen import ModelBuilder


def make_model(R=2.0, L=1.0e-3, Kt=0.05, Ke=0.05, J=2.0e-5, b=1.0e-5):
    m = ModelBuilder("dc_motor", time="continuous")
    R = m.parameter("R", R, unit="Ohm", doc="armature resistance")
    L = m.parameter("L", L, unit="H", doc="armature inductance")
    Kt = m.parameter("Kt", Kt, unit="N m/A", doc="torque constant")
    Ke = m.parameter("Ke", Ke, unit="V s/rad", doc="back-EMF constant")
    J = m.parameter("J", J, unit="kg m^2", doc="rotor and load inertia")
    b = m.parameter("b", b, unit="N m s/rad", doc="viscous friction")
    theta = m.state("theta", unit="rad", doc="shaft angle")
    omega = m.state("omega", unit="rad/s", doc="shaft speed")
    i = m.state("i", unit="A", doc="armature current")
    V = m.input("V", unit="V", doc="armature voltage")
    tau_L = m.disturbance("tau_L", unit="N m", doc="load torque")
    m.dynamics(theta=omega, omega=(Kt * i - b * omega - tau_L) / J, i=(V - R * i - Ke * omega) / L)
    m.output("theta", theta, unit="rad")
    m.output("omega", omega, unit="rad/s")
    # The angle is free at rest, so it is fixed; the speed and current follow from V.
    m.operating_point(fixed={"theta": 0.0, "V": 0.0}, solve={"omega": 0.0, "i": 0.0})
    return m.build()
