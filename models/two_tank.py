"""Two cascaded water tanks (seed 000, section 3.2, eqs 42-43).

Source: seed ``000_29b17a48cc7c29d8.txt`` (Kobayashi, Naganawa, Aida, Obinata
1999, *Design of Optimal Generalized Predictive Control System*), Fig. 2 and
eqs (42)-(43).  Levels are in volts of the differential-pressure sensors
(1 V = 3 cm); x1 = y is the lower tank, x2 the upper tank, u the pump flow
command (V).  The lower tank has a cross-section of 144 cm^2 and a time
constant of 64 s, the upper one 85 cm^2 and 47 s.

``make_model`` is the linear plant with exactly the printed matrices
A = [[-0.0156, 0.0128], [0, -0.0213]], B = [0, 0.0531]^T, C = [1, 0]
(``Ts`` = 2 s is applied by discretisation, as in the paper).

``make_torricelli_model`` (load it as ``models/two_tank.py:make_torricelli_model``)
is a nonlinear variant: each tank drains through an orifice (Torricelli,
outflow k sqrt(h)), with outflow coefficients chosen so that the
linearisation at the operating level h1_op has the measured time constants
64 s and 47 s.  Its coupling entry is then (A2/A1)/tau2 = 0.01256 1/s, where
the paper prints 0.0128 (2 % apart: the printed matrix is not derived from the
printed cross-sections); its diagonal, -1/64 = -0.015625 and -1/47 = -0.02128,
rounds to the printed -0.0156 and -0.0213.
"""

import casadi as ca

from mpcgen import ModelBuilder


def make_model(a11=-0.0156, a12=0.0128, a22=-0.0213, b2=0.0531):
    b = ModelBuilder("two_tank", time="continuous")
    a11 = b.parameter("a11", a11, unit="1/s", doc="eq (42) A[0,0]")
    a12 = b.parameter("a12", a12, unit="1/s", doc="eq (42) A[0,1]")
    a22 = b.parameter("a22", a22, unit="1/s", doc="eq (42) A[1,1]")
    b2 = b.parameter("b2", b2, unit="1/s", doc="eq (42) B[1]")
    x1 = b.state("x1", unit="V", doc="lower tank level (1 V = 3 cm)")
    x2 = b.state("x2", unit="V", doc="upper tank level (1 V = 3 cm)")
    u = b.input("u", unit="V", doc="pump flow command")
    b.dynamics(x1=a11 * x1 + a12 * x2, x2=a22 * x2 + b2 * u)
    b.output("y", x1, unit="V", doc="lower tank level, eq (43)")
    b.operating_point(fixed={"u": 0.0}, solve={"x1": 0.0, "x2": 0.0})
    return b.build()


def make_torricelli_model(A1=144.0, A2=85.0, tau1=64.0, tau2=47.0, h1_op=5.0, b2=0.0531):
    b = ModelBuilder("two_tank_torricelli", time="continuous")
    A1 = b.parameter("A1", A1, unit="cm^2", doc="lower tank cross-section")
    A2 = b.parameter("A2", A2, unit="cm^2", doc="upper tank cross-section")
    tau1 = b.parameter("tau1", tau1, unit="s", doc="lower tank time constant at the operating level")
    tau2 = b.parameter("tau2", tau2, unit="s", doc="upper tank time constant at the operating level")
    h1_op = b.parameter("h1_op", h1_op, unit="V", doc="operating level of the lower tank")
    b2 = b.parameter("b2", b2, unit="1/s", doc="pump gain: upper level rate per volt of u")
    x1 = b.state("x1", unit="V", doc="lower tank level")
    x2 = b.state("x2", unit="V", doc="upper tank level")
    u = b.input("u", unit="V", doc="pump flow command")
    h2_op = h1_op * (A1 / tau1) / (A2 / tau2)      # flow balance at the operating point
    k1 = 2 * A1 * ca.sqrt(h1_op) / tau1            # so that d(q1)/dh1 / A1 = 1/tau1
    k2 = 2 * A2 * ca.sqrt(h2_op) / tau2
    q1 = k1 * ca.sqrt(ca.fmax(x1, 0))
    q2 = k2 * ca.sqrt(ca.fmax(x2, 0))
    b.dynamics(x1=(q2 - q1) / A1, x2=b2 * u - q2 / A2)
    b.output("y", x1, unit="V", doc="lower tank level")
    b.operating_point(fixed={"x1": h1_op}, solve={"x2": h2_op, "u": 2 * h2_op / (tau2 * b2)})
    return b.build()
