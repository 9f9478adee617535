"""First-order discrete-time plant of the strong-stability paper (seed 001, eq 41).

Source: seed ``001_64ba2ae94eaada24.txt`` (Yanou, Minami, Matsuno, *A
self-tuning controller using the strong stability rate*), section 5, eq (41):
y(t) = 0.8 z^-1 / (1 - 0.9 z^-1) u(t), i.e. y(t+1) = 0.9 y(t) + 0.8 u(t).
The state is the output itself; the sampling time is one sample (Ts = 1).
"""

from mpcgen import ModelBuilder


def make_model(a=0.9, b=0.8):
    m = ModelBuilder("first_order", time="discrete", Ts=1.0)
    a = m.parameter("a", a, unit="1", doc="pole: A(z^-1) = 1 - a z^-1")
    b = m.parameter("b", b, unit="1", doc="gain: B(z^-1) = b")
    x = m.state("x", doc="plant output")
    u = m.input("u", doc="control input")
    m.dynamics(x=a * x + b * u)
    m.output("y", x)
    m.operating_point(fixed={"u": 0.0}, solve={"x": 0.0})
    return m.build()
