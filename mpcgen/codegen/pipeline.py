"""Code generation from objects: a controller in, a self-describing folder of C99 out.

The flow follows acados' without its weight: the controller describes itself
(``controller.to_ir()``, :mod:`mpcgen.codegen.ir`), the templates are rendered
(:mod:`mpcgen.codegen.emit`), measured (:mod:`mpcgen.codegen.measure`), and
the folder is written atomically.  :func:`generate` takes a controller made in
Python; :func:`generate_problem` is the thin wrapper for a problem file.
"""

from __future__ import annotations

import json
import shlex
from pathlib import Path

import numpy as np

from .. import __version__
from ..choices import PRECISIONS, TARGETS
from ..errors import CodegenError, ProblemError
from ..names import check_identifier
from .emit import check_prefix, inputs_hash, render, write_folder
from .measure import host_stack_report
from .qemu import qemu_files

__all__ = ["find_problem_file", "generate", "generate_problem", "precision_warnings", "problem_location",
           "repository_problems"]


def generate(controller, out=None, precision="double", prefix=None, target="host", *, name=None,
             description="", problem=None, source_texts=(), certificate=None, certify_samples=0,
             record_out=False):
    """Generate the C of a controller.

    Parameters
    ----------
    controller : Controller or str or Path
        A controller made in Python (any :class:`~mpcgen.control.base.Controller`),
        or a problem file (then this is :func:`generate_problem`).
    out : str or Path, optional
        Output folder; ``generated/NAME`` in the current folder by default.
    precision : {"double", "float"}
    prefix : str, optional
        Symbol prefix (a lowercase C identifier); ``name`` by default.
    target : {"host", "cortex-m4-qemu"}
        ``cortex-m4-qemu`` adds ``qemu/``: a bare-metal runner for QEMU's
        mps2-an386 board (start-up code, linker script, semihosting output,
        seeded test vectors with the Python reference's answers in
        ``qemu/expected.json``), and the README reports flash, RAM and stack
        measured with arm-none-eabi-gcc when it is installed.
    name : str, optional
        The controller's name (comments, the default prefix and folder);
        ``controller`` by default.
    description : str, optional
        One line for the README.
    problem : Problem, optional
        The problem file it came from (recorded in ``NAME.json`` so that
        ``mpcgen verify`` can rebuild the Python reference).
    source_texts : sequence of str, optional
        The texts the design came from (problem and model files), hashed into ``NAME.json``.
    certificate : mpcgen.certify.Certificate, optional
        A certified iteration bound of the controller's (cold-started) QP solver; the generated C is
        run on ``certify_samples`` parameters of its box against it, measured at the centre of every
        region for the execution bound, and all of it is written into the README and ``NAME.json``.
    record_out : bool, optional
        Write ``-o OUT`` into the README's regenerate line (``mpcgen generate -o OUT`` does) unless
        ``out`` is the default folder ``generated/NAME``.  The line names the problem file and the
        options that change the output (``--precision``, ``--prefix``, ``--target``); a controller made
        in Python has no such command, and its README says so.

    Returns
    -------
    Path
        The written folder.

    Raises
    ------
    CodegenError
        An unknown precision or target, an invalid prefix, a controller without C.
    """
    if isinstance(controller, (str, Path)):
        return generate_problem(controller, out=out, precision=precision, prefix=prefix, target=target)
    if precision not in PRECISIONS:
        raise CodegenError(f"precision must be 'double' or 'float', got {precision!r}")
    if target not in TARGETS:
        raise CodegenError(f"target {target!r} is unknown; expected {' or '.join(repr(t) for t in TARGETS)}")
    name = check_identifier(name or "controller", "controller")
    prefix = check_prefix(prefix) if prefix is not None else check_prefix(name.lower(), f"the prefix of the name {name!r}")
    ir = controller.to_ir()
    default_out = Path("generated") / name
    out_given, out = out is not None, default_out if out is None else Path(out)
    options = ""
    if record_out and out_given and out.resolve() != default_out.resolve():
        options += f" -o {shlex.quote(out.as_posix())}"
    if precision != "double":
        options += " --precision float"
    if prefix != name:
        options += f" --prefix {prefix}"
    if target != "host":
        options += f" --target {target}"
    problem_file = location = None
    if problem is not None and problem.path is not None:
        problem_file, location = problem_location(problem.path, out)
    what = f"{name} ({problem_file})" if problem_file else name
    files = render(ir, prefix, precision, what, description or name, problem_file, options)
    warnings = precision_warnings(ir, precision)
    if warnings:
        files["README.md"] += "\n## Warnings\n\n" + "".join(f"- {w}\n" for w in warnings)
    files["README.md"] += host_stack_report(prefix, files)
    if target == "cortex-m4-qemu":
        files.update(qemu_files(controller, ir, prefix, precision, files))
    if certificate is not None:
        from ..certify.certificate import certify_folder_files

        certify_folder_files(certificate, files, prefix, samples=certify_samples, precision=precision)
        files["README.md"] += certificate.markdown()
    texts = list(source_texts) or [json.dumps(sorted(files.items()))]
    meta = {
        "generator": "mpcgen", "mpcgen_version": __version__, "prefix": prefix, "precision": precision,
        "target": target, "name": name,
        "problem": None if problem is None else _problem_record(problem), "problem_file": problem_file,
        **({} if location is None else {"problem_location": location}),
        "inputs_sha256": inputs_hash(*texts, precision, prefix, target, __version__),
        "sizes": ir.json_sizes,
        "measures": ir.measures, "controller": ir.kind, "warnings": warnings,
    }
    if ir.qp is not None:
        meta["qp"] = {"cond_H": ir.qp.cond_H, "start": "hot" if ir.qp.hot_start else "cold"}
    if certificate is not None:
        meta["certificate"] = certificate.as_dict()
    return write_folder(out, files, meta)


def repository_problems():
    """The ``problems/`` folder of the source checkout mpcgen runs from (``None`` when it has none)."""
    folder = Path(__file__).resolve().parents[2] / "problems"
    return folder if folder.is_dir() else None


def problem_location(path, out):
    """How ``NAME.json`` names the problem file a folder was generated from.

    Parameters
    ----------
    path : Path
        The problem file.
    out : Path
        The generated folder.

    Returns
    -------
    problem_file : str
        The name shown in the README: ``problems/FILE`` for a file in a folder named ``problems``,
        the bare file name otherwise.
    location : dict or None
        ``{"relative": the path from the generated folder, "absolute": the absolute path}``, which
        ``mpcgen verify`` tries first; ``None`` for a problem of the repository's own ``problems/``
        folder, which verify finds by ``problem_file`` (from the current folder or from the generated
        folder's parents), so that the committed folders do not depend on
        where they were generated.
    """
    import os

    path = Path(path).resolve()
    problem_file = f"problems/{path.name}" if path.parent.name == "problems" else path.name
    shipped = repository_problems()
    if shipped is not None and path.parent == shipped:
        return problem_file, None
    folder = Path(out).resolve()
    try:
        relative = Path(os.path.relpath(path, folder)).as_posix()
    except ValueError:          # another drive (Windows)
        relative = None
    return problem_file, {"relative": relative, "absolute": path.as_posix()}


def find_problem_file(folder, meta):
    """The problem file a generated folder records, or ``None`` when none of its places holds it.

    Tried in order: ``problem_location`` (relative to the folder, then absolute), then
    ``problem_file`` from the current folder, the folder's parent and grandparent
    (``generated/NAME`` sits two levels below a repository).

    Parameters
    ----------
    folder : Path
    meta : dict
        The folder's ``NAME.json``.

    Returns
    -------
    Path or None
    """
    folder = Path(folder).resolve()
    candidates = []
    location = meta.get("problem_location") or {}
    if isinstance(location, dict):
        if isinstance(location.get("relative"), str):
            candidates.append(folder / location["relative"])
        if isinstance(location.get("absolute"), str):
            candidates.append(Path(location["absolute"]))
    recorded = meta.get("problem_file")
    if isinstance(recorded, str) and recorded:
        candidates += [p / recorded for p in (Path.cwd(), folder.parent, folder.parent.parent)]
    return next((c for c in candidates if c.is_file()), None)


def _problem_record(problem):
    """The problem file as recorded in ``NAME.json``; ``[solver] method`` only when it is not the default
    ``"dual"`` and ``[controller] track`` only when given (the folders without them are those from before
    the options, byte for byte)."""
    record = json.loads(problem.model_dump_json())
    solver = record.get("solver") or {}
    if solver.get("method") == "dual":
        del solver["method"]
    controller = record.get("controller") or {}
    if controller.get("track", ()) is None:
        del controller["track"]
    return record


def generate_problem(problem_path, out=None, precision="double", prefix=None, target="host", *, record_out=False,
                     on_built=None):
    """Generate the C controller of a problem file (:func:`generate` on its built controller).

    ``out`` defaults to ``generated/NAME`` in the current folder; the problem
    and model files are recorded and hashed in ``NAME.json``.  ``record_out``: see :func:`generate`.
    ``on_built``, if given, is called with the :class:`~mpcgen.app.problem.BuiltProblem` before
    anything is written (the CLI checks the nominal loop's stability there).
    """
    from ..app.problem import build, generated_name, load_problem

    if precision not in PRECISIONS:
        raise CodegenError(f"precision must be 'double' or 'float', got {precision!r}")
    if target not in TARGETS:
        raise CodegenError(f"target {target!r} is unknown; expected {' or '.join(repr(t) for t in TARGETS)}")
    problem = load_problem(problem_path)
    try:
        name, prefix = generated_name(problem, prefix)       # the rule mpcgen check applies too
    except ProblemError as exc:
        raise CodegenError(str(exc)) from None
    built = build(problem)
    if on_built is not None:
        on_built(built)
    model_text = Path(str(built.model.source).split(":")[0]).read_text() if built.model.source else ""
    cert, samples = None, 0
    if problem.certify is not None:
        from ..certify import CertifyError
        from ..certify.certificate import certify_controller

        c = problem.certify
        try:
            cert = certify_controller(built.controller, c.ranges, max_regions=c.max_regions, time_limit=c.time_limit,
                                      where=f"{problem.path}: certify")
        except CertifyError as exc:
            raise CodegenError(str(exc)) from None
        samples = c.samples
    return generate(built.controller, out=out, precision=precision, prefix=prefix, target=target,
                    name=name, description=problem.description, problem=problem,
                    source_texts=(problem.path.read_text(), model_text), certificate=cert, certify_samples=samples,
                    record_out=record_out)


def precision_warnings(ir, precision):
    """Warnings about the chosen precision of a QP controller.

    The dual active-set method works with ``L^-1`` (``H = L L'``), whose
    rounding grows with ``cond(H)``; in float (eps 1.2e-7) a condition number
    beyond about 1e4 leaves fewer than 3 correct digits in the worst
    direction (a tiny input weight lambda does it; the soft output bounds'
    slacks are scaled so that they do not, see
    :func:`mpcgen.qp.rows.soft_slack_terms`).  Soft output bounds are
    flagged in float anyway: their multipliers are of the order of the soft
    weight times the slack scale (1e8); hard output bounds have no slacks and are not.
    """
    if ir.qp is None or precision != "float" or not ir.qp.nc:
        return []
    out = []
    cond = ir.qp.cond_H
    eps = float(np.finfo(np.float32).eps)
    if ir.qp.soft:
        out.append("soft output bounds in float: their exact-penalty multipliers (soft_weight times the slack "
                   "scale, about 1e8) leave float (eps 1.2e-7) no digits for the degenerate rate/amplitude "
                   "ties, and the dual method can cycle to the iteration cap; use --precision double")
    if cond * eps > 1e-3:
        out.append(f"the QP Hessian has condition number {cond:.3g}: in float (eps {eps:.2g}) the solver may "
                   "lose all accuracy or cycle to the iteration cap; use --precision double for this problem")
    return out
