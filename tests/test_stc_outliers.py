"""The self-tuning GPC survives outliers (issue 23): Python and the generated C, double and float.

Before: on its design plant y(t+1) = 0.9 y(t) + 0.8 u(t) with the set point 1, one measurement
y = 1e10 or 1e20 (float) ended at y = -1.76 or 0, y = 1e30 (double) at -2e-7 and the estimate was lost
for good, status OK throughout.  Now the estimator's robust update (:mod:`mpcgen.control.rls`) takes
such a sample as an outlier: the estimate and its covariance stay, and the controller keeps the
model's prediction as y(t) for its regressors and its law.  The numbers tested here are the
README's (section "Numeric faults in the generated C").
"""

import math
import subprocess

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cbuild import build_program
from conftest import ROOT, require_tool
from shipped import shipped_folder
from mpcgen.app.problem import build, load_problem
from mpcgen.compiled import CController
from mpcgen.control.base import FLOAT_LIMIT, c_status
from mpcgen.control.rls import (COVARIANCE_CAP, DEFAULT_OUTLIER_SCALE, DEFAULT_OUTLIER_THRESHOLD,
                                RecursiveLeastSquares)
from mpcgen.control.strong_stability import SelfTuningGPC
from mpcgen.errors import DimensionError, GPCDesignError, ProblemError
from mpcgen.reference import tolerance

OUTLIERS = (1e5, 1e10, 1e20, 1e30, 1e300, math.nan, math.inf)
PRECISIONS = ("double", "float")
#: An outlier at this sample or later leaves y within NEAR of the fresh loop's at every sample.
SETTLED = 10
NEAR = 1e-3
#: An outlier at any sample: y is back within BACK of the fresh loop's after RECOVERY samples.
RECOVERY = 34
BACK = 1e-2
PROBLEM = ROOT / "problems" / "first_order_stc.toml"


@pytest.fixture(scope="module", autouse=True)
def _cc():
    require_tool("cc")


@pytest.fixture(scope="module")
def folders():
    return {prec: shipped_folder("first_order_stc", prec) for prec in PRECISIONS}


@pytest.fixture(scope="module")
def controller():
    return build(load_problem(PROBLEM)).controller


def _as_precision(value, prec):
    if prec == "float":
        with np.errstate(over="ignore"):
            return float(np.float32(value))
    return float(value)


def _loop_c(c, value, t0, steps, r=1.0):
    """The C on its design plant with the measurement ``value`` at sample t0: y(t), u(t), statuses."""
    c.reset()
    x, ys, us, sts = 0.0, [], [], []
    for k in range(steps):
        u = float(c.step(np.array([value if k == t0 else x]), np.array([r]))[0])
        us.append(u)
        sts.append(c.status)
        x = 0.9 * x + 0.8 * u
        ys.append(x)
    return np.array(ys), np.array(us), sts


def _loop_py(ref, value, t0, steps, prec, r=1.0):
    """The same loop with the Python reference (fed what the C is fed; NaN/Inf is the C's ERR_INPUT:
    Python refuses the sample and the last input is held)."""
    x, u, ys, us, sts = 0.0, 0.0, [], [], []
    for k in range(steps):
        meas = _as_precision(value if k == t0 else x, prec)
        try:
            u = float(ref.step(meas, r)[0])
            sts.append(c_status(ref))
        except DimensionError:
            sts.append(1)
        us.append(u)
        x = 0.9 * x + 0.8 * u
        ys.append(x)
    return np.array(ys), np.array(us), sts


@pytest.mark.parametrize("prec", PRECISIONS)
@pytest.mark.parametrize("value", OUTLIERS)
def test_one_outlier_c_equals_python_and_the_loop_stays_the_fresh_one(folders, controller, prec, value):
    t0, steps = 40, 100
    c = CController(folders[prec])
    ref = controller.reference_copy()
    if prec == "float":
        ref.numeric_limit = FLOAT_LIMIT
    y_c, u_c, st_c = _loop_c(c, _as_precision(value, prec), t0, steps)
    theta_c = c.theta
    y_py, u_py, st_py = _loop_py(ref, value, t0, steps, prec)
    y_fresh, _, _ = _loop_c(c, 0.0, -1, steps)
    np.testing.assert_allclose(theta_c, c.theta, atol=1e-4)     # the adaptation goes on as if nothing happened
    np.testing.assert_allclose(theta_c, ref.theta, atol=1e-5)
    assert st_c == st_py
    refused = not math.isfinite(_as_precision(value, prec))
    assert st_c[t0] == (1 if refused else 0) and all(s == 0 for k, s in enumerate(st_c) if k != t0)
    tol = tolerance(None, prec) * max(1.0, float(np.max(np.abs(u_py))))
    assert np.max(np.abs(u_c - u_py)) <= tol
    assert np.max(np.abs(y_c - y_fresh)) <= NEAR
    assert abs(y_c[-1] - 1.0) < 1e-2
    assert ref.estimator.outliers == (0 if refused else 1)


@pytest.mark.parametrize("prec", PRECISIONS)
def test_recovery_from_an_outlier_at_any_sample(folders, prec):
    """The stated numbers: an outlier at sample t0 >= 10 keeps y within 1e-3 of the fresh loop's; one
    during the estimate's transient (t0 < 10, a lost sample of the identification) within 1e-2 after
    34 samples.  Measured at t0 = 1 .. 80 for 1e5 and the largest value of the precision."""
    c = CController(folders[prec])
    steps = 200
    y_fresh, _, _ = _loop_c(c, 0.0, -1, steps)
    worst_late, worst_back, worst_before = 0.0, 0.0, 0.0
    for value in (1e5, 1e30 if prec == "float" else 1e300):
        for t0 in range(1, 81):
            d = np.abs(_loop_c(c, value, t0, steps)[0] - y_fresh)
            worst_back = max(worst_back, float(np.max(d[t0 + RECOVERY:])))
            worst_before = max(worst_before, float(np.max(d[t0 + RECOVERY - 1:])))
            if t0 >= SETTLED:
                worst_late = max(worst_late, float(np.max(d)))
    assert worst_late <= 3e-4 and worst_back <= BACK
    assert worst_before > BACK       # 34 is the measured number, not a loose bound
    # the bounds are tight enough to mean something: an early outlier does move the loop
    assert np.max(np.abs(_loop_c(c, 1e5, 2, steps)[0] - y_fresh)) > 10 * NEAR


def _arx_loop(ctrl, A, B, value, t0, steps):
    """A y(t) = B u(t-1) (A monic, B = b0 + b1 z^-1 + ...), set point 1, measurement ``value`` at t0."""
    ctrl.reset()
    n, m = len(A) - 1, len(B) - 1
    yh, uh, ys = np.zeros(n), np.zeros(m + 1), np.zeros(steps)
    for k in range(steps):
        y = -float(np.dot(A[1:], yh)) + float(np.dot(B, uh))
        ys[k] = y
        u = float(ctrl.step(value if k == t0 else y, 1.0)[0])
        yh, uh = np.concatenate([[y], yh[:-1]]), np.concatenate([[u], uh[:-1]])
    return ys


@settings(max_examples=12, deadline=None)
@given(poles=st.lists(st.floats(-0.8, 0.9), min_size=1, max_size=2),
       b=st.lists(st.floats(0.2, 2.0), min_size=1, max_size=1), b1=st.floats(-0.1, 0.1),
       sign=st.sampled_from([-1.0, 1.0]), t0=st.integers(20, 60),
       value=st.sampled_from([1e5, -1e10, 1e20, -1e30, 1e300]))
def test_property_random_stable_plants_survive_one_outlier(poles, b, b1, sign, t0, value):
    """Random stable first- and second-order plants, nominal model 0.8 x the true one (as the shipped
    problem): one outlier at a random sample t0 >= 20 leaves y within 1e-3 max(1, max |y|) of the
    fresh loop's at every sample, and is counted once."""
    A = np.poly(poles)
    B = sign * np.array(b + ([b1] if len(poles) == 2 else []))
    ctrl = SelfTuningGPC(np.concatenate([[1.0], 0.8 * A[1:]]), 0.8 * B)
    steps = t0 + 80
    fresh = _arx_loop(ctrl, A, B, 0.0, -1, steps)
    hit = _arx_loop(ctrl, A, B, value, t0, steps)
    assert ctrl.estimator.outliers == 1
    assert np.max(np.abs(hit - fresh)) <= NEAR * max(1.0, float(np.max(np.abs(fresh))))


@pytest.mark.parametrize("prec, big", [("double", 1.7e308), ("float", 3.4e38)])
def test_the_overflow_reset_keeps_a_cut_feedback_path_cut(folders, controller, prec, big):
    """Before: NAME_reset on an overflow set the C's feedback flag to 1, so a cut loop was closed again
    (Python's cut is step's argument and stayed).  The flag is set once here and never again."""
    c = CController(folders[prec])
    ref = controller.reference_copy()
    if prec == "float":
        ref.numeric_limit = FLOAT_LIMIT
    c._set_feedback(c._ws, 0)
    c._set_feedback = lambda ws, on: None          # step must not touch the flag from here on
    x_c = x_py = 0.0
    statuses = []
    for k in range(60):
        r = {20: big, 21: -big}.get(k, 1.0)
        u_c = float(c.step(np.array([x_c]), np.array([r]))[0])
        u_py = float(ref.step(_as_precision(x_py, prec), r, feedback=False)[0])
        st_py = c_status(ref)
        if prec == "float" and c.status == 5 and st_py != 5:
            ref.reset()        # a float sum overflowed where the double reference did not (reference.py)
            u_py, st_py = 0.0, 5
        statuses.append((c.status, st_py))
        assert abs(u_c - u_py) <= tolerance(None, prec) * max(1.0, abs(u_py)), f"sample {k}"
        x_c, x_py = 0.9 * x_c + 0.8 * u_c, 0.9 * x_py + 0.8 * u_py
    assert all(a == b for a, b in statuses) and 5 in [a for a, _ in statuses[20:22]]
    assert all(a == 0 for a, _ in statuses[22:])


_TRAP_MAIN = r"""
#define _GNU_SOURCE
#include <fenv.h>
#include <float.h>
#include <math.h>
#include <stdio.h>
#include "first_order_stc.h"

static unsigned long long rng = 88172645463325252ULL;
static unsigned long long next_u64(void)
{
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return rng;
}

int main(void)
{
    static const first_order_stc_real hostile[] = {
        (first_order_stc_real)NAN, (first_order_stc_real)INFINITY, -(first_order_stc_real)INFINITY,
        BIG, -BIG, (first_order_stc_real)1e30, (first_order_stc_real)-1e30, (first_order_stc_real)1e20,
        (first_order_stc_real)1e10, (first_order_stc_real)1e5, (first_order_stc_real)-1e5, TINY,
        (first_order_stc_real)0.0, (first_order_stc_real)-7.5};
    const int nh = (int)(sizeof hostile / sizeof hostile[0]);
    first_order_stc_workspace ws;
    first_order_stc_real meas, r, u;
    double x = 0.0;
    long k, counts[8] = {0};
    feenableexcept(FE_DIVBYZERO | FE_INVALID | FE_OVERFLOW);
    first_order_stc_init(&ws);
    for (k = 0; k < 200000; ++k) {
        unsigned long long v = next_u64();
        int status;
        meas = (v % 100) < 30 ? hostile[(v >> 8) % (unsigned long long)nh] : (first_order_stc_real)x;
        r = (v >> 20) % 100 == 0 ? hostile[(v >> 28) % 3] : (first_order_stc_real)(((k / 100) % 2) ? 1.0 : -1.0);
        if ((v >> 36) % 50 == 0) {
            first_order_stc_set_feedback(&ws, (int)((v >> 44) % 2));
        }
        if ((v >> 48) % 2000 == 0) {
            first_order_stc_reset(&ws, 0);
        }
        status = (int)first_order_stc_step(&ws, &meas, &r, &u);
        counts[status & 7]++;
        x = 0.9 * x + 0.8 * (double)u;
        if (!(fabs(x) < 1e6)) {
            x = 0.0;
        }
    }
    printf("%ld %ld %ld %d\n", counts[0], counts[1], counts[5], ws.outliers);
    return 0;
}
"""


@pytest.mark.parametrize("prec", PRECISIONS)
def test_no_floating_point_trap_under_hostile_input(folders, prec, tmp_path):
    """Built with feenableexcept(FE_DIVBYZERO | FE_INVALID | FE_OVERFLOW) (x86-64 glibc): 200,000
    samples of which 30 % are NaN, +-Inf, +-the largest finite value, 1e30, 1e20, 1e10, +-1e5, a
    denormal or 0 (set points 1 % NaN/+-Inf, the feedback toggled and the workspace reset at random):
    no SIGFPE (before: the input check's v - v raised FE_INVALID on Inf, and the RLS step could divide
    by a vanishing 1 + psi' Gamma psi)."""
    big, tiny = ("DBL_MAX", "4.9e-324") if prec == "double" else ("FLT_MAX", "1.4e-45f")
    src = tmp_path / "trap.c"
    src.write_text(_TRAP_MAIN.replace("BIG", big).replace("TINY", tiny))
    exe = build_program(folders[prec], [src], tmp_path / "trap", ["-O1", "-Wall", "-Wextra", "-Werror"])
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, f"exit {run.returncode} (SIGFPE is -8): {run.stderr}"
    ok, refused, numeric, outliers = (int(v) for v in run.stdout.split())
    assert ok > 100000 and refused > 10000 and outliers > 0


def test_a_lasting_offset_is_taken_after_the_documented_number_of_samples():
    """The rls module: from the second outlier in a row the bound grows (by 1.35 per sample once
    s >= s_min), so a lasting offset of 100 on a converged noise-free estimate is taken after 21
    samples; an outlier every other sample never raises it."""
    est = RecursiveLeastSquares([0.5], Gamma0=10.0, outlier_threshold=DEFAULT_OUTLIER_THRESHOLD)
    rng = np.random.default_rng(0)
    for _ in range(200):
        psi = rng.standard_normal(1)
        est.update(psi, 0.5 * psi[0])
    scale = est.scale
    for k in range(200):                 # every other sample an outlier: the scale does not grow
        psi = rng.standard_normal(1)
        est.update(psi, 0.5 * psi[0] + (1e6 if k % 2 == 0 else 0.0))
    assert est.scale <= scale and est.outliers == 100
    taken = None
    for k in range(60):
        psi = np.array([0.01])
        est.update(psi, 0.5 * psi[0] + 100.0)
        if est.outlier_run == 0:
            taken = k + 1
            break
    assert taken == 21


def test_the_covariance_is_reset_when_it_winds_up_or_loses_positive_definiteness():
    """Forgetting without excitation: Γ grows as ρ^-t until its trace passes COVARIANCE_CAP trace Γ(0),
    then it is Γ(0) again; an indefinite Γ (ψᵀΓψ < 0, where 1 + ψᵀΓψ could vanish) is reset before it
    is used."""
    est = RecursiveLeastSquares([0.0, 0.0], Gamma0=1.0, forgetting=0.9, outlier_threshold=8.0)
    traces = []
    for _ in range(200):
        est.update([0.0, 0.0], 0.0)
        traces.append(np.trace(est.Gamma))
    assert max(traces) <= COVARIANCE_CAP * 2.0 and est.covariance_resets >= 2
    est = RecursiveLeastSquares([0.0, 0.0], Gamma0=1.0)
    est.Gamma = np.array([[1.0, 0.0], [0.0, -1.0]])
    est.update([0.0, 1.0], 1.0)             # ψᵀΓψ = -1: 1 + ψᵀΓψ = 0 without the reset
    assert est.covariance_resets == 1 and np.all(np.isfinite(est.theta))
    np.testing.assert_allclose(est.theta, [0.0, 0.5])
    assert np.linalg.eigvalsh(est.Gamma).min() > 0


def test_the_default_settings_of_a_problem_are_the_estimators(tmp_path):
    c = build(load_problem(PROBLEM)).controller
    assert (c.estimator.outlier_threshold, c.estimator.outlier_scale) == (DEFAULT_OUTLIER_THRESHOLD,
                                                                         DEFAULT_OUTLIER_SCALE)
    text = PROBLEM.read_text().replace('path = "../models/', f'path = "{ROOT}/models/')
    f = tmp_path / "p.toml"
    f.write_text(text.replace("Gamma0 = 10.0", "Gamma0 = 10.0\noutlier_threshold = 4.0\noutlier_scale = 0.5"))
    c = build(load_problem(f)).controller
    assert (c.estimator.outlier_threshold, c.estimator.outlier_scale) == (4.0, 0.5)


@pytest.mark.parametrize("line, field", [
    ("outlier_threshold = 1.0", "outlier_threshold"), ("outlier_threshold = 0.5", "outlier_threshold"),
    ("outlier_threshold = nan", "outlier_threshold"), ("outlier_threshold = inf", "outlier_threshold"),
    ("outlier_scale = 0.0", "outlier_scale"),
    ("outlier_scale = -1.0", "outlier_scale"), ("outlier_scale = inf", "outlier_scale"),
])
def test_bad_outlier_settings_are_one_line(tmp_path, line, field):
    text = PROBLEM.read_text().replace('path = "../models/', f'path = "{ROOT}/models/')
    f = tmp_path / "p.toml"
    f.write_text(text.replace("Gamma0 = 10.0", f"Gamma0 = 10.0\n{line}"))
    with pytest.raises(ProblemError) as info:
        build(load_problem(f))
    msg = str(info.value)
    assert "\n" not in msg and f"controller.{field}" in msg and str(f) in msg


@pytest.mark.parametrize("kwargs, msg", [
    (dict(outlier_threshold=1.0), r"outlier_threshold must be a finite number > 1, got 1.0"),
    (dict(outlier_threshold=float("nan")), r"outlier_threshold must be a finite number > 1, got nan"),
    (dict(outlier_threshold=True), r"outlier_threshold must be a finite number > 1, got True"),
    (dict(outlier_threshold=None), r"outlier_threshold must be a finite number > 1, got None"),
    (dict(outlier_scale=0.0), r"outlier_scale must be a finite number > 0, got 0.0"),
    (dict(outlier_scale="big"), r"outlier_scale must be a finite number > 0, got 'big'"),
])
def test_bad_outlier_arguments_in_python(kwargs, msg):
    with pytest.raises(GPCDesignError, match=msg):
        SelfTuningGPC([1.0, -0.72], [0.64], **kwargs)
