"""The speed and size targets of the benchmark, checked against one run's rows.

On this machine, gcc -O2, double, exact to 1e-9, for the tank problem of seed
000 (``tank_ogpc_constrained``) and the maglev MPC (``maglev_mpc``):

* warm-started closed loop: <= 1 us and <= 3,000 instructions per solve;
* cold: <= 10 us per solve, at least 2x faster than DAQP's own timer and at
  least 50x faster than OSQP's generated code at eps 1e-5, in the same run;
* exact: max |z - z_ref| <= 1e-9;
* scaling N = 100, m = 2 (200 variables): warm <= 15 us;
* worst case (issue 13), on every bench problem, warm and cold: the maximum
  instructions per solve <= 3x the floor's maximum and <= 1/5 of DAQP's own
  C's maximum (1/10 on ``random_m2_n100_tight``);
* float build of the tank controller on the Cortex-M4F: <= 8 KiB flash and
  <= 2 KiB RAM;
* start-up: ``mpcgen --help`` <= 0.5 s and ``import mpcgen`` <= 1 s (the
  maximum over fresh interpreters).

Times are medians over the sequence; the worst-case targets are on the maximum.  Each :class:`Target` is met, missed
(with the factor by which) or not measured (with the reason).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Target", "evaluate_targets", "worst_case_targets", "exactness_failures", "TARGET_PROBLEMS"]

TARGET_PROBLEMS = ("tank_ogpc_constrained", "maglev_mpc")
_REF = ("mpcgen", "double", "gcc -O2")


@dataclass
class Target:
    """One target and how the run did.

    Attributes
    ----------
    problem : str
    what : str
        The target in words.
    limit : float
    value : float or None
    unit : str
    kind : str
        ``"max"`` (value <= limit) or ``"min"`` (value >= limit).
    met : bool or None
        None when not measured.
    reason : str
        Why it was not measured.
    note : str
        Context for a miss (e.g. what the floor alone costs).
    """

    problem: str
    what: str
    limit: float
    value: float = None
    unit: str = ""
    kind: str = "max"
    met: bool = None
    reason: str = ""
    note: str = ""

    @property
    def margin(self):
        """limit / value for a maximum, value / limit for a minimum (> 1: met with room)."""
        if self.value is None or self.value <= 0:
            return None
        return self.limit / self.value if self.kind == "max" else self.value / self.limit

    @property
    def verdict(self):
        """``met by 2.1x``, ``missed by 3.4x`` or ``not measured: ...``."""
        if self.met is None:
            return f"not measured: {self.reason}"
        m = self.margin
        if m is None:
            return "met" if self.met else "missed"
        return f"met ({m:.3g}x margin)" if self.met else f"missed by {1 / m:.3g}x"

    def as_dict(self):
        """Plain values for JSON."""
        return {"problem": self.problem, "what": self.what, "limit": self.limit, "value": self.value,
                "unit": self.unit, "kind": self.kind, "met": self.met, "margin": self.margin,
                "verdict": self.verdict, "reason": self.reason, "note": self.note}


def _check(problem, what, limit, value, unit, kind="max", reason=""):
    if value is None:
        return Target(problem, what, limit, None, unit, kind, None, reason or "no value")
    met = value <= limit if kind == "max" else value >= limit
    return Target(problem, what, limit, float(value), unit, kind, bool(met))


def _find(rows, solver, setting, build):
    for r in rows:
        if r.solver == solver and r.setting == setting and r.build == build:
            return r
    return None


def _why(row, what="row"):
    if row is None:
        return f"no {what}"
    if not row.available:
        return f"{row.solver} {row.setting} {row.build}: {row.reason}"
    return f"{row.solver} {row.setting} {row.build}: not measured"


def _get(row, mode, attr):
    res = None if row is None or not row.available else row.mode(mode)
    stat = None if res is None else getattr(res, attr)
    return None if stat is None else stat.median


def _problem_targets(p):
    out = []
    name = p.name
    me = _find(p.rows, *_REF)
    why = _why(me, "mpcgen double gcc -O2 row")
    warm_t = _get(me, "warm", "time")
    cold_t = _get(me, "cold", "time")
    floor = _find(p.rows, "floor", "double", "gcc -O2")
    t = _check(name, "warm: median time per solve <= 1 us", 1e-6, warm_t, "s", reason=why)
    floor_t = _get(floor, "warm", "time")
    if t.met is False and floor_t is not None:
        t.note = f"the floor (z = K p + k, a {p.sequence.get('nz')} x {p.sequence.get('np')} product) " \
                 f"alone takes {floor_t * 1e6:.3g} us"
    out.append(t)
    warm_ir = _get(me, "warm", "instructions")
    t = _check(name, "warm: instructions per solve <= 3,000 (callgrind, median)", 3000, warm_ir, "instr",
               reason=why if warm_t is None else "callgrind did not run")
    floor_ir = _get(floor, "warm", "instructions")
    if t.met is False and floor_ir is not None:
        t.note = f"the floor (z = K p + k, a {p.sequence.get('nz')} x {p.sequence.get('np')} product) " \
                 f"alone takes {floor_ir:,.0f} instructions"
    out.append(t)
    out.append(_check(name, "cold: median time per solve <= 10 us", 10e-6, cold_t, "s", reason=why))
    daqp = _find(p.rows, "daqp", "defaults", "Python")
    daqp_own = _get(daqp, "cold", "own_time")
    ratio = None if cold_t is None or daqp_own is None else daqp_own / cold_t
    out.append(_check(name, "cold: >= 2x faster than DAQP's own timer (cold)", 2.0, ratio, "x", "min",
                      reason=why if cold_t is None else _why(daqp, "daqp row")))
    oc = _find(p.rows, "osqp-codegen", "eps 1e-05", "gcc -O2")
    oc_t = _get(oc, "cold", "time")
    ratio = None if cold_t is None or oc_t is None else oc_t / cold_t
    out.append(_check(name, "cold: >= 50x faster than OSQP generated code at eps 1e-5 (gcc -O2, cold)", 50.0,
                      ratio, "x", "min", reason=why if cold_t is None else _why(oc, "osqp-codegen eps 1e-5 row")))
    devs = [] if me is None or not me.available else \
        [m.max_dev for m in (me.warm, me.cold) if m is not None and m.max_dev is not None]
    out.append(_check(name, "exact: max |z - z_ref| <= 1e-9 (warm and cold)", 1e-9, max(devs) if devs else None, "",
                      reason=why))
    if name == "tank_ogpc_constrained":
        m4 = _find(p.m4, "mpcgen", "float", "Cortex-M4F QEMU")
        ok = m4 is not None and m4.available
        why4 = _why(m4, "Cortex-M4F float row")
        out.append(_check(name, "float build on Cortex-M4F: flash <= 8 KiB", 8192,
                          m4.extra.get("flash") if ok else None, "B", reason=why4))
        out.append(_check(name, "float build on Cortex-M4F: RAM <= 2 KiB", 2048,
                          m4.extra.get("ram") if ok else None, "B", reason=why4))
    return out


def _max(row, mode, attr="instructions"):
    res = None if row is None or not row.available else row.mode(mode)
    stat = None if res is None else getattr(res, attr)
    return None if stat is None else stat.max


def worst_case_targets(p):
    """Issue 13's targets on the worst case of one bench problem, warm and cold: the maximum instructions
    per solve of mpcgen's generated C (double, gcc -O2) <= 3x the floor's maximum (``floor-active``) and
    <= 1/5 of DAQP's own C's maximum (1/10 for the m = 2, N = 100 problem)."""
    out = []
    me = _find(p.rows, *_REF)
    floor = _find(p.rows, "floor-active", "double", "gcc -O2")
    daqp = next((r for r in p.rows if r.solver == "daqp-c" and r.build == "gcc -O2"), None)
    share = 10.0 if p.name == "random_m2_n100_tight" else 5.0
    for mode in ("warm", "cold"):
        mine = _max(me, mode)
        why = _why(me, "mpcgen double gcc -O2 row") if mine is None and (me is None or not me.available) \
            else "callgrind did not run"
        fl = _max(floor, mode)
        out.append(_check(p.name, f"{mode}: max instructions per solve <= 3x the floor's max", 3.0,
                          None if mine is None or not fl else mine / fl, "x",
                          reason=why if mine is None else _why(floor, "floor-active row")))
        dq = _max(daqp, mode)
        t = _check(p.name, f"{mode}: max instructions per solve <= 1/{share:g} of DAQP C's max", 1.0 / share,
                   None if mine is None or not dq else mine / dq, "x",
                   reason=why if mine is None else _why(daqp, "daqp-c row"))
        if mine is not None and dq:
            t.note = f"mpcgen {mine:,.0f}, DAQP C {dq:,.0f}" + (f", floor {fl:,.0f}" if fl else "")
        out.append(t)
    return out


def evaluate_targets(result):
    """The targets of a :class:`~mpcgen.bench.suite.BenchResult`: the median targets on
    :data:`TARGET_PROBLEMS`, the worst-case targets (:func:`worst_case_targets`) on every problem."""
    out = []
    for p in result.problems:
        if p.name in TARGET_PROBLEMS:
            out += _problem_targets(p)
        out += worst_case_targets(p)
    startup = getattr(result, "startup", None) or {}
    for label, limit in (("mpcgen --help", 0.5), ("import mpcgen", 1.0)):
        if label in startup:
            out.append(_check("start-up", f"{label}: wall time <= {limit:g} s (max of {startup[label]['runs']} runs)",
                              limit, startup[label]["max"], "wall s"))
    if result.scaling is not None:
        c = result.scaling.config(2, 100)
        if c is not None:
            me = _find(c["rows"], *_REF)
            out.append(_check("scaling m = 2, N = 100", "warm: median time per solve <= 15 us", 15e-6,
                              _get(me, "warm", "time"), "s", reason=_why(me, "mpcgen double gcc -O2 row")))
    return out


def exactness_failures(result, double_tol=1e-9, float_tol=1e-4):
    """Available mpcgen rows that failed a solve or deviate from the reference beyond tolerance.

    The project's one rule (:func:`mpcgen.reference.tolerance`, which ``mpcgen verify`` applies) with
    the bench's floors: ``max |z - z_ref| <= max(tol0, 10 eps cond(H)) * max(1, max |z_ref|)``,
    ``tol0`` = ``double_tol`` or ``float_tol`` and ``eps`` of the build's precision.  Returns one line
    per failure (empty: all exact).
    """
    out = []
    problems = [(p.name, p.rows + p.m4, p.sequence) for p in result.problems]
    if result.scaling is not None:
        problems += [(f"scaling m = {c['m']}, N = {c['N']}", c["rows"], None) for c in result.scaling.configs]
    for name, rows, seq in problems:
        scale = max(1.0, float((seq or {}).get("z_scale", 1.0)))
        cond = float((seq or {}).get("cond_H", 1.0))
        for r in rows:
            if r.solver != "mpcgen" or not r.available:
                continue
            eps = 2.220446049250313e-16 if r.setting == "double" else 1.1920929e-07
            tol = max(double_tol if r.setting == "double" else float_tol, 10.0 * eps * cond) * scale
            for mode in ("warm", "cold"):
                m = r.mode(mode)
                if m is None:
                    continue
                if m.failed:
                    out.append(f"{name}: mpcgen {r.setting} {r.build} {mode}: {m.failed} solves not solved")
                if m.max_dev is not None and m.max_dev > tol:
                    out.append(f"{name}: mpcgen {r.setting} {r.build} {mode}: max |z - z_ref| = {m.max_dev:.3g} "
                               f"> {tol:.3g} (max(tol, 10 eps cond(H) = {cond:.3g}) max(1, |z_ref|))")
    return out
