"""The certificate of a QP controller: the partition's bound, its sample check and its execution bound.

:func:`certify_controller` partitions a controller's parameter box by the
path of the QP method its C runs (:mod:`mpcgen.certify.partition` for the
dual method, :mod:`mpcgen.certify.partition_box` for the bound-row method of
``[solver] method = "box"``); :func:`check_samples` runs the generated C
cold at many parameters of the box and checks every count against the bound;
:func:`measure_wcet` turns the bound into instructions (callgrind, host gcc
-O2) and Cortex-M4F ticks (QEMU ``-icount``) from the cost measured at the
centre of every region: the fixed part ``F`` (the solve without an iteration)
plus ``K`` times the largest measured cost of one iteration ``c``, so
``WCET = F + K c`` is at least every measured solve (``I <= F + it c`` for
every region by the definition of ``c``).
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .parameters import affine_qp, parameter_box
from .partition import CertifyError, CertifyOverflowError, certify_dual
from .partition_box import certify_box

__all__ = ["Certificate", "certify_controller", "check_samples", "measure_wcet", "resolve_ranges",
           "certify_folder_files", "MAX_MEASURED_CENTRES"]

#: At most this many region centres are measured for the execution bound (those with the most iterations first).
MAX_MEASURED_CENTRES = 2000


@dataclass
class Certificate:
    """What the certification of one controller found.

    Attributes
    ----------
    box : ParameterBox
    partition : Partition
    samples : dict
        The sample check (:func:`check_samples`), empty when not run.
    wcet : dict
        The execution bounds (:func:`measure_wcet`), empty when not measured.
    qp_method : str
        ``"dual"`` or ``"box"``: the QP method certified (``[solver] method``).
    """

    box: object
    partition: object
    max_iter: int
    nz: int
    samples: dict = field(default_factory=dict)
    wcet: dict = field(default_factory=dict)
    qp_method: str = "dual"

    @property
    def max_iterations(self):
        """The certified bound on the iterations of one cold solve over the box."""
        return self.partition.max_iterations

    def as_dict(self):
        """The certificate as JSON data (``NAME.json``'s ``certificate``)."""
        part = self.partition
        return {
            "method": _METHODS[self.qp_method],
            "box": self.box.as_dict(), "dimension": self.box.dimension,
            "max_iterations": int(self.max_iterations),
            "max_active_rows": int(max((len(lf.active) for lf in part.leaves), default=0)),
            "regions": len(part.leaves),
            "regions_by_status": {s: part.count(s) for s in ("solved", "infeasible", "max_iter")},
            "solver_max_iter": int(self.max_iter),
            "empty_radius": 1e-7, "samples": dict(self.samples), "wcet": dict(self.wcet),
        }

    def markdown(self):
        """The generated README's section."""
        d = self.as_dict()
        rows = "\n".join(f"| {n} | {lo:.6g} | {hi:.6g} |" for n, lo, hi in zip(self.box.names, self.box.low,
                                                                              self.box.high))
        by = ", ".join(f"{v} {k}" for k, v in d["regions_by_status"].items() if v)
        text = (
            "\n## Certified worst case\n\n"
            "The QP solver starts cold every sample (`[solver] start = \"cold\"`), and its iterations are "
            "certified over this parameter box (`[certify]` of the problem file):\n\n"
            "| parameter | low | high |\n|---|---|---|\n" + rows + "\n\n"
            f"- **At most {d['max_iterations']} iterations** ({_ITERATIONS[self.qp_method]}) per "
            f"sample for every parameter of the box: the box is partitioned into {d['regions']} regions "
            f"({by}) on each of which the solver takes one active-set path (`mpcgen.certify`; regions "
            "thinner than 1e-7 of the scaled box are not resolved).\n")
        from ..codegen.measure import MEASURED_BEGIN, MEASURED_END

        text += f"{MEASURED_BEGIN}\n"
        s = d["samples"]
        if s:
            text += (f"- Checked on {s['count']} random parameters of the box (seed {s['seed']}), run by this "
                     f"C: largest count {s['max_observed']}, above the bound: {s['above_bound']}; "
                     f"bound / largest observed = {s['ratio']:.3g}.\n")
        w = d["wcet"]
        for key, what in (("instructions", "instructions (host, gcc -O2, callgrind)"),
                          ("m4f_ticks", "Cortex-M4F ticks (QEMU mps2-an386, -icount shift=0)")):
            v = w.get(key)
            if isinstance(v, dict) and v["basis"] == "every region's path":
                text += (f"- Execution bound in {what}: **{v['bound']:.0f}**, the largest solve over every "
                         f"region's path (each measured at its region's centre, {v['centres']} regions); the "
                         f"coarser model fixed part + {d['max_iterations']} x the largest cost of one iteration "
                         f"gives {v['fixed']:.0f} + {d['max_iterations']} x {v['per_iteration']:.0f} = "
                         f"{v['model']:.0f}.\n")
            elif isinstance(v, dict):
                text += (f"- Execution bound in {what}: **{v['bound']:.0f}** = fixed part {v['fixed']:.0f} + "
                         f"{d['max_iterations']} x {v['per_iteration']:.0f} per iteration (the largest measured "
                         f"over {v['centres']} region centres, those with the most iterations); largest "
                         f"measured solve {v['max_measured']:.0f}.\n")
            elif isinstance(v, str):
                text += f"- Execution bound in {what}: {v}.\n"
        return text + f"{MEASURED_END}\n"


_METHODS = {
    "dual": "cold-started dual active-set method (mpcgen.qp.solver, mpcgen_qp.c), partition of the parameter "
            "box into the regions of one active-set path",
    "box": "cold-started bound-row method (mpcgen.qp.box, mpcgen_box.c: PDAS on the box rows, then the dual "
           "method), partition of the parameter box into the regions of one working-set and active-set path",
}

#: What one iteration is, by QP method (the generated README's wording).
_ITERATIONS = {
    "dual": "additions plus removals of active rows",
    "box": "PDAS reduced solves plus the dual stage's additions and removals of active rows",
}


def resolve_ranges(ranges, layout, where="certify"):
    """The problem file's ranges by segment name: ``r`` names the set-point segment (``R`` or ``r0``), and a
    table by entry name (``x = { h1 = [0, 1] }``) becomes one pair per entry."""
    out = {}
    segs = {s.name: s for s in layout}
    for key, value in ranges.items():
        name = key
        if key == "r" and "r" not in segs:
            name = "R" if "R" in segs else ("r0" if "r0" in segs else key)
        if name not in segs:
            raise CertifyError(f"{where}.{key}: the QP's parameter has no segment {key!r}; it has "
                               f"{', '.join(('r' if s in ('R', 'r0') else s) for s in segs)}")
        seg = segs[name]
        if isinstance(value, dict):
            per = seg.size // seg.repeat
            entries = [n.split("[", 1)[1].rstrip("]") if "[" in n else n for n in seg.names[:per]]
            unknown = [k for k in value if k not in entries]
            if unknown:
                raise CertifyError(f"{where}.{key}.{unknown[0]}: not an entry of {key}; expected "
                                   f"{', '.join(entries)}")
            missing = [e for e in entries if e not in value]
            if missing:
                raise CertifyError(f"{where}.{key}: no range for {missing[0]} (give every entry: "
                                   f"{', '.join(entries)})")
            value = [value[e] for e in entries]
        out[name] = value
    return out


def certify_controller(ctrl, ranges, *, max_regions=100000, time_limit=None, progress=None, where="certify"):
    """Partition a QP controller's parameter box by the cold-started solver's path.

    The solver is the one of the controller's C: the dual method, or the bound-row method when
    ``ctrl.qp_method == "box"`` (``[solver] method = "box"``), with the workspace settings the generated C
    uses.

    Parameters
    ----------
    ctrl : a QP controller (``ctrl.qp`` a :class:`~mpcgen.qp.dense.DenseQP`)
    ranges : dict
        ``[certify]``'s ranges by segment (see :func:`resolve_ranges`).

    Returns
    -------
    Certificate
    """
    from ..qp.box import BoxQPWorkspace
    from ..qp.solver import QPWorkspace

    qp = getattr(ctrl, "qp", None)
    if qp is None:
        raise CertifyError(f"{where}: the controller solves no QP")
    box = parameter_box(qp.layout, resolve_ranges(ranges, qp.layout, where), where)
    method = "box" if getattr(ctrl, "qp_method", "dual") == "box" and qp.nc else "dual"
    try:
        with np.errstate(over="ignore", invalid="ignore"):    # an overflow here is refused below, in one line
            aqp = affine_qp(qp, box)
        if method == "box":
            bws = BoxQPWorkspace(qp.H, qp.Ac)          # the settings of the generated C (mpcgen.codegen.qp_data)
            max_iter = bws.max_iter_default
            try:
                part = certify_box(aqp, bws, max_iter=max_iter, max_regions=max_regions, time_limit=time_limit,
                                   progress=progress)
            except CertifyOverflowError:
                raise
            except CertifyError as exc:
                raise CertifyError(f"{where}: the bound-row method (solver.method = \"box\"): {exc}") from None
        else:
            max_iter = QPWorkspace(qp.H, qp.Ac).max_iter_default
            part = certify_dual(aqp, max_iter=max_iter, max_regions=max_regions, time_limit=time_limit,
                                progress=progress)
    except CertifyOverflowError as exc:
        raise CertifyOverflowError(f"{where}: the box is too wide to certify ({_widest(box)}): {exc}; narrow "
                                   f"the box") from None
    return Certificate(box, part, max_iter, qp.nz, qp_method=method)


def _widest(box):
    """The box's widest range, as ``name = [low, high]``."""
    if not box.names:
        return "no range"
    k = int(np.argmax(np.abs(box.half) + np.abs(box.centre)))
    return f"its widest range {box.names[k]} = [{box.low[k]:g}, {box.high[k]:g}]"


class _Points:
    """The parameter records the bench drivers read (``P``, ``nz``, ``len``)."""

    def __init__(self, P, nz):
        self.P = np.atleast_2d(np.asarray(P, dtype=float))
        self.nz = nz

    def __len__(self):
        return self.P.shape[0]


def check_samples(cert, folder, count, seed=0, workdir=None):
    """Run the generated C cold at ``count`` uniform parameters of the box and compare with the bound.

    Returns
    -------
    dict
        ``count``, ``seed``, ``max_observed``, ``above_bound`` (how many samples exceed it),
        ``ratio`` (bound / largest observed), ``statuses`` (count per solver status).
    """
    from ..bench.c_driver import CDriver

    S = cert.box.sample(count, seed)
    pts = _Points(cert.box.p(S), cert.nz)
    work = Path(tempfile.mkdtemp(prefix="mpcgen_certify_", dir=workdir))
    drv = CDriver(folder, pts, "certify", ("gcc -O2",), work)
    data = next(iter(drv.run_once("c").values()))["cold"]
    its = np.asarray(data.iterations, dtype=int)
    bound = cert.max_iterations
    mx = int(its.max()) if its.size else 0
    return {"count": int(count), "seed": int(seed), "max_observed": mx,
            "above_bound": int(np.sum(its > bound)), "ratio": float(bound / mx) if mx else float("inf"),
            "solved": int(np.sum(np.asarray(data.ok, dtype=bool)))}


def _centres(cert):
    leaves = sorted(cert.partition.leaves, key=lambda lf: -lf.iterations)[:MAX_MEASURED_CENTRES]
    S = np.array([lf.centre for lf in leaves])
    return S, np.array([lf.iterations for lf in leaves])


def _bound(counts, its, fixed, K, regions):
    """The execution bound from measured counts at region centres with known iterations.

    ``model = F + K c`` with ``c`` the largest measured cost per iteration; when every region was measured
    (each region is one path of the solver), the bound is the largest measured solve, else the model."""
    counts = np.asarray(counts, dtype=float)
    per = max(((c - fixed) / i for c, i in zip(counts, its) if i > 0), default=0.0)
    every = counts.size >= regions
    model = float(fixed + K * per)
    return {"bound": float(counts.max()) if every else model, "basis": "every region's path" if every else
            "fixed + K x per_iteration", "model": model, "fixed": float(fixed), "per_iteration": float(per),
            "max_measured": float(counts.max()), "centres": int(counts.size)}


def measure_wcet(cert, folder, workdir=None):
    """Instructions (callgrind) and Cortex-M4F ticks (QEMU) at the region centres, and ``F + K c``.

    The fixed part ``F`` is the largest measured solve without an iteration (the centres of regions
    with 0 iterations, and the parameter at the box's centre when it needs none); when no region has
    0 iterations ``F`` is 0 and ``c`` the largest count per iteration.  A tool that is missing leaves a
    one-line reason instead of a number.
    """
    from ..bench.c_driver import CDriver
    from ..bench.callgrind import count_instructions, valgrind_available
    from ..bench.native import BenchError
    from ..bench.qemu_cost import QemuCost, qemu_missing

    S, its = _centres(cert)
    K = cert.max_iterations
    pts = _Points(cert.box.p(S), cert.nz)
    out = {}
    work = Path(tempfile.mkdtemp(prefix="mpcgen_wcet_", dir=workdir))
    if not valgrind_available():
        out["instructions"] = "not measured: valgrind is not installed"
    else:
        try:
            drv = CDriver(folder, pts, "wcet", ("gcc -O2",), work)
            counts = count_instructions(drv.command("gcc -O2", work / "cg_res.bin", "c"), len(pts), "c", work)["cold"]
            fixed = max((c for c, i in zip(counts, its) if i == 0), default=0.0)
            out["instructions"] = _bound(counts, its, fixed, K, len(cert.partition.leaves))
        except BenchError as exc:
            out["instructions"] = f"not measured: {exc}"
    missing = qemu_missing()
    if missing:
        out["m4f_ticks"] = f"not measured: {', '.join(missing)} not installed"
    else:
        try:
            q = QemuCost(folder, pts, work)
            ticks = np.asarray(q.run()["cold"].times, dtype=float)
            fixed = max((t for t, i in zip(ticks, its) if i == 0), default=0.0)
            out["m4f_ticks"] = _bound(ticks, its, fixed, K, len(cert.partition.leaves))
            out["m4f_ticks"]["instructions_per_tick"] = float(q.instructions_per_tick)
        except BenchError as exc:
            out["m4f_ticks"] = f"not measured: {exc}"
    return out


def certify_folder_files(cert, files, prefix, samples=0, seed=0, measure=True, precision="double"):
    """Check and measure a certificate on a generated folder's files (before they are installed).

    The files are written into a scratch folder, compiled, run cold at ``samples`` parameters
    (:func:`check_samples`) and measured at the region centres (:func:`measure_wcet`); without gcc
    both say why instead.  Fills ``cert.samples`` and ``cert.wcet``.  The bound is the exact method's; in
    double the C takes its decisions (a sample above it is an error), in float the sample check reports
    what the float C did.
    """
    import shutil

    from ..bench.native import BenchError

    if shutil.which("gcc") is None:
        cert.samples = {} if not samples else {"not_run": "gcc is not installed"}
        cert.wcet = {"instructions": "not measured: gcc is not installed", "m4f_ticks": "not measured: gcc is not "
                     "installed"} if measure else {}
        return cert
    scratch = Path(tempfile.mkdtemp(prefix="mpcgen_certify_"))
    try:
        folder = scratch / prefix
        for rel, text in files.items():
            target = folder / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(text)
        try:
            if samples:
                cert.samples = check_samples(cert, folder, samples, seed, scratch)
                if cert.samples["above_bound"] and precision == "double":
                    raise CertifyError(f"{cert.samples['above_bound']} of {samples} sampled parameters need more "
                                       f"than the certified {cert.max_iterations} iterations (largest "
                                       f"{cert.samples['max_observed']}): the certificate is wrong, please report")
            if measure:
                cert.wcet = measure_wcet(cert, folder, scratch)
        except BenchError as exc:
            raise CertifyError(f"certify: the generated C could not be run: {exc}") from None
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return cert
