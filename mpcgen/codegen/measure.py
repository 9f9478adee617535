"""Measuring generated code: stack frames on the host, flash, RAM and stack on a Cortex-M4F.

Both compile the folder's ``src/*.c`` with ``-fstack-usage`` through one helper
(:func:`compile_sources`) and apply one worst-stack rule (:func:`worst_stack`).
"""

from __future__ import annotations

from pathlib import Path

from ..errors import CodegenError

__all__ = ["MEASURED_BEGIN", "MEASURED_END", "compile_sources", "worst_stack", "host_stack_report", "m4_footprint",
           "m4_report"]

#: Markers around the README section measured with the host compiler at generation (its numbers
#: depend on the compiler version; the repository test compares the rest of the folder byte for byte).
MEASURED_BEGIN = "<!-- measured at generation: begin -->"
MEASURED_END = "<!-- measured at generation: end -->"


def compile_sources(files, tmp, compiler, what):
    """Write ``files`` into ``tmp`` and compile each ``src/*.c`` with ``-fstack-usage``.

    ``compiler`` is the command and its flags before ``-I``; returns the
    object files and the stack frame of every function (bytes, by name).
    """
    from ..native.compile import CompileFailure, compile_object

    tmp = Path(tmp)
    for rel, text in files.items():
        (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp / rel).write_text(text)
    objs, frames = [], {}
    cc, flags = compiler[0], [*compiler[1:], "-fstack-usage"]
    for rel in sorted(r for r in files if r.startswith("src/") and r.endswith(".c")):
        try:
            obj, su = compile_object(tmp / rel, flags, [tmp / "include", tmp / "src"], cc=cc)
        except CompileFailure as exc:
            raise CodegenError(f"{what} {Path(rel).name} failed:\n{exc.stderr}") from None
        objs.append(obj)
        for line in su.read_text().splitlines():
            where, nbytes = line.split("\t")[:2]
            frames[where.rsplit(":", 1)[-1]] = int(nbytes)
    return objs, frames


#: The solvers' entry points in each precision (``mpcgen_qp_solve``, ``mpcgen_box_solve`` with the suffix of
#: mpcgen_qp_config.h).
SOLVER_ENTRIES = ("mpcgen_qp_solve_d", "mpcgen_qp_solve_f", "mpcgen_box_solve_d", "mpcgen_box_solve_f")


def worst_stack(prefix, frames):
    """``NAME_step``'s frame plus, with a QP, those of ``NAME_solve_qp``, the solver and its largest helper."""
    stack = frames.get(f"{prefix}_step", 0)
    if f"{prefix}_solve_qp" in frames:
        stack += frames[f"{prefix}_solve_qp"] + max(frames.get(e, 0) for e in SOLVER_ENTRIES)
        stack += max((v for k, v in frames.items() if not k.startswith(prefix) and k not in SOLVER_ENTRIES),
                     default=0)
    return stack


def host_stack_report(prefix, files):
    """README section: stack frames from ``cc -O2 -fstack-usage`` (static helpers are inlined or listed)."""
    import shutil
    import subprocess
    import tempfile

    head = f"\n## Stack (host)\n\n{MEASURED_BEGIN}\n"
    tail = f"{MEASURED_END}\n"
    if shutil.which("cc") is None:
        return head + "Not measured: no host C compiler (`cc`) at generation.\n" + tail
    with tempfile.TemporaryDirectory() as tmp:
        _, frames = compile_sources(files, tmp, ["cc", "-std=c99", "-O2"], "compiling for the stack report:")
    version = subprocess.run(["cc", "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    rows = "".join(f"| `{k}` | {v} |\n" for k, v in sorted(frames.items()))
    return (head + f"`-fstack-usage` with `{version}` at `-O2` (bytes per frame; static helpers that are "
            "not listed were inlined):\n\n| function | bytes |\n| --- | --- |\n" + rows +
            f"\nWorst case for one `{prefix}_step` (its frame, plus `solve_qp`, the solver and its largest "
            f"helper when there is a QP): {worst_stack(prefix, frames)} bytes.\n" + tail)


def m4_footprint(prefix, files, ir, real):
    """Flash, RAM and stack of a controller on a Cortex-M4F, measured with arm-none-eabi-gcc.

    Each ``src/*.c`` of ``files`` (relative path -> text) is cross-compiled
    with ``-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -O2
    -fstack-usage``; ``arm-none-eabi-size`` gives text, data and bss.

    Returns
    -------
    dict or None
        ``flash`` (text + data), ``ram`` (workspace + data + bss),
        ``workspace``, ``text``, ``data``, ``bss`` and ``stack`` (the frame of
        ``NAME_step`` plus, with a QP, those of ``NAME_solve_qp``, the solver and
        its largest helper), in bytes; None when the toolchain is missing.
    """
    import shutil
    import subprocess
    import tempfile

    from .ir import workspace_bytes

    if shutil.which("arm-none-eabi-gcc") is None or shutil.which("arm-none-eabi-size") is None:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        objs, frames = compile_sources(
            files, tmp, ["arm-none-eabi-gcc", "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16",
                         "-O2", "-std=c99"], "cross-compiling for the Cortex-M4F:")
        res = subprocess.run(["arm-none-eabi-size", "-B", *map(str, objs)], capture_output=True, text=True)
    text = data = bss = 0
    for line in res.stdout.splitlines()[1:]:
        parts = line.split()
        text, data, bss = text + int(parts[0]), data + int(parts[1]), bss + int(parts[2])
    stack = worst_stack(prefix, frames)
    ws = workspace_bytes(ir, real)
    return {"flash": text + data, "ram": ws + data + bss, "workspace": ws, "text": text, "data": data, "bss": bss,
            "stack": stack}


def m4_report(prefix, files, ir, real):
    """README section: flash, RAM and stack of the controller on a Cortex-M4F (:func:`m4_footprint`)."""
    head = "\n## Cortex-M4F (QEMU mps2-an386)\n\n"
    how = ("`make -C qemu run` cross-compiles with `arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb "
           "-mfloat-abi=hard -mfpu=fpv4-sp-d16 -O2` and runs the test vectors under "
           "`qemu-system-arm -M mps2-an386 -nographic -semihosting`; the runner compares its inputs with the "
           "Python reference's (in `qemu/vectors.h` and `qemu/expected.json`) to the tolerance of `mpcgen verify`, "
           "prints the largest relative error and exits with status 1 on a mismatch.\n")
    fp = m4_footprint(prefix, files, ir, real)
    if fp is None:
        return head + how + "\nFlash and RAM: not measured (arm-none-eabi-gcc was not installed at generation).\n"
    return (head + how + "\n| what | bytes |\n| --- | --- |\n"
            f"| flash (code + constant data: text + data) | {fp['flash']} |\n"
            f"| RAM (workspace {fp['workspace']} + data + bss) | {fp['ram']} |\n"
            f"| stack of `{prefix}_step` (-fstack-usage{', with the QP solver' if ir.qp is not None and ir.qp.nc else ''}) "
            f"| {fp['stack']} |\n")
