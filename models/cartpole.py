"""Inverted pendulum on a cart (the cart-pole): one force, the cart position and the angle measured.

Source: the equations of a uniform pole hinged on a cart without friction, as
derived by Florian 2007 (*Correct equations for the dynamics of the cart-pole
system*, eqs 23-24 with the friction terms zero), the model of the cart-pole
benchmark of Barto, Sutton and Anderson 1983, whose parameters are the defaults:
cart M = 1.0 kg, pole m = 0.1 kg, half-length l = 0.5 m (the pole's centre of
mass; a uniform rod, inertia m l^2 / 3 about it), g = 9.8 m/s^2, force limited
to +-10 N in that benchmark.  The angle is measured from the upright, positive
in the sense a negative force tips the pole (Florian's convention):

    theta'' = (g sin(theta) + cos(theta) (-F - m l omega^2 sin(theta)) / (M + m))
              / (l (4/3 - m cos(theta)^2 / (M + m))),
    x''     = (F + m l (omega^2 sin(theta) - theta'' cos(theta))) / (M + m).

States: cart position x_cart (m), its velocity v_cart (m/s), the pole angle
theta (rad, 0 upright) and its rate omega (rad/s).  Input: the force F on the
cart (N).  Outputs: x_cart and theta, both measured.  Linearised at the upright
rest (the default operating point, any cart position) the plant has a double
integrator in the cart position and an unstable pole at
sqrt(g (M + m) / (l (4/3 (M + m) - m))) = 3.97 rad/s with the defaults: one force
cannot hold both outputs on arbitrary set points, so a controller tracks the
cart position and only measures the angle (``[controller] track = ["x_cart"]``).
"""

import casadi as ca

from mpcgen import ModelBuilder


def make_model(M=1.0, m=0.1, l=0.5, g=9.8):
    b = ModelBuilder("cartpole", time="continuous")
    M = b.parameter("M", M, unit="kg", doc="mass of the cart")
    m = b.parameter("m", m, unit="kg", doc="mass of the pole (a uniform rod)")
    l = b.parameter("l", l, unit="m", doc="half-length of the pole: hinge to its centre of mass")
    g = b.parameter("g", g, unit="m/s^2", doc="gravitational acceleration")

    x = b.state("x_cart", unit="m", doc="cart position")
    v = b.state("v_cart", unit="m/s", doc="cart velocity")
    th = b.state("theta", unit="rad", doc="pole angle from the upright")
    om = b.state("omega", unit="rad/s", doc="pole angular rate")
    F = b.input("F", unit="N", doc="horizontal force on the cart")

    total = M + m
    s, c = ca.sin(th), ca.cos(th)
    th_dd = (g * s + c * (-F - m * l * om**2 * s) / total) / (l * (4.0 / 3.0 - m * c**2 / total))
    x_dd = (F + m * l * (om**2 * s - th_dd * c)) / total
    b.dynamics(x_cart=v, v_cart=x_dd, theta=om, omega=th_dd)
    b.output("x_cart", x, unit="m", doc="cart position (encoder)")
    b.output("theta", th, unit="rad", doc="pole angle (encoder), measured only")
    b.operating_point(fixed={"x_cart": 0.0, "v_cart": 0.0, "theta": 0.0, "omega": 0.0}, solve={"F": 0.0})
    return b.build()
