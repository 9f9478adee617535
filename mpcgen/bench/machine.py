"""Which machine and tools the numbers came from.

Absolute times mean nothing without the machine, so every report carries
:func:`machine_info`: the CPU model (``lscpu``, else ``/proc/cpuinfo``, else
:func:`platform.processor`), core count, OS, the C compilers' versions and
the versions of the Python QP packages.
"""

from __future__ import annotations

import os
import platform
import shutil
import subprocess

__all__ = ["machine_info", "tool_version", "cpu_model"]


def tool_version(tool):
    """First line of ``TOOL --version`` (None if the tool is absent)."""
    if shutil.which(tool) is None:
        return None
    try:
        res = subprocess.run([tool, "--version"], capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.SubprocessError):
        return None
    lines = (res.stdout or res.stderr).strip().splitlines()
    return lines[0].strip() if lines else None


def cpu_model():
    """The CPU's model name."""
    if shutil.which("lscpu"):
        try:
            res = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=20,
                                 env={**os.environ, "LC_ALL": "C"})
            for line in res.stdout.splitlines():
                if line.startswith("Model name:"):
                    return line.split(":", 1)[1].strip()
        except (OSError, subprocess.SubprocessError):
            pass
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def _package_version(name):
    from importlib import metadata

    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def machine_info():
    """The machine and tool versions, as a dict for JSON and report headers."""
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "machine": platform.machine(),
        "processor": platform.processor(),
        "system": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
        "gcc": tool_version("gcc"),
        "arm-none-eabi-gcc": tool_version("arm-none-eabi-gcc"),
        "qemu-system-arm": tool_version("qemu-system-arm"),
        "valgrind": tool_version("valgrind"),
        "packages": {n: _package_version(n) for n in ("mpcgen", "numpy", "osqp", "daqp", "quadprog",
                                                       "qpsolvers", "proxsuite")},
    }
