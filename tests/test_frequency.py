"""Seed 000 Fig. 5: input sensitivity and noise-to-input gains of the tank loops."""

import numpy as np
import pytest

import mpcgen
from mpcgen.control import ClarkeGPC, OptimalGPC
from mpcgen.control.frequency import (gain_characteristics, input_sensitivity, ogpc_feedback_controller,
                                      rst_feedback_controller)

W = np.logspace(-3, np.log10(np.pi / 2), 200)   # up to the Nyquist frequency pi/Ts, Ts = 2 s


def test_lti_controller_equals_step(tank):
    """The controller built for the frequency analysis is exactly OptimalGPC.step with r = 0."""
    g = OptimalGPC(tank, 30, 0.1, xi=0.5, observer="kalman")
    Kc = ogpc_feedback_controller(g)
    x, xc = np.zeros(2), np.zeros(Kc.nx)
    g.reset()
    rng = np.random.default_rng(0)
    for k in range(200):
        y = tank.C @ x + 0.1 * rng.standard_normal(1)
        u1 = g.step(y, 0.0)
        u2 = Kc.C @ xc + Kc.D @ y
        xc = Kc.A @ xc + Kc.B @ y
        assert np.allclose(u1, u2, atol=1e-12)
        x = tank.A @ x + tank.B @ (u1 + 0.5)


def test_xi_trade_off_fig5(tank):
    """Smaller xi: lower |S_i| at low frequency (a), higher |T_nu| at high frequency (b)."""
    gains = {xi: gain_characteristics(tank, ogpc_feedback_controller(
        OptimalGPC(tank, 30, 0.1, xi=xi, observer="kalman")), W) for xi in (0.0, 0.5, 0.9)}
    low = {xi: g["input_sensitivity_db"][0] for xi, g in gains.items()}
    high = {xi: g["noise_to_input_db"][-1] for xi, g in gains.items()}
    assert low[0.0] < low[0.5] < low[0.9] < -40
    assert high[0.0] > high[0.5] > high[0.9]


def test_clarke_noise_gain_is_higher_fig5(tank):
    """Clarke's GPC (lambda_c = 25) passes more high-frequency noise to u than xi = 0.9 (section 3.2)."""
    pol = ClarkeGPC.from_lti(tank, 1, 30, 30, 25.0).controller_polynomials()
    clarke = gain_characteristics(tank, rst_feedback_controller(pol.R, pol.S, 2.0), W)
    ogpc = gain_characteristics(tank, ogpc_feedback_controller(
        OptimalGPC(tank, 30, 0.1, xi=0.9, observer="kalman")), W)
    assert clarke["noise_to_input_db"][-1] > ogpc["noise_to_input_db"][-1] + 10


def test_integral_action_means_zero_input_sensitivity_at_dc(tank):
    g = OptimalGPC(tank, 30, 0.1, xi=0.5, observer="kalman")
    Si = input_sensitivity(tank, ogpc_feedback_controller(g), [1e-7])
    assert abs(Si[0, 0, 0]) < 1e-4


def test_needs_an_observer(tank):
    with pytest.raises(mpcgen.LTIError, match="needs the Kalman predictor"):
        ogpc_feedback_controller(OptimalGPC(tank, 30, 0.1, xi=0.5))


def test_fig5_and_pole_loci_plots(tank, tmp_path):
    from mpcgen.control import pole_loci
    from mpcgen.app.plots import plot_gain_characteristics, plot_pole_loci

    curves = {f"xi = {xi}": gain_characteristics(tank, ogpc_feedback_controller(
        OptimalGPC(tank, 30, 0.1, xi=xi, observer="kalman")), W) for xi in (0.0, 0.5, 0.9)}
    pol = ClarkeGPC.from_lti(tank, 1, 30, 30, 25.0).controller_polynomials()
    curves["Clarke"] = gain_characteristics(tank, rst_feedback_controller(pol.R, pol.S, 2.0), W)
    path = tmp_path / "fig5.png"
    plot_gain_characteristics(curves, 2.0, path)
    assert path.read_bytes()[:4] == b"\x89PNG" and path.stat().st_size > 10_000
    lams = np.logspace(-6, 4, 40)
    path2 = tmp_path / "loci.png"
    plot_pole_loci(lams, pole_loci(tank, 30, lams), tank.zeros(), tank.poles(), path2)
    assert path2.read_bytes()[:4] == b"\x89PNG"


def test_frequency_response_equals_the_resolvent_and_scipy(tank, models_dir):
    """python-control's evaluation gives C (zI - A)^-1 B + D to 1e-12, in the order of the frequencies given."""
    import scipy.signal as ssig
    from mpcgen.control.frequency import frequency_response

    Kc = ogpc_feedback_controller(OptimalGPC(tank, 30, 0.1, xi=0.5, observer="kalman"))
    w = W[::-1].copy()                                         # a descending grid stays in its order
    for sys in (tank, Kc):
        G = frequency_response(sys, w)
        ref = np.array([sys.C @ np.linalg.solve(np.exp(1j * x * sys.Ts) * np.eye(sys.nx) - sys.A, sys.B) + sys.D
                        for x in w])
        assert G.shape == (w.size, sys.ny, sys.nu)
        assert np.max(np.abs(G - ref) / np.abs(ref)) < 1e-12
        _, h = ssig.dfreqresp(sys.to_scipy(), w * sys.Ts)          # scipy goes through the polynomials:
        assert np.max(np.abs(G[:, 0, 0] - h)) < 1e-12 * np.max(np.abs(h))   # exact to the largest gain
    qt = mpcgen.load_model(models_dir / "quadruple_tank.py").linearize().discretize(1.0)   # MIMO: (w, 2, 2)
    G = frequency_response(qt, [0.01, 0.1])
    ref = qt.C @ np.linalg.solve(np.exp(0.1j) * np.eye(qt.nx) - qt.A, qt.B) + qt.D
    assert G.shape == (2, 2, 2) and np.max(np.abs(G[1] - ref)) < 1e-12 * np.max(np.abs(ref))


def test_frequency_response_refuses_a_continuous_system(models_dir):
    from mpcgen.control.frequency import frequency_response

    cont = mpcgen.load_model(models_dir / "two_tank.py").linearize()
    with pytest.raises(mpcgen.LTIError, match="^frequency_response takes a sampled system .*discretize it first$"):
        frequency_response(cont, W)
