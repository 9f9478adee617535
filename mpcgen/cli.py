"""The ``mpcgen`` command.

Exit codes: 0 ok, 1 a check failed, 2 bad input (one line on stderr, no
traceback).
"""

from __future__ import annotations

import functools
import sys

import click

from . import __version__
from .choices import DISCRETIZATION_METHODS, METHOD_ALIASES, PRECISIONS, TARGETS
from .errors import MpcgenError
from .jsonout import echo_json, json_stdout

__all__ = ["main", "cli"]


class _Group(click.Group):
    """A click group that turns mpcgen's own errors into one line and exit code 2."""

    def invoke(self, ctx):
        import warnings

        with warnings.catch_warnings():
            # numpy's and SciPy's floating-point RuntimeWarnings (overflow, invalid value) are not messages for
            # the user: every result they concern is checked and reported by mpcgen itself, in one line
            warnings.simplefilter("ignore", RuntimeWarning)
            try:
                return super().invoke(ctx)
            except MpcgenError as exc:
                click.echo(f"mpcgen: error: {exc}", err=True)
                ctx.exit(2)
            except MemoryError as exc:
                click.echo(f"mpcgen: error: {_out_of_memory_message(ctx.invoked_subcommand, exc)}", err=True)
                ctx.exit(2)


def _out_of_memory_message(command, exc):
    """The one line for a MemoryError in ``command``: what ran out and the ``[limits]`` that allowed the size.

    Parameters
    ----------
    command : str or None
        The subcommand that ran (``study``, ``generate``, ...).
    exc : MemoryError
        What was raised (numpy's says how much it tried to allocate).

    Returns
    -------
    str
    """
    from .app.limits import SizeLimits

    what = str(exc).splitlines()[0] if str(exc) else "MemoryError"
    d = SizeLimits()
    return (f"{command or 'mpcgen'}: out of memory ({what}); the size was allowed by the problem's [limits] "
            f"(horizon, variables, memory_mb, steps, runs; by default {d.horizon:,} samples, {d.variables:,} "
            f"variables, {d.memory_mb:,.0f} MB, {d.steps:,} steps, {d.runs:,} runs): lower the raised ones "
            "or shrink the problem")


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="mpcgen")
@click.option("-q", "--quiet", is_flag=True, help="No warnings or progress bars on stderr.")
@click.option("-v", "--verbose", is_flag=True, help="Say more on stderr (timings, files written).")
@click.pass_context
def cli(ctx, quiet, verbose):
    """mpcgen: CasADi plant models to predictive control laws and embedded C.

    Exit codes: 0 ok, 1 a check failed (verify, reproduce), 2 bad input.
    """
    import time

    ctx.obj = {"quiet": quiet, "verbose": verbose and not quiet, "t0": time.perf_counter()}
    if ctx.obj["verbose"]:
        ctx.call_on_close(lambda: click.echo(
            f"mpcgen: {ctx.invoked_subcommand} took {time.perf_counter() - ctx.obj['t0']:.2f} s", err=True))


def json_option(help_text):
    """The ``--json`` flag: while the command runs, anything printed on stdout (by Python or C,
    e.g. OSQP's "Polishing not needed") goes to stderr, so stdout holds only the JSON document."""
    def wrap(fn):
        @functools.wraps(fn)
        def run(*args, as_json=False, **kwargs):
            if not as_json:
                return fn(*args, as_json=False, **kwargs)
            with json_stdout():
                return fn(*args, as_json=True, **kwargs)
        return click.option("--json", "as_json", is_flag=True, help=help_text)(run)
    return wrap


def _progress(*columns, **kwargs):
    """A rich progress bar on stderr (stdout is for results)."""
    from rich.console import Console
    from rich.progress import Progress

    kwargs.setdefault("disable", _quiet())      # nothing at all on a pipe or with -q: an error stays one line
    return Progress(*columns, console=Console(stderr=True), **kwargs)


def _warn(message):
    """A warning on stderr unless --quiet."""
    ctx = click.get_current_context(silent=True)
    if ctx is None or not (ctx.find_root().obj or {}).get("quiet"):
        click.echo(f"mpcgen: warning: {message}", err=True)


def _strict_option(fn):
    return click.option("--strict", is_flag=True,
                        help="Refuse an unstable nominal closed loop (exit code 2) instead of warning.")(fn)


def _check_stability(problem_path, controller, strict):
    """Warn, or with --strict refuse, when the controller's nominal closed loop is unstable."""
    from .control.base import instability

    message = instability(controller)
    if message is None:
        return
    if strict:
        raise MpcgenError(f"{problem_path}: {message} (--strict)")
    _warn(f"{problem_path}: {message}")


def _quiet():
    """No progress display: --quiet, or stderr is not a terminal (a log file, a pipe, a test)."""
    ctx = click.get_current_context(silent=True)
    if ctx is not None and (ctx.find_root().obj or {}).get("quiet"):
        return True
    return not (hasattr(sys.stderr, "isatty") and sys.stderr.isatty())


def _format_matrix(M, rows, cols):
    import numpy as np
    M = np.atleast_2d(M) + 0.0  # no "-0"
    if M.size == 0:
        return "  (empty)"
    width = max(12, *(len(c) + 1 for c in cols))
    head = " " * 12 + "".join(f"{c:>{width}s}" for c in cols)
    lines = [head]
    for name, row in zip(rows, M):
        lines.append(f"  {name:<10s}" + "".join(f"{v:>{width}.6g}" for v in row))
    return "\n".join(lines)


def _format_matrix_blocks(M, rows, cols, per=8):
    """A labelled matrix printed ``per`` columns at a time (each block with its own header)."""
    import numpy as np
    M = np.atleast_2d(M) + 0.0
    if M.size == 0:
        return "  (empty)"
    label = max(10, *(len(r) for r in rows))
    width = max(12, *(len(c) + 2 for c in cols))
    blocks = []
    for j0 in range(0, M.shape[1], per):
        j1 = min(j0 + per, M.shape[1])
        lines = [" " * (label + 2) + "".join(f"{c:>{width}s}" for c in cols[j0:j1])]
        for name, row in zip(rows, M[:, j0:j1]):
            lines.append(f"  {name:<{label}s}" + "".join(f"{v:>{width}.6g}" for v in row))
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks)


def _qp_rows(qp, z, lo, hi, sysd):
    """The constraint rows of a QP at one parameter and solution: kind, channel, lo, Ac z, hi, active."""
    import numpy as np

    channels = {"u": sysd.input_names, "u_cum": sysd.input_names, "du0": sysd.input_names,
                "du": sysd.input_names, "y_max": sysd.output_names, "y_min": sysd.output_names,
                "slack": sysd.output_names, "x_max": sysd.state_names, "x_min": sysd.state_names}
    Az = qp.Ac @ z
    rows = []
    for i, (kind, ch) in enumerate(zip(qp.row_kinds, qp.row_channels)):
        names = channels.get(str(kind), ())
        at_lo = bool(np.isfinite(lo[i]) and abs(Az[i] - lo[i]) <= 1e-8 * max(1.0, abs(lo[i])))
        at_hi = bool(np.isfinite(hi[i]) and abs(Az[i] - hi[i]) <= 1e-8 * max(1.0, abs(hi[i])))
        rows.append({"row": i, "kind": str(kind), "channel": names[ch] if ch < len(names) else str(ch),
                     "lo": float(lo[i]) if np.isfinite(lo[i]) else str(lo[i]), "value": float(Az[i]),
                     "hi": float(hi[i]) if np.isfinite(hi[i]) else str(hi[i]),
                     "active": "lo" if at_lo else "hi" if at_hi else None,
                     "terms": {qp.z_names[j]: float(qp.Ac[i, j]) for j in np.flatnonzero(qp.Ac[i])}})
    return rows


def _parse_params(items):
    from .plant.loader import parse_assignments
    params = parse_assignments(items, "--param")
    for k, v in params.items():
        if isinstance(v, str):
            raise MpcgenError(f"--param {k}={v}: expected a number")
    return params


@cli.command()
@click.argument("model_path", metavar="MODEL.py")
@click.option("--param", "params", multiple=True, metavar="NAME=VALUE", help="Override a model parameter.")
@click.option("--at", "at", multiple=True, metavar="NAME=VALUE",
              help="Fix a state, input or disturbance at the operating point (a number or a parameter name).")
@click.option("--release", "release", multiple=True, metavar="NAME",
              help="Solve for a variable the model's operating point fixes (instead of the automatic choice).")
@click.option("--guess", "guess", multiple=True, metavar="NAME=VALUE",
              help="Start Newton's search for a solved variable from VALUE (default: the model's declared value).")
@click.option("--discretize", "Ts", type=float, default=None, metavar="TS", help="Discretise with sampling time TS.")
@click.option("--method", type=click.Choice(DISCRETIZATION_METHODS + tuple(METHOD_ALIASES)), default="zoh",
              show_default=True, help="Discretisation method (python-control's bilinear = tustin, backward_diff = "
                                      "backward and forward_diff = euler are accepted).")
@click.option("--prewarp", type=float, default=None, metavar="RAD_S", help="Prewarp frequency (method prewarp).")
@click.option("--symbolic", is_flag=True, help="Also print the simplified symbolic Jacobians (before the numeric matrices).")
@click.option("--latex", is_flag=True, help="With --symbolic: print LaTeX instead of text.")
@json_option("Print one JSON object.")
def linearize(model_path, params, at, release, guess, Ts, method, prewarp, symbolic, latex, as_json):
    """Find the operating point of MODEL.py, linearise there and print the matrices.

    MODEL.py may name another factory than make_model as FILE.py:FUNCTION.
    """
    import numpy as np
    from .plant.loader import load_model, parse_assignments
    model = load_model(model_path, **_parse_params(params))
    guesses = parse_assignments(guess, "--guess")
    for k, v in guesses.items():
        if isinstance(v, str):
            raise MpcgenError(f"--guess {k}={v}: expected a number")
    op = model.equilibrium(at=parse_assignments(at, "--at"), exact=False, release=list(release) or None,
                           guess=guesses)
    if not op.is_equilibrium:
        worst = int(np.argmax(np.abs(op.residual)))
        _warn(f"the point is not an exact equilibrium (residual of "
              f"d{model.state_names[worst]} = {op.residual[worst]:.3g}); the Jacobians are taken there")
    sys_ = model.linearize(op)
    if Ts is not None:
        if model.time == "discrete":
            raise MpcgenError(f"{model_path}: the model is already discrete (Ts = {model.Ts:g}); drop --discretize")
        sys_ = sys_.discretize(Ts, method, prewarp)
    sym = model.symbolic(op) if symbolic else None
    if as_json:
        out = sys_.as_dict()
        out.update({"model": model.name, "time": model.time})
        out.update(op.as_dict())
        if sym is not None:
            out["symbolic"] = sym.as_dict()
            out["symbolic_point"] = {k: str(v) for k, v in sym.point.items()}
        echo_json(out, indent=2)
        return
    kind = "discrete" if not sys_.continuous else "continuous"
    click.echo(f"model {model.name} ({model.time}) from {model_path}")
    click.echo("operating point:")
    click.echo(op.describe())
    if sym is not None:           # the symbolic Jacobians, then the numeric matrices below them
        click.echo("")
        click.echo(sym.latex() if latex else sym.text())
        click.echo("")
    header = f"linearisation ({kind}"
    if Ts is not None:
        header += f", Ts = {Ts:g} s, {sys_.method}"
    elif model.time == "discrete":
        header += f", Ts = {model.Ts:g}"
    click.echo("\n" + header + ")")
    x, u, w, y = sys_.state_names, sys_.input_names, sys_.disturbance_names, sys_.output_names
    for label, M, r, c in (("A", sys_.A, x, x), ("B", sys_.B, x, u), ("E", sys_.E, x, w),
                           ("C", sys_.C, y, x), ("D", sys_.D, y, u)):
        if M.size:
            click.echo(f"{label} =")
            click.echo(_format_matrix(M, r, c))
    delays = getattr(sys_, "input_delays", ())
    if delays:                      # B, D above are the delay-free totals: say where the inputs arrive late
        click.echo(f"input dead times (B and D are the delay-free totals; the delayed parts below), in {model.time_unit}:")
        click.echo(_format_matrix(sys_.B_delayed, x, [f"{d.input}(t-{d.time:g})" for d in delays]))
    rep = sys_.structure_report()
    poles = [f"{p.real:.6g}" if abs(p.imag) < 1e-12 * max(1.0, abs(p)) else f"{p:.6g}" for p in sys_.poles()]
    click.echo(f"poles: {', '.join(poles)}")
    click.echo(f"controllable: {rep['controllable']}, observable: {rep['observable']}")


def _gains_dict(built):
    """The problem's identity and its controller's gains (:meth:`Controller.gains`) as plain lists."""
    return {"problem": built.name, "controller": built.problem.controller.type, "Ts": built.sysd.Ts,
            "states": list(built.sysd.state_names), **built.controller.gains()}


def _print_gains(g):
    import numpy as np
    click.echo(f"problem {g['problem']}: controller {g['controller']}, Ts = {g['Ts']:g}")
    for key, val in g.items():
        if key in ("problem", "controller", "Ts"):
            continue
        if key.endswith("poles"):
            val = ", ".join(f"{re:.6g}{im:+.6g}j" if abs(im) > 1e-12 else f"{re:.6g}" for re, im in val)
        elif isinstance(val, list):
            arr = np.array(val, dtype=float) if val and not isinstance(val[0], str) else val
            val = np.array2string(np.asarray(arr), precision=6, max_line_width=100) if isinstance(arr, np.ndarray) \
                else ", ".join(val)
        click.echo(f"{key}: {val}")


@cli.command()
@click.argument("problem_path", metavar="PROBLEM.toml")
@_strict_option
@json_option("Print one JSON object.")
def gains(problem_path, strict, as_json):
    """Design the problem's controller and print its gains and closed-loop poles.

    An unstable nominal closed loop (the controller on its design model) is named in one warning
    line on stderr, or refused with --strict.
    """
    from .app.problem import build, load_problem

    built = build(load_problem(problem_path))
    _check_stability(problem_path, built.controller, strict)
    g = _gains_dict(built)
    if as_json:
        echo_json(g, indent=2)
    else:
        _print_gains(g)


@cli.command()
@click.argument("problem_path", metavar="PROBLEM.toml")
@click.option("--samples", type=click.IntRange(min=0), default=1000, show_default=True,
              help="Random parameters of the box solved by mpcgen's Python solver (cold) against the bound.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@json_option("Print one JSON object.")
def certify(problem_path, samples, seed, as_json):
    """Certify the QP solver's iterations over the problem's [certify] box (no C needed).

    Partitions the box into the regions where the cold-started solver of the generated C (the dual
    method, or the bound-row method with `[solver] method = "box"`) takes one path and prints the
    largest iteration count of any region: a bound for every parameter of the box.  `mpcgen generate` writes it, checked on the C and with its execution bound, into the
    generated README and JSON.  Exit code 1 when a sampled parameter needs more iterations.
    """
    import numpy as np

    from .app.problem import build, load_problem
    from .certify.certificate import certify_controller
    from .errors import ProblemError
    from .qp.backends import make_solver

    problem = load_problem(problem_path)
    if problem.certify is None:
        raise ProblemError(f"{problem_path}: no [certify] section (the parameter box to certify over)")
    built = build(problem)
    c = problem.certify
    with _progress("{task.description}", transient=True) as bar:
        task = bar.add_task("certifying")

        def step(leaves, open_regions):
            bar.update(task, description=f"certifying: {leaves} regions, {open_regions} open")

        cert = certify_controller(built.controller, c.ranges, max_regions=c.max_regions, time_limit=c.time_limit,
                                  progress=step, where=f"{problem_path}: certify")
    qp = built.controller.qp
    # the certified method's Python reference (the generated C's), cold
    backend = "mpcgen-box" if cert.qp_method == "box" else "mpcgen"
    solver = make_solver(qp, backend, hot=False)
    name = "mpcgen.qp.box" if cert.qp_method == "box" else "mpcgen.qp.solver"
    its = []
    for s in cert.box.sample(samples, seed):
        p = cert.box.p(s)
        _, f, _, _, _ = qp.at(p)
        lo, hi, _ = qp.bounds_at(p)
        its.append(solver.solve(f, lo, hi).iterations)
    observed = int(max(its, default=0))
    above = int(np.sum(np.asarray(its) > cert.max_iterations)) if its else 0
    cert.samples = {"count": samples, "seed": seed, "max_observed": observed, "above_bound": above,
                    "ratio": float(cert.max_iterations / observed) if observed else float("inf"),
                    "solver": f"{name} (Python), cold"}
    d = cert.as_dict()
    d["linear_programs"], d["seconds"] = cert.partition.lps, round(cert.partition.seconds, 2)
    if as_json:
        echo_json(d, indent=2)
    else:
        click.echo(f"{built.name}: at most {d['max_iterations']} QP iterations over the box "
                   f"({d['regions']} regions, {cert.partition.lps} LPs, {cert.partition.seconds:.1f} s)")
        for n, lo, hi in zip(cert.box.names, cert.box.low, cert.box.high):
            click.echo(f"  {n}: [{lo:.6g}, {hi:.6g}]")
        click.echo(f"samples: {samples} (seed {seed}), largest count {observed}, above the bound {above}")
    if above:
        raise SystemExit(1)


def _floats(text, what):
    import numpy as np
    if text is None:
        return None
    try:
        vals = [float(v) for v in text.replace(",", " ").split()]
    except ValueError:
        raise MpcgenError(f"{what} {text!r}: expected numbers separated by commas") from None
    if not vals or not all(np.isfinite(vals)):
        raise MpcgenError(f"{what} {text!r}: expected finite numbers")
    return np.array(vals)


@cli.command()
@click.argument("problem_path", metavar="PROBLEM.toml")
@click.option("--x", "x_text", default=None, metavar="X1,X2,...", help="State (deviation from the operating point).")
@click.option("--r", "r_text", default=None, metavar="R", help="Set point (one value per output, held over the horizon).")
@click.option("--u-prev", "u_text", default=None, metavar="U", help="Previous input (rate bounds).")
@click.option("--sigma", "s_text", default=None, metavar="S", help="Integrator state (optimal GPC with xi).")
@click.option("--d", "d_text", default=None, metavar="D1,...",
              help="Disturbance estimate d^ (offset-free MPC: one per disturbance state).")
@click.option("--xs", "xs_text", default=None, metavar="X1,...",
              help="Steady-state target x_s (offset-free MPC; instead of --r).")
@click.option("--us", "us_text", default=None, metavar="U1,...",
              help="Steady-state target u_s (offset-free MPC; instead of --r).")
@json_option("Print the QP data and solution as JSON.")
def qp(problem_path, x_text, r_text, u_text, s_text, d_text, xs_text, us_text, as_json):
    """Print the problem's QP (H, F, constraint rows) and its solution at one parameter.

    The QP is min 1/2 z'Hz + (F p + f0)'z subject to L p + l0 <= Ac z <= U p + u0.  The text
    prints H, F (and f0 when it is not zero), then every constraint row at p: its kind and channel,
    lo <= Ac z <= hi with the value at the solution, the bound it is active at and its terms, then
    the solution.  --json holds the same (H, F, f0, Ac, L, l0, U, u0 and "rows").

    The parameter p is packed from the options by segment (x, the set points R or r0, u(t-1),
    the integrator state sigma; for the offset-free MPC the disturbance estimate d and the target
    x_s, u_s, or --r, from which the controller's steady-state target computes x_s and u_s with d);
    a segment without its option is zero.
    """
    import numpy as np

    from .app.problem import build, load_problem
    from .qp.backends import solve_at

    built = build(load_problem(problem_path))
    c = built.controller
    qp = getattr(c, "qp", None)
    if qp is None:
        raise MpcgenError(f"{problem_path}: the controller has no QP (add [constraints] to an ogpc or clarke, "
                          "or use mpc)")
    layout = qp.layout
    values = {}
    target = "xs" in layout and getattr(c, "target", None) is not None
    if target and r_text is not None and (xs_text is not None or us_text is not None):
        raise MpcgenError("--r with --xs/--us: give the set point (the steady-state target computes x_s and u_s "
                          "from it and --d) or the target itself, not both")
    for text, option, names in ((x_text, "--x", ("x",)), (r_text, "--r", ("R", "r0", "target_r")),
                                (u_text, "--u-prev", ("u_prev",)), (s_text, "--sigma", ("sigma",)),
                                (d_text, "--d", ("d",)), (xs_text, "--xs", ("xs",)), (us_text, "--us", ("us",))):
        if option == "--r" and target and text is not None:
            r = _floats(text, option)
            nt = c.nt
            if r.size == 1 and nt > 1:
                r = np.repeat(r, nt)
            if r.size != nt:
                raise MpcgenError(f"--r has {r.size} values, expected {nt} (the tracked outputs "
                                  f"{', '.join(c.tracked_names)})")
            values["target_r"] = r
            continue
        v = _floats(text, option)
        if v is None:
            continue
        seg = next((n for n in names if n in layout), None)
        if seg is None:
            raise MpcgenError(f"{option}: this QP has no such parameter; its parameter p holds "
                              f"{', '.join(g.name for g in layout)}")
        size = layout.segment(seg).size
        per = size // layout.segment(seg).repeat
        if seg in ("R", "r0") and v.size == 1 and per > 1:
            v = np.repeat(v, per)
        if v.size not in (size, per):
            raise MpcgenError(f"{option} has {v.size} values, expected {per}"
                              + (f" ({', '.join(layout.segment(seg).names[:per])})" if per < 12 else ""))
        values[seg] = v
    r_target = values.pop("target_r", None)
    if r_target is not None:
        d = values.get("d", np.zeros(layout.segment("d").size))
        values["xs"], values["us"] = c.target(r_target, d)
    p = layout.pack(**values)
    z, info = solve_at(qp, c.solver, p)
    _, f, _, _, _ = qp.at(p)
    lo, hi, _ = qp.bounds_at(p)
    out = qp.as_dict()
    out.update({"p": p.tolist(), "f": f.tolist(), "lo": [str(v) if not np.isfinite(v) else float(v) for v in lo],
                "hi": [str(v) if not np.isfinite(v) else float(v) for v in hi], "z": z.tolist(),
                "status": info["status"], "iterations": info["iterations"], "rate_relaxed": info["rate_relaxed"],
                "unconstrained": qp.unconstrained(p).tolist()})
    u_applied = c.qp_input(z, p)
    u_clamped = (qp.constraints.clip_input(u_applied) if info["solved"] else
                 qp.constraints.clip_fallback(u_applied, p[layout.slice("u_prev")] if "u_prev" in layout else None))
    out["u_applied"] = np.asarray(u_clamped, dtype=float).tolist()
    out["rows"] = _qp_rows(qp, z, lo, hi, built.sysd)
    if as_json:
        echo_json(out)
        return
    click.echo(f"QP of {built.name}: {qp.nz} variables, {qp.nc} rows, {qp.np} parameters")
    click.echo("  min 1/2 z'Hz + (F p + f0)'z  subject to  L p + l0 <= Ac z <= U p + u0")
    click.echo("parameters: " + ", ".join(f"{n} = {v:.6g}" for n, v in zip(qp.p_names, p)))
    z_names, p_names = list(qp.z_names), list(qp.p_names)
    click.echo(f"\nH ({qp.nz} x {qp.nz}) =")
    click.echo(_format_matrix_blocks(qp.H, z_names, z_names))
    click.echo(f"\nF ({qp.nz} x {qp.np}) =")
    click.echo(_format_matrix_blocks(qp.F, z_names, p_names))
    if np.any(qp.f0 != 0):
        click.echo("\nf0 = " + ", ".join(f"{n} = {v:.6g}" for n, v in zip(z_names, qp.f0 + 0.0)))
    click.echo(f"\nconstraint rows at p ({qp.nc}): lo <= Ac z <= hi, the value of Ac z at the solution"
               + ("" if qp.nc else ": none"))
    if qp.nc:
        click.echo(f"  {'row':>3s} {'kind':<6s} {'channel':<8s} {'lo':>12s}    {'Ac z':>12s}    {'hi':<12s} "
                   f"{'':<9s} terms of Ac")
    for row in out["rows"]:
        terms = " ".join(f"{v:+.6g} {n}" for n, v in row["terms"].items())
        lo_t = row["lo"] if isinstance(row["lo"], str) else f"{row['lo']:.6g}"
        hi_t = row["hi"] if isinstance(row["hi"], str) else f"{row['hi']:.6g}"
        click.echo(f"  {row['row']:>3d} {row['kind']:<6s} {row['channel']:<8s} {lo_t:>12s} <= {row['value']:>12.6g} "
                   f"<= {hi_t:<12s} {('active ' + row['active']) if row['active'] else '':<9s} Ac: {terms}")
    click.echo("")
    click.echo(f"status: {info['status']}" + ("" if info["solved"] else
                                               " (the controller applies its fallback: the unconstrained "
                                               "minimiser, clamped)"))
    click.echo("applied input u(t), a deviation from the operating point, clamped as the controller does: " + ", ".join(
        f"{n} = {v:.9g}" for n, v in zip(built.sysd.input_names, out["u_applied"])))
    n_moves = qp.n_moves
    click.echo("solution z:")
    for k, (n, v, u0) in enumerate(zip(qp.z_names, z, out["unconstrained"])):
        # the slacks' unconstrained values (negative, unbounded below) mean nothing: not printed
        click.echo(f"  {n:<18s} {v: .9g}" + (f"   (unconstrained {u0: .6g})" if k < n_moves else ""))


def _with_unit(value, unit):
    import math

    if value is None:
        return "-"
    return f"{value:.6g} {unit}".rstrip() if math.isfinite(value) else f"{value:.6g}"


def _simulate_text(built, res, rm):
    """The lines simulate prints: the run, then the metrics of every output and input (and the aggregate)."""
    tu = res.time_unit
    ynames, unames = res.names["y"], res.names["u"]
    op = ", ".join(f"{n} = {_with_unit(float(v), res.unit('y', j))}" for j, (n, v) in enumerate(zip(ynames, res.op["y"])))
    op += "; " + ", ".join(f"{n} = {_with_unit(float(v), res.unit('u', i))}"
                           for i, (n, v) in enumerate(zip(unames, res.op["u"])))
    lines = [f"problem {built.name}: {len(res.t)} samples of {built.sysd.Ts:g} {tu}, "
             f"{built.problem.simulation.plant} plant; absolute values (operating point {op})"]
    units = rm["per_channel_units"]
    for name, m in rm["outputs"].items():
        j = ynames.index(name)
        seg = m["segment"]
        if seg is None:
            where = "no set-point step (no step metrics)"
        else:
            where = (f"step metrics on {seg['t_start']:g} .. {seg['t_end']:g} {tu}, from the {seg['cause']} "
                     f"({seg['y0']:.6g} -> {seg['target']:.6g}) to the "
                     + ("end of the run" if seg["until"] == "end of the run" else seg["until"]))
            if len(m["segments"]) > 1:
                where += f"; {len(m['segments'])} set-point segments in all (--json lists them)"
        lines.append(f"output {name}" + (f" [{res.unit('y', j)}]" if res.unit("y", j) else "") + f": {where}")
        for k in ("rise_time", "overshoot_pct", "settling_time", "iae", "offset", "abs_offset", "std"):
            lines.append(f"  {k:<16s} {_with_unit(m[k], units['outputs'][name][k])}")
        if m.get("y_outside_pct") is not None:
            lines.append(f"  {'y_outside_pct':<16s} {_with_unit(m['y_outside_pct'], '%')}")
    for name, m in rm["inputs"].items():
        i = unames.index(name)
        lines.append(f"input {name}" + (f" [{res.unit('u', i)}]" if res.unit("u", i) else "") + ":")
        for k in ("u_min", "u_max", "u_range", "u_at_max_pct", "u_at_min_pct", "du_at_bound_pct", "sum_abs_du",
                  "max_abs_du"):
            if k in m and m[k] is not None:
                lines.append(f"  {k:<16s} {_with_unit(m[k], units['inputs'][name].get(k, ''))}")
    if len(ynames) > 1 or len(unames) > 1:
        from .app.scenario import AGGREGATES

        lines.append("aggregate (for ranking):")
        for k, v in rm["metrics"].items():
            lines.append(f"  {k:<16s} {_with_unit(v, rm['units'][k]):<22s} {AGGREGATES[k]}")
    return lines


@cli.command()
@click.argument("problem_path", metavar="PROBLEM.toml")
@click.option("--steps", default=None, metavar="N",
              help="Override the number of samples (at most the problem's [limits] steps).")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              help="Write a figure of the run, every output and input with its bounds, in the format the "
                   "name's suffix says (.png, .svg or .pdf).")
@click.option("--csv", "csv_path", type=click.Path(dir_okay=False), default=None,
              help="Write the trajectories as CSV (headers with units).")
@_strict_option
@json_option("Print t, y, u, r, x, units, events and the metrics of every output and input as JSON.")
def simulate(problem_path, steps, plot_path, csv_path, strict, as_json):
    """Run the problem's closed-loop scenario and print the metrics of every output and input.

    Results are absolute values on the linear and the nonlinear plant alike (the problem file's
    bounds, set points and disturbances are deviations from the operating point); the step metrics
    of an output are computed on the segment from its set-point change to the next event.  An
    unstable nominal closed loop is named in one warning line on stderr (refused with --strict).
    """
    import numpy as np
    from .output import atomic_write_text
    from .app.problem import build, load_problem
    from .app.scenario import AGGREGATES, problem_bounds, run_metrics, run_problem

    if plot_path:                # a bad suffix fails before the run, not after it
        from .app.plots import figure_format

        figure_format(plot_path, "--plot")
    if steps is not None:
        text = steps
        try:
            steps = int(text)
        except ValueError:
            try:
                value = float(text)
            except ValueError:
                raise MpcgenError(f"--steps {text!r}: expected a whole number of samples") from None
            if not (np.isfinite(value) and value == int(value)):
                raise MpcgenError(f"--steps {text!r}: expected a whole number of samples") from None
            steps = int(value)
        if steps < 1:
            raise MpcgenError(f"--steps {text}: expected at least 1 sample")
    built = build(load_problem(problem_path))
    _check_stability(problem_path, built.controller, strict)
    res = run_problem(built, steps)
    bounds = problem_bounds(built.problem, res)
    rm = run_metrics(res, bounds)
    if res.qp_failures:
        first = res.qp_failures[0]
        _warn(f"{problem_path}: the QP was not solved at {len(res.qp_failures)} of {len(res.t)} samples (first at "
              f"t = {res.t[first['k']]:g} {res.time_unit}: {first['status']}); the controller applied its "
              "fallback input there")
    if csv_path:
        def col(prefix, kind):
            return [f"{prefix}_{n}" + (f" [{res.unit(kind, j)}]" if res.unit(kind, j) else "")
                    for j, n in enumerate(res.names[kind])]

        cols = [f"t [{res.time_unit}]"] + col("y", "y") + col("r", "y") + col("u", "u") + col("x", "x") \
            + col("w", "w")
        rows = np.column_stack([res.t, res.y, res.r, res.u, res.x, res.w])
        text = ",".join(cols) + "\n" + "\n".join(",".join(f"{v:.17g}" for v in row) for row in rows) + "\n"
        atomic_write_text(csv_path, text)
    if plot_path:
        from .app.plots import plot_run

        plot_run(res, title=f"{built.name} ({built.problem.simulation.plant} plant)", path=plot_path, bounds=bounds)
    if as_json:
        echo_json({"t": res.t, "y": res.y, "u": res.u, "r": res.r, "x": res.x, "w": res.w, "names": res.names,
                   "units": res.units, "time_unit": res.time_unit, "operating_point": res.op, "bounds": bounds,
                   "events": res.events, "metrics": rm["metrics"], "metric_units": rm["units"],
                   "aggregates": {k: AGGREGATES[k] for k in rm["metrics"]}, "outputs": rm["outputs"],
                   "inputs": rm["inputs"], "activity": rm["activity"], "channel_units": rm["per_channel_units"],
                   "qp_failures": res.qp_failures})
        return
    for line in _simulate_text(built, res, rm):
        click.echo(line)


@cli.command()
@click.argument("problem_path", metavar="PROBLEM.toml")
@click.option("-o", "--out", "out", type=click.Path(file_okay=False), default=None,
              help="Output folder (default: ./generated/NAME in the current folder).")
@click.option("--precision", type=click.Choice(PRECISIONS), default="double", show_default=True)
@click.option("--prefix", default=None, help="C symbol prefix (default: the problem's name).")
@click.option("--target", type=click.Choice(TARGETS), default="host", show_default=True)
@_strict_option
def generate(problem_path, out, precision, prefix, target, strict):
    """Generate standalone C99 for the problem's controller.

    An unstable nominal closed loop is named in one warning line on stderr; with --strict it is
    refused before anything is written.
    """
    from .codegen import generate_problem
    from .codegen.emit import check_prefix

    if prefix is not None:
        check_prefix(prefix, "--prefix")         # the rule of mpcgen.names, named as the option that carries it
    folder = generate_problem(problem_path, out=out, precision=precision, prefix=prefix, target=target,
                              record_out=True,
                              on_built=lambda built: _check_stability(problem_path, built.controller, strict))
    from .folders import controller_metadata

    for w in controller_metadata(folder)[1].get("warnings", []):
        _warn(w)
    click.echo(f"wrote {folder}")


def _is_study_file(path):
    """Whether a TOML file is a study (it names a ``base`` problem and a ``sweep``) rather than a problem."""
    import tomllib

    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError):
        return False       # load_problem reports the error with the file's name
    return "base" in data and "sweep" in data


def _check_file(path):
    """What ``mpcgen check`` reports on one model, problem or study file, as a dict (MpcgenError if it is invalid)."""
    from .plant.loader import load_model
    from pathlib import Path

    text = str(path)
    if text.split(":")[0].endswith(".py"):
        model = load_model(path)
        op = model.equilibrium(exact=False)
        info = {"kind": "model", "name": model.name, "time": model.time, "Ts": model.Ts,
                "time_unit": model.time_unit,
                "states": model.state_names, "inputs": model.input_names,
                "disturbances": model.disturbance_names, "outputs": model.output_names,
                "signals": model.signal_names,
                "delays": [{"name": d.name, "input": d.input, "time": d.time} for d in model.delays],
                "parameters": {p.name: {"value": p.value, "unit": p.unit} for p in model.parameters},
                "equilibrium": op.as_dict()}
    elif Path(text).suffix == ".toml" and _is_study_file(text):
        from .app.problem import build
        from .app.study import expand_runs, load_study, run_problem_of, setting_names

        st, spath, base_data, base_path = load_study(path)
        runs = expand_runs(st)
        for run in runs:   # every setting must give a valid problem whose controller can be designed
            build(run_problem_of(base_data, run["overrides"], run["seed"], str(spath)), base_path)
        info = {"kind": "study", "name": st.name, "base": str(base_path), "mode": st.sweep.mode,
                "fields": {k: len(v) for k, v in st.sweep.fields.items()}, "seeds": st.monte_carlo.seeds,
                "runs": len(runs), "settings": setting_names(runs),
                "metrics": list(st.report.metrics), "extra_figures": list(st.report.extra)}
    elif Path(text).suffix == ".toml":
        from .app.problem import build, load_problem

        from .qp.backends import backend_available

        from .app.problem import generated_name

        problem = load_problem(path)
        generated_name(problem)                  # the name and C prefix generate would use, by the same rule
        ppath = problem.path
        built = build(problem, ppath)
        if problem.simulation is not None:   # the scenario's names, as simulate would check them
            from .app.scenario import scenario_signals

            scenario_signals(built)
        from .app.problem import solver_ignored

        if solver_ignored(problem, built.controller):
            _warn(f"{path}: solver: limit_handling = {problem.controller.limit_handling!r} saturates instead of "
                  "solving a QP, so [solver] is not used")
        if getattr(built.controller, "qp", None) is not None and not backend_available(problem.solver.backend):
            _warn(f"{path}: solver.backend: {problem.solver.backend!r} is not installed here; simulate will fail "
                  "until it is (generate does not need it)")
        qp = getattr(built.controller, "qp", None)
        info = {"kind": "problem", "name": built.name, "model": built.model.name,
                "controller": problem.controller.type, "Ts": built.sysd.Ts,
                "states": list(built.sysd.state_names), "inputs": list(built.sysd.input_names),
                "outputs": list(built.sysd.output_names), "constraints": problem.constraints is not None,
                "qp": None if qp is None else {"variables": qp.nz, "rows": qp.nc, "parameters": qp.np},
                "simulation_steps": None if problem.simulation is None else problem.simulation.steps}
    else:
        raise MpcgenError(f"{path}: expected a model file (.py), a problem file or a study file (.toml)")
    return info


def _print_check(path, info):
    click.echo(f"{path}: ok ({info['kind']} {info['name']})")
    for k, v in info.items():
        if k not in ("kind", "name", "equilibrium", "parameters", "path", "ok"):
            click.echo(f"  {k}: {v}")
    if "parameters" in info:
        click.echo("  parameters: " + ", ".join(f"{n} = {d['value']:g} {d['unit']}".rstrip()
                                                for n, d in info["parameters"].items()))


@cli.command()
@click.argument("paths", nargs=-1, required=True, metavar="FILE...")
@json_option("Print what the file defines as one JSON object (several files: a list of them).")
def check(paths, as_json):
    """Validate model (.py), problem (.toml) or study (.toml with base and sweep) files; print what each defines.

    With several files each is checked and reported (a failing one as `FILE: FAILED` on stdout and its
    one-line error on stderr), and the exit code is 2 if any failed.  With --json, one file gives one
    object and several give a list of objects, each with its "path" and "ok" (a failed one: "error").
    """
    if len(paths) == 1:           # one file: its error is the command's error (one line, exit 2)
        info = {"path": paths[0], "ok": True, **_check_file(paths[0])}
        if as_json:
            echo_json(info, indent=2)
        else:
            _print_check(paths[0], info)
        return
    results, failed = [], 0
    for path in paths:
        try:
            results.append({"path": path, "ok": True, **_check_file(path)})
        except MpcgenError as exc:
            failed += 1
            message = str(exc) if str(exc).startswith(str(path)) else f"{path}: {exc}"
            click.echo(f"mpcgen: error: {message}", err=True)
            results.append({"path": path, "ok": False, "error": message})
            if not as_json:
                click.echo(f"{path}: FAILED")
            continue
        if not as_json:
            _print_check(path, results[-1])
    if as_json:
        echo_json(results, indent=2)
    else:
        click.echo(f"checked {len(paths)} files: {len(paths) - failed} ok, {failed} failed")
    if failed:
        raise SystemExit(2)


@cli.command()
@click.argument("folder", type=click.Path(exists=True, file_okay=False))
@click.option("--problem", "problem_path", default=None, metavar="PROBLEM.toml",
              help="The problem it came from (default: the one recorded in NAME.json, relative to the "
                   "current folder).")
@click.option("--samples", type=click.IntRange(min=1), default=1000, show_default=True)
@click.option("--seed", type=int, default=0, show_default=True)
@json_option("Print the result as JSON.")
def verify(folder, problem_path, samples, seed, as_json):
    """Compile a generated folder and compare it with the Python reference on random inputs.

    The reference is the problem's controller running what the C runs (mpcgen's own QP
    solver, hot-started).  The C passes when every input is within tol * max(1, max |u_ref|) of
    the reference, tol = max(1e-12, 10 eps cond(H)) in double and max(1e-4, 10 eps cond(H)) in
    float (cond(H) = 1 for a closed-form law; mpcgen.reference.tolerance), and, in double, every
    QP takes the same number of iterations; the worst sample, its channel and the iterations
    there are printed, and the samples whose iteration counts or statuses differ (the first five).
    Both run in closed loop, each on its own copy of the design plant, with the same set points and
    input disturbances scaled to the problem (see mpcgen.reference).  The statuses must be equal too.
    A tolerance above 1e-2 (a float QP too ill-conditioned for float) fails at once, in one line.  Then the fault paths random inputs never reach
    (mpcgen.reference.fault_paths): a sensor glitch in closed loop (+-1e307, or 1e38 in float, then NaN
    and Inf, two samples each: ERR_INPUT, the last valid input, nothing carried changed, the
    continuation), the QP's iteration cap (the library rebuilt with
    NAME_QP_MAX_ITER=1: the fallback clamp) and flipped bounds through the setters (refused);
    each must equal the reference and keep every input finite and inside the amplitude bounds.
    Each check prints one line (passed or MISMATCH); the last line is the verdict on all of them,
    `verify FOLDER: ok` or `verify FOLDER: FAILED (...)` naming what failed.  Exit code 1 on a mismatch.
    """
    from pathlib import Path

    from .app.problem import build, load_problem
    from .codegen.pipeline import find_problem_file
    from .compiled import CController
    from .reference import compare, fault_paths

    from .folders import controller_metadata

    folder = Path(folder)
    meta_path, meta = controller_metadata(folder)
    if problem_path is None:
        recorded = meta.get("problem_file")
        if not recorded:
            raise MpcgenError(f"{folder}: made from a controller in Python (no problem file recorded); verify it "
                              "with mpcgen.reference.compare(CController(folder), controller), or pass --problem")
        problem_path = find_problem_file(folder, meta)
        if problem_path is None:
            raise MpcgenError(f"{meta_path}: problem_file {recorded!r} is found neither here nor beside the folder; "
                              "pass --problem PROBLEM.toml")
    built = build(load_problem(problem_path))
    with CController(folder) as c:          # its build folder is removed at the end of the block
        res = compare(c, built.controller, samples=samples, seed=seed, sysd=built.sysd)
        if res.reason:
            if as_json:
                echo_json({"folder": str(folder), **res.as_dict(), "fault_paths": [], "verdict": "FAILED",
                           "failed_checks": ["tolerance"]})
            else:
                click.echo(f"verify {folder}: FAILED ({res.reason})")
            raise SystemExit(1)
        paths = fault_paths(folder, built.controller, seed=seed, sysd=built.sysd)
    failed = (["random samples"] if not res.ok else []) + [f"fault path {pc.name}" for pc in paths if not pc.ok]
    if as_json:
        echo_json({"folder": str(folder), **res.as_dict(), "fault_paths": [p.as_dict() for p in paths],
                   "verdict": "FAILED" if failed else "ok", "failed_checks": failed})
    else:
        # each check's line says passed or MISMATCH; the verdict on all of them is the last line alone
        where = f"worst at sample {res.worst_sample}, input {res.worst_channel}"
        if res.worst_iterations is not None:
            where += f" (QP iterations C {res.worst_iterations[0]}, Python {res.worst_iterations[1]})"

        def named(count, first):
            more = ", ..." if count > len(first) else ""
            return f" (samples {', '.join(map(str, first))}{more})" if first else ""

        its = (f", QP iteration counts differ in {res.iteration_mismatches} samples"
               f"{named(res.iteration_mismatches, res.iteration_mismatch_samples)}") if c.nz is not None else ""
        sts = ""
        if res.status_mismatches:
            pairs = ", ".join(f"{k}: C {a}, Python {b}" for k, (a, b) in
                              zip(res.status_mismatch_samples, res.status_mismatch_values))
            sts = f", statuses differ in {res.status_mismatches} samples ({pairs}" + \
                  (", ...)" if res.status_mismatches > len(res.status_mismatch_samples) else ")")
        resets = f", {res.resets} resets of both loops (the plant left the set points' range)" if res.resets else ""
        click.echo(f"random samples: {samples} in closed loop on the design plant, max relative error "
                   f"{res.max_rel_error:.3g} (tolerance {res.tolerance:.3g}), {where}{its}{sts}{resets}"
                   f": {'passed' if res.ok else 'MISMATCH'}")
        for pc in paths:
            click.echo(f"fault path {pc.name}: {pc.samples} samples, {pc.hits} took it ({pc.detail}); max relative "
                       f"error {pc.max_rel_error:.3g} at sample {pc.worst_sample}, statuses differ in "
                       f"{pc.status_mismatches}, unsafe inputs {pc.unsafe}: {'passed' if pc.ok else 'MISMATCH'}")
        total = 1 + len(paths)
        if failed:
            names = [f for f in failed if not f.startswith("fault path ")]
            fp = [f[len("fault path "):] for f in failed if f.startswith("fault path ")]
            what = "; ".join(names + ([f"fault paths: {', '.join(fp)}"] if fp else []))
            click.echo(f"verify {folder}: FAILED ({len(failed)} of {total} checks mismatch: {what})")
        else:
            click.echo(f"verify {folder}: ok")
    if failed:
        raise SystemExit(1)


@cli.command()
@click.argument("study_path", metavar="STUDY.toml")
@click.option("--out", "out", type=click.Path(file_okay=False), default=None,
              help="Output folder (default: ./generated/studies/NAME in the current folder).")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Local worker processes (default and at most: the CPU count and the number of runs).")
@click.option("--scheduler", default=None, metavar="tcp://HOST:PORT", help="Run on an existing Dask cluster.")
@click.option("--connect-timeout", type=click.FloatRange(min=0, min_open=True), default=10.0, show_default=True,
              metavar="SECONDS", help="How long to wait for the --scheduler.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@json_option("Print the runs' metrics (aggregates, every output and input) as JSON.")
def study(study_path, out, workers, scheduler, connect_timeout, quiet, as_json):
    """Run a sweep of a problem (grid or list, Monte Carlo seeds) and write tables, plots and a report."""
    from pathlib import Path

    from .app.study import load_study, run_study, write_study_outputs

    st, path, _, _ = load_study(study_path)
    out = Path(out) if out else Path("generated") / "studies" / st.name
    if quiet or as_json or _quiet():
        st, runs = run_study(study_path, workers=workers, scheduler=scheduler, connect_timeout=connect_timeout)
    else:
        with _progress(transient=True) as bar:
            task = bar.add_task(f"study {st.name}", total=None)
            st, runs = run_study(study_path, workers=workers, scheduler=scheduler, connect_timeout=connect_timeout,
                                 progress=lambda d, n: bar.update(task, completed=d, total=n))
    write_study_outputs(st, runs, out)
    if as_json:
        echo_json([{"index": r["index"], "setting": r["setting"], "seed": r["seed"], "overrides": r["overrides"],
                    "metrics": r["metrics"], "outputs": r["outputs"], "inputs": r["inputs"]} for r in runs],
                  indent=1)
    else:
        click.echo(f"{len(runs)} runs; wrote {out}/report.md, runs.csv and plots")


@cli.command()
@click.option("--out", "out", type=click.Path(file_okay=False), default=None,
              help="Also write reproduce.md and reproduce.json into this folder.")
@click.option("--sensitivity", is_flag=True,
              help="Also rerun each document's rows with each model parameter scaled by 1.05 and write which rows "
                   "notice (sensitivity.md in --out; minutes).")
@json_option("Print the checks as JSON.")
def reproduce(out, as_json, sensitivity):
    """Recompute every number the four source documents print and say whether it agrees.

    A row agrees within its tolerance, or differs with an explanation whose predicted value is
    asserted, or is not reproduced with mpcgen's own value asserted.  Reproductions (mpcgen against
    a printed result) and consistency checks of the papers (printed numbers against each other) are
    counted apart, each printed quantity once.  Exit code 1 if any row fails: its verdict is not the
    documented one or its assertion does not hold.
    """
    from .app.reproduce import as_dicts, check_out, markdown_table, run_checks, summary, write_report

    if out:
        check_out(out)              # a file of the user's is refused before the long run
    if sensitivity and not out:
        raise click.UsageError("--sensitivity writes sensitivity.md into a folder: give --out DIR")
    checks = run_checks()
    if out:
        write_report(checks, out)
    if sensitivity:
        from .app.reproduce.sensitivity import write_sensitivity

        write_sensitivity(out)
    if as_json:
        echo_json(as_dicts(checks), indent=1)
    else:
        click.echo(markdown_table(checks), nl=False)
        click.echo("\n" + summary(checks))
    failed = [c for c in checks if c.failed]
    if failed:
        for c in failed:
            click.echo(f"mpcgen: reproduce: {c.source}: {c.quantity}: {c.reason}", err=True)
        raise SystemExit(1)


@cli.command()
@click.option("--num", "num_text", default=None, metavar="B_K,...,B_0",
              help="Numerator of G(s), descending powers of s (transfer function -> state space).")
@click.option("--den", "den_text", default=None, metavar="A_N,...,A_0", help="Denominator of G(s), descending powers.")
@click.option("--A", "A_text", default=None, metavar="ROW;ROW", help="A, rows separated by ';' (state space -> G(s)).")
@click.option("--B", "B_text", default=None, metavar="ROW;ROW", help="B (one column), rows separated by ';'.")
@click.option("--C", "C_text", default=None, metavar="ROW", help="C (one row).")
@click.option("--D", "D_text", default=None, metavar="D", help="D (a number; 0 when omitted).")
@click.option("--tf", "tf_text", default=None, metavar="NUM/DEN@TAU, ...; ...",
              help="A matrix of transfer functions with dead times (rows ';', inputs ','; e.g. "
                   "\"12.8/(16.7 1)@1, -18.9/(21 1)@3; 6.6/(10.9 1)@7, -19.4/(14.4 1)@3\") -> a model file.")
@click.option("--out", "out_path", default=None, type=click.Path(dir_okay=False),
              help="With --tf: write the model file here (printed when omitted).")
@click.option("--name", "model_name", default="converted", show_default=True, help="With --tf: the model name.")
@click.option("--time-unit", "time_unit", default="s", show_default=True,
              help="With --tf: the unit of time of s and the dead times.")
@click.option("--Ts", "Ts", default=None, type=float,
              help="With --tf: print the discrete state space at this sampling time instead (zero-order hold, "
                   "the dead times as shift-register states).")
@json_option("Print the result as JSON.")
def convert(num_text, den_text, A_text, B_text, C_text, D_text, tf_text, out_path, model_name, time_unit, Ts,
            as_json):
    """Convert a SISO transfer function to state space or back (Kosaka 2015, section 1.1), or a MIMO
    transfer matrix with dead times to a model file.

    With --num and --den: the controllable canonical form (A, B, C, D) of G(s) (eqs 1.20-1.21,
    and eqs 1.31-1.32 when numerator and denominator have the same degree).  With --A, --B and --C
    (and --D): G(s) = C (sI - A)^-1 B + D (eq 1.12), denominator monic.  The order is at most
    MAX_CONVERT_ORDER (100: a denominator of 101 coefficients, or a 100 x 100 A), and a result
    that overflows (finite input, an infinite or NaN coefficient) is refused.  With --tf: a model
    file (mpcgen.plant.transfer) whose element (i, j) is G_ij with its dead time declared by
    ModelBuilder.delay; with --Ts its zero-order-hold discretisation with the shift registers.
    """
    import numpy as np

    from .plant.lti import controllable_canonical, ss_to_tf

    tf_only = {"--out": out_path is not None, "--name": model_name != "converted", "--time-unit": time_unit != "s",
               "--Ts": Ts is not None}
    if tf_text is not None:
        if any(t is not None for t in (num_text, den_text, A_text, B_text, C_text, D_text)):
            raise MpcgenError("--tf is a transfer matrix of its own; give it without --num/--den/--A/--B/--C/--D")
        _convert_matrix(tf_text, out_path, model_name, time_unit, Ts, as_json)
        return
    given = [k for k, v in tf_only.items() if v]
    if given:
        raise MpcgenError(f"{given[0]} is for --tf (a transfer matrix with dead times) only")

    def matrix(text, what):
        if text is None:
            return None
        rows = [r for r in text.split(";") if r.strip()]
        if not rows:
            raise MpcgenError(f"{what} {text!r}: expected rows of numbers separated by ';'")
        vals = [_floats(r, what) for r in rows]
        if len({v.size for v in vals}) != 1:
            raise MpcgenError(f"{what} {text!r}: the rows have different lengths")
        return np.vstack(vals)

    tf_given = num_text is not None or den_text is not None
    ss_given = any(t is not None for t in (A_text, B_text, C_text, D_text))
    if tf_given == ss_given:
        raise MpcgenError("give either --num and --den (transfer function -> state space) or --A, --B, --C "
                          "(and --D) (state space -> transfer function)")
    if tf_given:
        if num_text is None or den_text is None:
            raise MpcgenError("a transfer function needs both --num and --den")
        num, den = _floats(num_text, "--num"), _floats(den_text, "--den")
        for vals, opt in ((den, "--den"), (num, "--num")):
            if vals.size - 1 > MAX_CONVERT_ORDER:
                raise MpcgenError(f"{opt}: {vals.size:,} coefficients, order {vals.size - 1:,}, beyond the limit of "
                                  f"order {MAX_CONVERT_ORDER} of mpcgen convert")
        with np.errstate(all="ignore"):
            A, B, C, D = controllable_canonical(num, den)
        _finite_result({"A": A, "B": B, "C": C, "D": D}, "--num and --den")
        result = {"A": A.tolist(), "B": B.tolist(), "C": C.tolist(), "D": D.tolist()}
        if as_json:
            echo_json(result, indent=1)
            return
        n = A.shape[0]
        states = [f"x{i + 1}" for i in range(n)]
        click.echo("controllable canonical form (Kosaka 2015, eqs 1.20-1.21, 1.31-1.32)")
        for name, M, rows, cols in (("A", A, states, states), ("B", B, states, ["u"]), ("C", C, ["y"], states),
                                    ("D", D, ["y"], ["u"])):
            click.echo(f"{name} =\n{_format_matrix(M, rows, cols)}")
        return
    for text, opt in ((A_text, "--A"), (B_text, "--B"), (C_text, "--C")):
        if text is None:
            raise MpcgenError(f"state space -> transfer function needs --A, --B and --C; {opt} is missing")
    A = matrix(A_text, "--A")
    if max(A.shape) > MAX_CONVERT_ORDER:
        raise MpcgenError(f"--A: {A.shape[0]} x {A.shape[1]}, beyond the limit of order {MAX_CONVERT_ORDER} of mpcgen "
                          "convert")
    B = matrix(B_text, "--B")
    C = matrix(C_text, "--C")
    D = None if D_text is None else matrix(D_text, "--D")
    if B.shape[0] != A.shape[0] and B.shape[0] == 1 and B.shape[1] == A.shape[0]:
        B = B.T                                  # a column given on one line
    with np.errstate(all="ignore"):
        try:
            num, den = ss_to_tf(A, B, C, D)
        except np.linalg.LinAlgError:           # an overflow inside the conversion (eigenvalues of inf)
            num, den = np.array([np.nan]), np.array([np.nan])
    _finite_result({"num": num, "den": den}, "--A, --B, --C")
    if as_json:
        echo_json({"num": num.tolist(), "den": den.tolist()}, indent=1)
        return
    from .app.reproduce.kosaka import poly_text

    click.echo(f"G(s) = ({poly_text(num)}) / ({poly_text(den)})")
    click.echo(f"num = {num.tolist()}")
    click.echo(f"den = {den.tolist()}")


def _convert_matrix(tf_text, out_path, model_name, time_unit, Ts, as_json):
    """``mpcgen convert --tf``: the model file, or with --Ts the discrete state space, of a transfer matrix."""
    import math
    import pathlib
    import tempfile

    from .output import atomic_write_text
    from .plant.loader import load_model
    from .plant.transfer import model_source, parse_tf_matrix

    matrix = parse_tf_matrix(tf_text)
    text = model_source(matrix, model_name, time_unit, tf_text)
    if out_path is not None:
        out = pathlib.Path(out_path)
        if out.suffix != ".py":
            raise MpcgenError(f"--out {out}: a model file is a Python file (.py)")
        if out.exists() and not out.read_text(errors="replace").startswith(text.split("\n", 1)[0]):
            raise MpcgenError(f"--out {out}: the file exists and was not written by mpcgen convert --tf; "
                              "choose another path or remove it")
        atomic_write_text(out, text)
    if Ts is None:
        if out_path is None:
            click.echo(text, nl=False)
        elif as_json:
            echo_json({"model": str(out_path), "outputs": len(matrix), "inputs": len(matrix[0])}, indent=1)
        else:
            click.echo(f"wrote {out_path}: {len(matrix)} outputs x {len(matrix[0])} inputs")
        return
    if not (math.isfinite(Ts) and Ts > 0):
        raise MpcgenError(f"--Ts {Ts!r}: expected a positive sampling time")
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(out_path) if out_path is not None else pathlib.Path(tmp) / f"{model_name}.py"
        if out_path is None:
            path.write_text(text)
        sysd = load_model(path).linearize().discretize(Ts)
    if as_json:
        echo_json({"A": sysd.A.tolist(), "B": sysd.B.tolist(), "C": sysd.C.tolist(), "D": sysd.D.tolist(),
                   "Ts": Ts, "state_names": list(sysd.state_names), "input_names": list(sysd.input_names),
                   "output_names": list(sysd.output_names)}, indent=1)
        return
    regs = sysd.registers.count if sysd.registers is not None else 0
    click.echo(f"zero-order hold at Ts = {Ts:g} {time_unit}: {sysd.nx} states ({sysd.nx - regs} of the elements, "
               f"{regs} shift registers of the dead times)")
    for name, M, rows, cols in (("A", sysd.A, sysd.state_names, sysd.state_names),
                                ("B", sysd.B, sysd.state_names, sysd.input_names),
                                ("C", sysd.C, sysd.output_names, sysd.state_names),
                                ("D", sysd.D, sysd.output_names, sysd.input_names)):
        click.echo(f"{name} =\n{_format_matrix(M, rows, cols)}")


#: The highest order ``mpcgen convert`` takes (its matrices are dense: order 30,000 would take 7 GB).
MAX_CONVERT_ORDER = 100


def _finite_result(arrays, given):
    """Refuse a conversion whose finite input gave a coefficient that is not finite (an overflow)."""
    import numpy as np

    for name, arr in arrays.items():
        arr = np.asarray(arr, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise MpcgenError(f"{given}: the conversion overflows: {name} has a coefficient that is not finite "
                              f"({arr[~np.isfinite(arr)].ravel()[0]}); scale the coefficients")


@cli.command()
@click.argument("dest", metavar="DIR")
def examples(dest):
    """Copy the shipped models and problem files (with the studies) into DIR.

    Writes DIR/models/*.py with DIR/models/TUTORIAL.md (your own plant, step by step) and
    DIR/problems/*.toml, DIR/problems/studies/*.toml and
    DIR/problems/README.md, the problem files' relative paths intact, so that, for example,
    `mpcgen generate DIR/problems/tank_ogpc.toml` runs from anywhere.  DIR is created when
    missing; a file that exists is never overwritten (one line naming it, exit code 2, nothing
    written).
    """
    from pathlib import Path

    from .shipped import copy_examples

    written = copy_examples(dest)
    click.echo(f"wrote {len(written)} files into {dest}: models/ and problems/ "
               f"(try: mpcgen generate {Path(dest) / 'problems' / 'tank_ogpc.toml'})")


def _bench_problem_paths(problems):
    """The problem files of ``mpcgen bench``: as given, or the defaults (here, else the shipped examples)."""
    from pathlib import Path

    from .bench import DEFAULT_PROBLEMS
    from .shipped import examples_root

    if problems:
        return list(problems)
    root = examples_root()
    return [p if Path(p).is_file() or not (root / p).is_file() else str(root / p) for p in DEFAULT_PROBLEMS]


@cli.command()
@click.argument("problems", nargs=-1, metavar="[PROBLEM.toml ...]")
@click.option("--against", "against", default="osqp,osqp-codegen,daqp,quadprog,proxsuite", show_default=True,
              metavar="LIST", help="Solvers to compare with, separated by commas.")
@click.option("--repeat", type=click.IntRange(min=1), default=5, show_default=True,
              help="Timed repeats of each sequence (per QP the fastest repeat counts).")
@click.option("--steps", type=click.IntRange(min=1), default=None,
              help="Override the number of samples of each problem's scenario.")
@click.option("--footprint/--no-footprint", default=True, show_default=True,
              help="Also measure flash, RAM and stack on a Cortex-M4F for every shipped problem.")
@click.option("--scaling/--no-scaling", default=True, show_default=True,
              help="Also run the scaling table (random plants, m in {1, 2}, N in {10, 30, 60, 100}).")
@click.option("--instances", type=click.IntRange(min=1), default=3, show_default=True,
              help="Random plants per (m, N) of the scaling table.")
@click.option("--out", "out", type=click.Path(file_okay=False), default=None,
              help="Write bench.json and bench.md into this folder.")
@click.option("--workdir", type=click.Path(file_okay=False), default=None,
              help="Keep the generated code and drivers here (default: a temporary folder, removed).")
@json_option("Print the results as one JSON object.")
def bench(problems, against, repeat, steps, footprint, scaling, instances, out, workdir, as_json):
    """Time mpcgen's generated QP solver against OSQP (Python and generated C), DAQP, quadprog, proxsuite.

    On each problem's closed-loop QP sequence (default: the tank and maglev
    problems): median and min-max time per solve, warm and cold, iterations,
    deviation from a reference, instructions per solve (valgrind), ticks,
    flash and RAM on a Cortex-M4F (QEMU), and the speed and size targets (mpcgen/bench/targets.py).  Tools
    that are missing give rows that say "not installed".

    Exit code 1 if a generated solver failed a solve or deviates from the
    reference (max(1e-9 double / 1e-4 float, 10 eps cond(H)) max(1, |z_ref|)); a missed speed target is reported,
    not an error.
    """
    import sys as _sys

    from .bench import ALL_AGAINST, BenchOptions, run_bench
    from .bench.report import print_report, write_report
    from .bench.targets import exactness_failures

    names = [a.strip() for a in against.split(",") if a.strip()]
    for name in names:
        if name not in ALL_AGAINST:
            raise MpcgenError(f"--against {name!r}: unknown solver; expected some of {', '.join(ALL_AGAINST)}")
    paths = _bench_problem_paths(problems)
    from .app.problem import load_problem
    from .bench.report import check_out

    if out:
        check_out(out)              # a bench.md of the user's is refused before anything is timed

    for p in paths:
        load_problem(p)      # a missing or malformed file fails here, before anything is timed
    command = " ".join(["mpcgen bench", *problems, *([f"--against {against}"] if names != list(ALL_AGAINST) else []),
                        f"--repeat {repeat}", *([f"--steps {steps}"] if steps else []),
                        *([] if scaling else ["--no-scaling"]), *([] if footprint else ["--no-footprint"]),
                        *([f"--instances {instances}"] if scaling and instances != 3 else [])])
    options = BenchOptions(against=tuple(names), repeat=repeat, steps=steps, workdir=workdir)
    if as_json or _quiet():
        result = run_bench(paths, options, scaling=scaling, instances=instances, command=command,
                           footprint=footprint)
    else:
        from rich.progress import SpinnerColumn, TextColumn, TimeElapsedColumn

        with _progress(SpinnerColumn(), TextColumn("bench: {task.description}"), TimeElapsedColumn(),
                      transient=True) as bar:
            task = bar.add_task("starting", total=None)
            options.progress = lambda text: bar.update(task, description=text)
            result = run_bench(paths, options, scaling=scaling, instances=instances, command=command,
                               footprint=footprint)
    if out:
        written = write_report(result, out)
    if as_json:
        echo_json(result.as_dict())
    else:
        from rich.console import Console

        console = Console(width=None if _sys.stdout.isatty() else 200)
        print_report(result, console)
        if out:
            click.echo(f"wrote {written[0]} and {written[1]}")
    failures = exactness_failures(result)
    for line in failures:
        click.echo(f"mpcgen: check failed: {line}", err=True)
    if failures:
        raise SystemExit(1)


def main(argv=None):
    """Entry point of the ``mpcgen`` console script."""
    try:
        cli.main(args=argv, prog_name="mpcgen", standalone_mode=True)
    except SystemExit as exc:
        return exc.code
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
