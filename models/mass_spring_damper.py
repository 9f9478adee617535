"""Spring-mass-damper (textbook of seed 002, examples 1.1 and 1.5, Fig. 1.1).

Source: seed ``002_24933dd0bdb5b497.txt`` (Kosaka 2015), section 1.1.
Example 1.5: u = m y'' + c y' + k y (eq of example 1.5); states y and its
rate.  Example 1.1 is the case m = 0, the spring-damper u = c y' + k y
(eq 1.4), whose state-space form is (A, B, C, D) = (-k/c, 1/c, 1, 0)
(eqs 1.5-1.8); with ``m=0`` this file builds that one-state model.

The book gives no numbers; the defaults m = 1 kg, c = 0.4 N s/m, k = 4 N/m
are illustrative (natural frequency 2 rad/s, damping ratio 0.1).
"""

from mpcgen import ModelBuilder


def make_model(m=1.0, c=0.4, k=4.0):
    b = ModelBuilder("mass_spring_damper", time="continuous")
    mv = m
    m = b.parameter("m", m, unit="kg", doc="mass (0 gives the spring-damper of example 1.1)")
    c = b.parameter("c", c, unit="N s/m", doc="viscous friction coefficient")
    k = b.parameter("k", k, unit="N/m", doc="spring constant")
    y = b.state("y", unit="m", doc="displacement")
    u = b.input("u", unit="N", doc="external force")
    if mv == 0:
        b.dynamics(y=(u - k * y) / c)                    # eq (1.6)
        b.operating_point(fixed={"u": 0.0}, solve={"y": 0.0})
    else:
        v = b.state("v", unit="m/s", doc="velocity")
        b.dynamics(y=v, v=(u - c * v - k * y) / m)       # example 1.5
        b.operating_point(fixed={"u": 0.0}, solve={"y": 0.0, "v": 0.0})
    b.output("y", y, unit="m")
    return b.build()
