"""The Wood-Berry binary distillation column: a 2 x 2 plant with a dead time on every pair.

Source: R. K. Wood and M. W. Berry, "Terminal composition control of a binary
distillation column", Chemical Engineering Science 28(9), 1707-1717, 1973: the
methanol-water pilot column's transfer matrix identified from step tests,
time in minutes,

    [xD]   [ 12.8 e^-s  / (16.7 s + 1)   -18.9 e^-3s / (21.0 s + 1) ] [R]
    [xB] = [  6.6 e^-7s / (10.9 s + 1)   -19.4 e^-3s / (14.4 s + 1) ] [S]

xD and xB are the overhead and bottom methanol compositions (mol %), R and S
the reflux and steam flow rates (lb/min), all deviations from the steady
state (the operating point is zero).  Each element G_ij = K_ij e^(-theta_ij s)
/ (tau_ij s + 1) is one state x_ij, driven by its input delayed by its own dead
time (ModelBuilder.delay):

    tau_ij dx_ij/dt = -x_ij + K_ij u_j(t - theta_ij),   xD = x11 + x12,   xB = x21 + x22.

Sampled with Ts = 1 min the dead times are exact shift registers of the past
inputs (mpcgen.plant.delay): R is needed 1 and 7 samples late, S 3 samples
late, so the discrete model has 4 + 7 + 3 = 14 states and the smallest delay of
the prediction is d = 2 samples (one of dead time, one of the hold).  The
feed-flow disturbance of the paper (dead times 8.1 and 3.4 min) is left out:
those are not whole minutes.
"""

from mpcgen import ModelBuilder


def make_model(K11=12.8, K12=-18.9, K21=6.6, K22=-19.4, tau11=16.7, tau12=21.0, tau21=10.9, tau22=14.4,
               theta11=1.0, theta12=3.0, theta21=7.0, theta22=3.0):
    b = ModelBuilder("wood_berry", time="continuous", time_unit="min")
    K = {"11": b.parameter("K11", K11, unit="mol%/(lb/min)", doc="gain R -> xD"),
         "12": b.parameter("K12", K12, unit="mol%/(lb/min)", doc="gain S -> xD"),
         "21": b.parameter("K21", K21, unit="mol%/(lb/min)", doc="gain R -> xB"),
         "22": b.parameter("K22", K22, unit="mol%/(lb/min)", doc="gain S -> xB")}
    tau = {"11": b.parameter("tau11", tau11, unit="min", doc="time constant R -> xD"),
           "12": b.parameter("tau12", tau12, unit="min", doc="time constant S -> xD"),
           "21": b.parameter("tau21", tau21, unit="min", doc="time constant R -> xB"),
           "22": b.parameter("tau22", tau22, unit="min", doc="time constant S -> xB")}
    theta = {"11": theta11, "12": theta12, "21": theta21, "22": theta22}
    x = {ij: b.state(f"x{ij}", unit="mol%", doc=f"output of element G{ij}") for ij in ("11", "12", "21", "22")}
    R = b.input("R", unit="lb/min", doc="reflux flow rate (deviation)")
    S = b.input("S", unit="lb/min", doc="steam flow rate (deviation)")
    late = {ij: b.delay(R if ij[1] == "1" else S, theta[ij], name=f"{'R' if ij[1] == '1' else 'S'}_late{ij}")
            for ij in ("11", "12", "21", "22")}
    b.dynamics(**{f"x{ij}": (-x[ij] + K[ij] * late[ij]) / tau[ij] for ij in x})
    b.output("xD", x["11"] + x["12"], unit="mol%", doc="overhead methanol composition (deviation)")
    b.output("xB", x["21"] + x["22"], unit="mol%", doc="bottom methanol composition (deviation)")
    b.operating_point(fixed={"R": 0.0, "S": 0.0}, solve={f"x{ij}": 0.0 for ij in x})
    return b.build()
