"""Worst-case benchmark of the QP methods on the Python side: operation counts per QP.

For each closed-loop QP sequence (the shipped constrained problems and the
hard ones of issue 13, :func:`sequences`) every QP is solved

* by today's dual method (:mod:`mpcgen.qp.solver`, hot-started as the
  generated C runs it, and cold), counted by :func:`mpcgen.qp.opcount.counting_gi`;
* by the bound-row method (:mod:`mpcgen.qp.box`), hot-started and cold;
* by the *floor*: the unconstrained minimiser, one reduced solve on the final
  working set and the optimality check (:func:`mpcgen.qp.opcount.floor_ops`);

and the operation counts (weighted, :func:`mpcgen.qp.opcount.weighted`, with
the forming of ``x_u = -(K p + k0)`` added to each) are summarised per
sequence: median, 95th percentile, maximum, and the warm maximum after the
first QP.  The answers are checked against the reference solutions of the
sequence and against each other.

``python -m mpcgen.bench.worst_case`` prints the table (``--json`` writes
the numbers too); ``mpcgen bench`` measures the same sequences in C (the
hard ones are its bench problems, :data:`HARD_DIR`).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..shipped import examples_root

__all__ = ["SHIPPED", "HARD", "HARD_DIR", "sequences", "hard_sequence", "shipped_sequence", "SequenceCosts", "measure",
           "markdown", "main"]

ROOT = examples_root()                  # the repository, or mpcgen/examples/ of an installed wheel

#: The shipped problems with a QP.
SHIPPED = ("tank_ogpc_constrained", "tank_clarke_constrained", "maglev_mpc", "quadruple_tank_ogpc", "cstr_ogpc")
#: The hard sequences of issue 13 (bench problems in :data:`HARD_DIR`).
HARD = ("tank_square", "maglev_6v5", "random_m2_n100_tight")
#: Where the hard bench problems are.
HARD_DIR = ROOT / "mpcgen" / "bench" / "problems"


def shipped_sequence(name):
    """The closed-loop QP sequence of a shipped problem (:func:`mpcgen.bench.sequences.problem_sequence`)."""
    from .sequences import problem_sequence

    return problem_sequence(ROOT / "problems" / f"{name}.toml")[1]


def hard_sequence(name):
    """One of :data:`HARD`: the closed loop of the bench problem ``mpcgen/bench/problems/NAME.toml``.

    * ``tank_square``: ``tank_ogpc_constrained`` with a square-wave set point of
      amplitude 1 and period 100 samples (the pump limit 0 <= u <= 0.8 binds
      at both ends, and the set point reverses);
    * ``maglev_6v5``: ``maglev_mpc`` at the tightest feasible amplifier limit
      -6.5 <= u <= 6.5 V;
    * ``random_m2_n100_tight``: a random stable plant with m = 2 under MPC with
      N = 100 (200 variables), square-wave set points of opposite signs and
      input bounds at 0.8 times the steady-state input they need.
    """
    from .sequences import problem_sequence

    if name not in HARD:
        raise KeyError(f"no hard sequence {name!r}; there are {', '.join(HARD)}")
    return problem_sequence(HARD_DIR / f"{name}.toml")[1]


def sequences(names=None):
    """``{name: QPSequence}`` for the shipped and hard sequences (or the names given)."""
    names = list(SHIPPED + HARD) if names is None else list(names)
    return {n: (hard_sequence(n) if n in HARD else shipped_sequence(n)) for n in names}


@dataclass
class SequenceCosts:
    """Weighted operation counts of one sequence, per QP (arrays of length K)."""

    name: str
    n: int
    m: int
    npar: int
    K: int
    cost: dict = field(default_factory=dict)          # (method, mode) -> ndarray
    iterations: dict = field(default_factory=dict)    # (method, mode) -> ndarray
    error: dict = field(default_factory=dict)         # (method, mode) -> max relative deviation
    detail: dict = field(default_factory=dict)

    def stats(self, method, mode):
        """median, 95th percentile, maximum, maximum after the first QP."""
        a = self.cost[(method, mode)]
        return {"median": float(np.median(a)), "p95": float(np.percentile(a, 95)), "max": float(a.max()),
                "max_after_first": float(a[1:].max()) if a.size > 1 else float(a.max()),
                "argmax": int(np.argmax(a))}


def measure(seq, **box_options):
    """Solve every QP of ``seq`` by the three methods, warm and cold; returns :class:`SequenceCosts`."""
    from ..qp.box import BoxQPWorkspace, solve_box
    from ..qp.opcount import counting_gi, floor_ops, gi_ops, unconstrained_ops, weighted
    from ..qp.solver import QPWorkspace

    qp = seq.qp
    K, k0 = qp.parametric_solution()
    unc = weighted(unconstrained_ops(qp.nz, qp.np))
    out = SequenceCosts(seq.name, qp.nz, qp.nc, qp.np, len(seq))
    gw = QPWorkspace(qp.H, qp.Ac)
    bw = BoxQPWorkspace(qp.H, qp.Ac, **box_options)
    fw = BoxQPWorkspace(qp.H, qp.Ac)
    floor = np.zeros(len(seq))
    with counting_gi() as counter:
        for mode, keep in (("warm", True), ("cold", False)):
            gw.forget()
            bw.forget()
            cg, cb, ig, ib = (np.zeros(len(seq)) for _ in range(4))
            eg = eb = ebg = 0.0
            fallbacks = 0
            for k in range(len(seq)):
                xu = -(K @ seq.P[k] + k0)
                rg, og = gi_ops(counter, gw, seq.f[k], seq.lo[k], seq.hi[k], xu, keep)
                rb = solve_box(bw, seq.lo[k], seq.hi[k], x0=xu, f=seq.f[k], keep=keep)
                if int(rg.status) != 0 or int(rb.status) != 0:
                    raise RuntimeError(f"{seq.name} QP {k} ({mode}): {rg.message} / {rb.message}")
                cg[k] = weighted(og) + unc
                cb[k] = weighted(bw.ops) + unc
                ig[k], ib[k] = rg.iterations, rb.iterations
                fallbacks += bw.info["stage"] == 3
                scale = max(1.0, float(np.max(np.abs(seq.z_ref[k]))))
                eg = max(eg, float(np.max(np.abs(rg.x - seq.z_ref[k]))) / scale)
                eb = max(eb, float(np.max(np.abs(rb.x - seq.z_ref[k]))) / scale)
                ebg = max(ebg, float(np.max(np.abs(rb.x - rg.x))) / max(1.0, float(np.max(np.abs(rg.x)))))
                if mode == "warm":
                    floor[k] = weighted(floor_ops(fw, seq.lo[k], seq.hi[k], xu, rg.active)) + unc
            out.cost[("gi", mode)], out.cost[("box", mode)] = cg, cb
            out.iterations[("gi", mode)], out.iterations[("box", mode)] = ig, ib
            out.error[("gi", mode)], out.error[("box", mode)], out.error[("box-gi", mode)] = eg, eb, ebg
            out.detail[f"fallbacks_{mode}"] = fallbacks
    out.cost[("floor", "warm")] = out.cost[("floor", "cold")] = floor
    out.detail["work_doubles_box"] = bw.work_doubles
    out.detail["const_doubles_box"] = bw.const_doubles
    return out


def markdown(results):
    """The table of :func:`measure` results (weighted operations per QP)."""
    lines = ["| sequence (n, m) | mode | method | median | p95 | max | max after QP 0 | max / floor at that QP | "
             "max / GI max |", "|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        for mode in ("warm", "cold"):
            gmax = r.stats("gi", mode)["max"]
            for method in ("gi", "box", "floor"):
                s = r.stats(method, mode)
                at = s["argmax"]
                ratio = r.cost[(method, mode)][at] / r.cost[("floor", mode)][at]
                lines.append(f"| {r.name} ({r.n}, {r.m}) | {mode} | {method} | {s['median']:,.0f} | {s['p95']:,.0f} | "
                             f"{s['max']:,.0f} | {s['max_after_first']:,.0f} | {ratio:.2f} | {s['max'] / gmax:.3f} |")
    return "\n".join(lines)


def main(argv=None):
    """``python -m mpcgen.bench.worst_case [--only NAME ...] [--json FILE]``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    t0 = time.time()
    results = [measure(seq) for seq in sequences(args.only).values()]
    print(markdown(results))
    print(f"\n({time.time() - t0:.0f} s)")
    if args.json:
        data = [{"name": r.name, "n": r.n, "m": r.m, "np": r.npar, "K": r.K,
                 "stats": {f"{meth}/{mode}": r.stats(meth, mode) for meth in ("gi", "box", "floor")
                           for mode in ("warm", "cold")},
                 "error": {f"{k[0]}/{k[1]}": v for k, v in r.error.items()}, "detail": r.detail} for r in results]
        Path(args.json).write_text(json.dumps(data, indent=1))


if __name__ == "__main__":      # pragma: no cover
    main()
