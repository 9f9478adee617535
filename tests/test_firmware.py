"""The generated folders in a firmware build: a parent CMake project cross-compiles two controllers (different
prefixes, one of them a QP controller) into one Cortex-M4F ELF, which runs under QEMU (mps2-an386) and gives the
inputs of the Python reference; a C++ file includes both public headers."""

import json
import subprocess

import numpy as np
import pytest

from conftest import ROOT, require_tool
from mpcgen.codegen import generate

#: (problem, prefix): a QP controller and a closed-form one, both in double.
CONTROLLERS = (("tank_ogpc_constrained", "fwq"), ("tank_ogpc", "fwg"))

TOOLCHAIN = """\
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)
set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)
set(CMAKE_C_FLAGS_INIT "-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16")
set(CMAKE_EXE_LINKER_FLAGS_INIT "-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16")
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
"""

PARENT = """\
cmake_minimum_required(VERSION 3.13)
project(firmware C)
add_subdirectory({q} {q})
add_subdirectory({g} {g})
add_executable(firmware.elf main.c run_{q}.c run_{g}.c {q}/qemu/startup.c)
target_compile_options(firmware.elf PRIVATE -Wall -Wextra -Werror)
target_link_libraries(firmware.elf PRIVATE mpcgen::{q} mpcgen::{g} c rdimon)
target_link_options(firmware.elf PRIVATE -nostartfiles -T${{CMAKE_CURRENT_SOURCE_DIR}}/{q}/qemu/link.ld
                    --specs=rdimon.specs -Wl,--gc-sections)
"""

RUN = """\
#include <stdio.h>
#include "{p}.h"
#include "{p}/qemu/vectors.h"

void run_{p}(void);

static {p}_workspace ws;

void run_{p}(void)
{{
    int k, i;
    {p}_real u[{P}_NU];
    {p}_init(&ws);
    for (k = 0; k < VEC_STEPS; ++k) {{
        if ({p}_step(&ws, &vec_meas[k * {P}_NMEAS], &vec_r[k * {P}_NR], u) != {P}_OK) {{
            printf("error {p} %d\\n", k);
        }}
        printf("{p} %d", k);
        for (i = 0; i < {P}_NU; ++i) {{
            printf(" %.17g", (double)u[i]);
        }}
        printf("\\n");
    }}
}}
"""

MAIN = """\
#include <stdio.h>
void run_{q}(void);
void run_{g}(void);

int main(void)
{{
    run_{q}();
    run_{g}();
    printf("done\\n");
    return 0;
}}
"""

CXX = """\
#include "{q}.h"
#include "{g}.h"

int main()
{{
    static {q}_workspace wq;
    static {g}_workspace wg;
    const {q}_real x_op[{Q}_NX] = {Q}_X_OP;
    {q}_init(&wq);
    {g}_init(&wg);
    (void)x_op;
    return ({q}_workspace_size() > 0 && {g}_workspace_size() > 0 && {Q}_TS > 0) ? 0 : 1;
}}
"""


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    root = tmp_path_factory.mktemp("firmware")
    for name, prefix in CONTROLLERS:
        generate(ROOT / "problems" / f"{name}.toml", out=root / prefix, prefix=prefix, target="cortex-m4-qemu")
    return root


def test_two_controllers_in_one_cortex_m4_firmware(folders):
    for tool in ("cmake", "arm-none-eabi-gcc", "qemu-system-arm"):
        require_tool(tool)
    (q, _), (g, _) = ((p, n) for n, p in CONTROLLERS)
    (folders / "toolchain.cmake").write_text(TOOLCHAIN)
    (folders / "CMakeLists.txt").write_text(PARENT.format(q=q, g=g))
    (folders / "main.c").write_text(MAIN.format(q=q, g=g))
    for p in (q, g):
        (folders / f"run_{p}.c").write_text(RUN.format(p=p, P=p.upper()))
    build = folders / "build"
    conf = subprocess.run(["cmake", "-S", str(folders), "-B", str(build), "-G", "Unix Makefiles",
                           f"-DCMAKE_TOOLCHAIN_FILE={folders / 'toolchain.cmake'}", "-DCMAKE_BUILD_TYPE=Release"],
                          capture_output=True, text=True, timeout=120)
    assert conf.returncode == 0, conf.stdout + conf.stderr
    make = subprocess.run(["cmake", "--build", str(build), "-j", "2"], capture_output=True, text=True, timeout=300)
    assert make.returncode == 0, make.stdout + make.stderr
    # the demos are not part of a parent project's build; the solver is compiled once
    assert not list(build.rglob("*_demo"))
    objects = [p.name for p in build.rglob("mpcgen_qp.c.o*") if p.suffix in (".o", ".obj")]
    assert len(objects) == 1, objects
    run = subprocess.run(["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-semihosting", "-kernel",
                          str(build / "firmware.elf")], capture_output=True, text=True, timeout=120)
    lines = run.stdout.strip().splitlines()
    assert run.returncode == 0 and lines and lines[-1] == "done", run.stdout[-500:] + run.stderr
    assert not [line for line in lines if line.startswith("error")]
    for p in (q, g):
        got = np.array([[float(v) for v in line.split()[2:]] for line in lines if line.split()[0] == p])
        expected = np.array(json.loads((folders / p / "qemu" / "expected.json").read_text())["u"])
        assert got.shape == expected.shape, p
        rel = np.max(np.abs(got - expected)) / max(1.0, np.max(np.abs(expected)))
        assert rel < 1e-12, (p, rel)


def test_both_headers_compile_as_cxx(folders, tmp_path):
    require_tool("g++")
    (q, _), (g, _) = ((p, n) for n, p in CONTROLLERS)
    src = tmp_path / "both.cpp"
    src.write_text(CXX.format(q=q, g=g, Q=q.upper()))
    res = subprocess.run(["g++", "-std=c++11", "-Wall", "-Wextra", "-Werror", "-fsyntax-only",
                          "-I", str(folders / q / "include"), "-I", str(folders / g / "include"), str(src)],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr


def test_cxx_program_links_both_controllers(folders, tmp_path):
    """The extern "C" guards: a C++ program calls both controllers compiled as C."""
    for tool in ("g++", "cc"):
        require_tool(tool)
    (q, _), (g, _) = ((p, n) for n, p in CONTROLLERS)
    src = tmp_path / "both.cpp"
    src.write_text(CXX.format(q=q, g=g, Q=q.upper()))
    objs = []
    for p in (q, g):
        for c in sorted((folders / p / "src").glob("*.c")):
            if c.name == "mpcgen_qp.c" and p != q:
                continue
            obj = tmp_path / f"{p}_{c.stem}.o"
            res = subprocess.run(["cc", "-std=c99", "-O1", "-c", "-I", str(folders / p / "include"), "-I",
                                  str(folders / p / "src"), str(c), "-o", str(obj)], capture_output=True, text=True)
            assert res.returncode == 0, res.stderr
            objs.append(str(obj))
    exe = tmp_path / "both"
    res = subprocess.run(["g++", "-Wall", "-Wextra", "-Werror", "-I", str(folders / q / "include"), "-I",
                          str(folders / g / "include"), str(src), *objs, "-o", str(exe), "-lm"],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert subprocess.run([str(exe)], timeout=30).returncode == 0


def test_standalone_cmake_builds_the_demo_and_installs_the_public_api(folders, tmp_path):
    for tool in ("cmake", "cc"):
        require_tool(tool)
    q = CONTROLLERS[0][1]
    build, prefix = tmp_path / "build", tmp_path / "prefix"
    conf = subprocess.run(["cmake", "-S", str(folders / q), "-B", str(build), f"-DCMAKE_INSTALL_PREFIX={prefix}"],
                          capture_output=True, text=True, timeout=120)
    assert conf.returncode == 0, conf.stdout + conf.stderr
    make = subprocess.run(["cmake", "--build", str(build), "-j", "2"], capture_output=True, text=True, timeout=300)
    assert make.returncode == 0, make.stdout + make.stderr
    run = subprocess.run([str(build / f"{q}_demo")], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0 and len(run.stdout.splitlines()) == 60
    inst = subprocess.run(["cmake", "--install", str(build)], capture_output=True, text=True, timeout=60)
    assert inst.returncode == 0, inst.stdout + inst.stderr
    headers = sorted(p.name for p in prefix.rglob("*.h"))
    assert headers == [f"{q}.h", f"{q}_config.h"]          # the public API only: no data, no solver internals
    assert {p.name for p in prefix.rglob("*.a")} == {f"lib{q}.a", "libmpcgen_qp_double.a"}
