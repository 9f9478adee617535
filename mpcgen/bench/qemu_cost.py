"""Deterministic cost per solve on a Cortex-M4F emulated by QEMU, and flash and RAM.

A generated folder (the QP API of :mod:`mpcgen.bench.c_driver`) is
cross-compiled with ``arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb
-mfloat-abi=hard -mfpu=fpv4-sp-d16 -O2`` together with a runner that holds
the parameter sequence in flash, and run under

    qemu-system-arm -M mps2-an386 -nographic -semihosting -icount shift=0

The runner reads SysTick (processor clock, 25 MHz on this board) before and
after each solve.  With ``-icount shift=0`` QEMU advances its virtual clock
by 1 ns per emulated instruction, so the counts are deterministic: they are
**emulated instruction-clock ticks, not cycles** (one tick = 40 emulated
instructions; the Cortex-M4F's real cycle count also depends on its
pipeline, flash wait states and FPU latencies).  Flash (text + data) and RAM
(workspace + data + bss) of the controller's own objects come from
``arm-none-eabi-size``; the stack of ``NAME_solve_qp`` from
``-fstack-usage``.

The start-up code (vector table; a reset handler that enables the FPU in
CPACR at 0xE000ED88, copies .data, clears .bss and calls
``initialise_monitor_handles()`` and ``main``; empty ``_init``/``_fini``)
and the linker script are those of the board in ``mpcgen/codegen/templates``.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from .c_driver import folder_precision, folder_prefix
from .native import BenchError
from .rows import RunData

__all__ = ["QemuCost", "qemu_missing", "TOOLS", "ARCH", "TICK_NOTE", "SYSTICK_HZ"]

TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-size", "qemu-system-arm")
ARCH = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"]
SYSTICK_HZ = 25e6
TICK_NOTE = ("emulated instruction-clock ticks, not cycles: SysTick at 25 MHz under qemu -icount shift={shift} "
             "(1 tick = {ipt:g} emulated instructions)")

_STARTUP = r"""/* startup.c: mps2-an386 (Cortex-M4F) start-up for the bench runner (written by mpcgen bench). */
#include <stdint.h>
extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
extern int main(void);
extern void initialise_monitor_handles(void);
void Reset_Handler(void);
void Default_Handler(void);
void Default_Handler(void) { for (;;) { } }
__attribute__((section(".isr_vector"), used))
static void (*const vectors[16])(void) = {
    (void (*)(void))(&_estack), Reset_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, 0, 0, 0, 0,
    Default_Handler, Default_Handler, 0, Default_Handler, Default_Handler,
};
void _init(void);
void _fini(void);
void _init(void) { }
void _fini(void) { }
void Reset_Handler(void)
{
    uint32_t *src = &_sidata, *dst = &_sdata;
    volatile uint32_t *cpacr = (volatile uint32_t *)0xE000ED88u;
    *cpacr |= (0xFu << 20);          /* CP10/CP11: the FPU */
    __asm volatile ("dsb\n isb");
    while (dst < &_edata) { *dst++ = *src++; }
    for (dst = &_sbss; dst < &_ebss; ) { *dst++ = 0u; }
    initialise_monitor_handles();
    (void)main();
    __asm volatile ("mov r0, #0x18\n ldr r1, =0x20026\n bkpt 0xab");   /* SYS_EXIT */
    for (;;) { }
}
"""

_LINK = """/* link.ld: mps2-an386, 4 MiB code at 0, 4 MiB SRAM at 0x20000000. */
MEMORY { FLASH (rx) : ORIGIN = 0x00000000, LENGTH = 4M
         RAM (rwx) : ORIGIN = 0x20000000, LENGTH = 4M }
_estack = ORIGIN(RAM) + LENGTH(RAM);
ENTRY(Reset_Handler)
SECTIONS {
  .isr_vector : { KEEP(*(.isr_vector)) } > FLASH
  .text : { *(.text*) *(.rodata*) . = ALIGN(4); } > FLASH
  .ARM.exidx : { *(.ARM.exidx*) } > FLASH
  _sidata = LOADADDR(.data);
  .data : { _sdata = .; *(.data*) . = ALIGN(4); _edata = .; } > RAM AT > FLASH
  .bss : { _sbss = .; *(.bss*) *(COMMON) . = ALIGN(4); _ebss = .; } > RAM
  end = .; _end = .;
  __end__ = .;
}
"""

_RUNNER = r"""/* runner.c: SysTick around each @P@_solve_qp on the sequence in seq.h (written by mpcgen bench). */
#include <stdint.h>
#include <stdio.h>
#include "@P@.h"
#include "seq.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)

static @P@_workspace ws;
static @P@_real p[SEQ_NP > 0 ? SEQ_NP : 1];
static @P@_real z[@U@_NZ];

int main(void)
{
    int k, i, mode;
    printf("ws %u\n", (unsigned)sizeof(@P@_workspace));
    SYST_RVR = 0x00FFFFFFu;
    SYST_CVR = 0u;
    SYST_CSR = 5u;              /* enable, processor clock, no interrupt */
    @P@_init(&ws);
    for (mode = 0; mode < 2; ++mode) {
        @P@_qp_forget(&ws);
        for (k = 0; k < SEQ_K; ++k) {
            uint32_t t0, t1;
            int st;
            for (i = 0; i < SEQ_NP; ++i) { p[i] = (@P@_real)seq_p[k * SEQ_NP + i]; }
            if (mode) { @P@_qp_forget(&ws); }
            t0 = SYST_CVR;
            st = (int)@P@_solve_qp(&ws, p, z);
            t1 = SYST_CVR;
            printf("%c %d %lu %d %d", mode ? 'c' : 'w', k, (unsigned long)((t0 - t1) & 0x00FFFFFFu),
                   (int)ws.qp_iter, st);
            for (i = 0; i < @U@_NZ; ++i) { printf(" %.17g", (double)z[i]); }
            printf("\n");
        }
    }
    printf("done\n");
    return 0;
}
"""


def qemu_missing():
    """The tools of :data:`TOOLS` that are not on the PATH."""
    return [t for t in TOOLS if shutil.which(t) is None]


def _seq_header(P):
    P = np.atleast_2d(P)
    vals = [repr(float(v)) for v in P.ravel()] or ["0.0"]
    body = ",\n    ".join(", ".join(vals[i:i + 6]) for i in range(0, len(vals), 6))
    return (f"/* seq.h: the parameter sequence (written by mpcgen bench). */\n"
            f"#define SEQ_K {P.shape[0]}\n#define SEQ_NP {P.shape[1]}\n"
            f"static const double seq_p[{max(P.size, 1)}] = {{\n    {body}\n}};\n")


def _run(cmd, what, cwd=None, timeout=600):
    try:
        res = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, cwd=cwd, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise BenchError(f"{what} timed out after {timeout} s") from None
    if res.returncode != 0:
        raise BenchError(f"{what} failed ({' '.join(map(str, cmd))}):\n{(res.stderr or res.stdout).strip()[-2000:]}")
    return res


class QemuCost:
    """A generated folder on the emulated Cortex-M4F: size and ticks per solve.

    Parameters
    ----------
    folder : str or Path
        Folder with ``include/NAME.h`` and ``src/*.c`` (the QP API).
    seq : QPSequence
    workdir : str or Path, optional
    shift : int
        QEMU's ``-icount shift`` (0: one emulated instruction per ns).

    Attributes
    ----------
    prefix, precision : str
    sizes : dict
        ``flash``, ``ram``, ``workspace``, ``text``, ``data``, ``bss``,
        ``stack`` (bytes; stack None when unknown).
    """

    def __init__(self, folder, seq, workdir=None, shift=0):
        missing = qemu_missing()
        if missing:
            raise BenchError(f"not installed: {', '.join(missing)}")
        self.folder = Path(folder)
        self.seq = seq
        self.shift = int(shift)
        self.prefix = folder_prefix(self.folder)
        self.precision = folder_precision(self.folder, self.prefix)
        work = Path(workdir) if workdir is not None else Path(tempfile.mkdtemp(prefix="mpcgen_bench_m4_"))
        self.work = work / f"m4_{self.prefix}_{self.precision}"
        self.work.mkdir(parents=True, exist_ok=True)
        self.elf = self._build()
        self.note = TICK_NOTE.format(shift=self.shift, ipt=self.instructions_per_tick)

    @property
    def instructions_per_tick(self):
        """Emulated instructions per SysTick tick (1 instruction = 2**shift ns)."""
        return 1e9 / (2 ** self.shift) / SYSTICK_HZ

    def _build(self):
        w, p = self.work, self.prefix
        (w / "startup.c").write_text(_STARTUP)
        (w / "link.ld").write_text(_LINK)
        (w / "seq.h").write_text(_seq_header(self.seq.P))
        (w / "runner.c").write_text(_RUNNER.replace("@P@", p).replace("@U@", p.upper()))
        cc = ["arm-none-eabi-gcc", *ARCH, "-O2", "-std=c99"]
        inc = [f"-I{self.folder / 'include'}", f"-I{self.folder / 'src'}"]
        objs = []
        for src in sorted((self.folder / "src").glob("*.c")):
            obj = w / f"ctl_{src.stem}.o"
            _run([*cc, "-fstack-usage", *inc, "-c", src, "-o", obj], f"cross-compiling {src.name}", cwd=w)
            objs.append(obj)
        _run([*cc, *inc, "-I.", "-c", "runner.c", "-o", "runner.o"], "cross-compiling the runner", cwd=w)
        _run([*cc, "-c", "startup.c", "-o", "startup.o"], "cross-compiling the start-up code", cwd=w)
        elf = w / "runner.elf"
        _run([*cc, "-nostartfiles", "-T", "link.ld", "--specs=rdimon.specs", "startup.o", "runner.o", *objs,
              "-o", elf, "-lm", "-lc", "-lrdimon"], "linking the runner", cwd=w)
        res = _run(["arm-none-eabi-size", "-B", *objs], "arm-none-eabi-size")
        text = data = bss = 0
        for line in res.stdout.splitlines()[1:]:
            parts = line.split()
            text, data, bss = text + int(parts[0]), data + int(parts[1]), bss + int(parts[2])
        stack = None
        for su in w.glob("ctl_*.su"):
            for line in su.read_text().splitlines():
                if f"{p}_solve_qp\t" in line or line.split("\t")[0].endswith(f":{p}_solve_qp"):
                    stack = int(line.split("\t")[1])
        self.sizes = {"text": text, "data": data, "bss": bss, "flash": text + data, "stack": stack}
        return elf

    def run(self, timeout=900):
        """Run the sequence (warm pass, then cold) under QEMU.

        Returns
        -------
        dict
            ``{"warm": RunData, "cold": RunData}`` with ``times`` holding
            ticks (not seconds); also fills ``sizes["workspace"]`` and
            ``sizes["ram"]``.
        """
        cmd = ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-semihosting", "-icount",
               f"shift={self.shift}", "-kernel", self.elf]
        res = _run(cmd, "qemu-system-arm", timeout=timeout)
        lines = res.stdout.strip().splitlines()
        if not lines or lines[-1].strip() != "done":
            raise BenchError(f"the runner did not finish under QEMU:\n{res.stdout[-1000:]}{res.stderr[-1000:]}")
        K, nz = len(self.seq), self.seq.nz
        ws = None
        rows = {"w": [], "c": []}
        for line in lines[:-1]:
            parts = line.split()
            if parts[0] == "ws":
                ws = int(parts[1])
            elif parts[0] in rows:
                rows[parts[0]].append([float(v) for v in parts[1:]])
        out = {}
        for code, name in (("w", "warm"), ("c", "cold")):
            arr = np.array(rows[code], dtype=float).reshape(-1, 4 + nz)
            if arr.shape[0] != K:
                raise BenchError(f"the runner printed {arr.shape[0]} {name} solves, expected {K}")
            out[name] = RunData(times=arr[:, 1], iterations=arr[:, 2], z=arr[:, 4:], ok=arr[:, 3] == 0)
        self.sizes["workspace"] = ws
        self.sizes["ram"] = (ws or 0) + self.sizes["data"] + self.sizes["bss"]
        return out
