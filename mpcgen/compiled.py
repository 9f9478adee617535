"""Compile a generated folder and call it from Python (tests, verification, benchmarks).

:func:`build_library` compiles ``src/*.c`` into a shared library with the
strict flags of the generated code and checks the compiler's return code
(showing its errors); :class:`CController` loads it with ctypes and offers
the same ``step`` as the Python controller, and for the QP controllers
``solve_qp``, ``qp_forget`` and the bound setters; for the self-tuning GPC
``theta`` (the estimate) and the feedback cut of ``step(..., feedback=False)``.
"""

from __future__ import annotations

import ctypes
import shutil
import tempfile
from pathlib import Path

import numpy as np

from .errors import MpcgenError, BuildError
from .folders import controller_metadata
from .native.compile import CompileFailure, compile_object, link

__all__ = ["BuildError", "STRICT_FLAGS", "build_library", "CController", "header_description", "checked_metadata"]

STRICT_FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-Wconversion", "-Wshadow", "-Wfloat-equal"]


def build_library(folder, out_dir=None, cc="cc", opt="-O2", extra_flags=()):
    """Compile a generated folder into a shared library.

    Parameters
    ----------
    folder : str or Path
        A folder written by :func:`mpcgen.codegen.generate`.
    out_dir : str or Path, optional
        Where the library goes (by default a new temporary folder, which the caller then owns and
        removes; :class:`CController` builds into a folder of its own and removes it).
    cc : str
        The compiler.
    opt : str
        Optimisation flag.
    extra_flags : sequence of str
        More flags (e.g. sanitizers).

    Returns
    -------
    Path
        The shared library.
    """
    folder = Path(folder)
    meta = checked_metadata(folder)
    prefix = meta["prefix"]
    if shutil.which(cc) is None:
        raise BuildError(f"C compiler {cc!r} not found")
    out_dir = Path(out_dir) if out_dir is not None else Path(tempfile.mkdtemp(prefix="mpcgen_build_"))
    lib = out_dir / f"lib{prefix}.so"
    sources = sorted((folder / "src").glob("*.c"))
    flags = [*STRICT_FLAGS, opt, "-fPIC", *extra_flags]
    includes = [folder / "include", folder / "src"]
    try:
        objs = [compile_object(s, flags, includes, cc=cc)[0] for s in sources]
        link(objs, lib, flags=[*flags, "-shared"], cc=cc)
    except CompileFailure as exc:
        raise BuildError(f"compiling {folder} failed ({' '.join(exc.command)}):\n{exc.stderr}") from None
    return lib


#: The sizes of ``NAME.json`` that :class:`CController` uses, each the header's macro ``NAME_<KEY.upper()>``.
_SIZE_KEYS = ("nx", "nu", "ny", "N", "nr", "nmeas", "nz", "np", "nc", "ntheta", "nd", "nxa")


def header_description(folder, prefix):
    """What the generated header says about the C: its dimension macros, precision and measurement.

    The header ``include/NAME.h`` and ``include/NAME_config.h`` are what the library is compiled
    from, so their values are the C's, whatever ``NAME.json`` says.

    Parameters
    ----------
    folder : str or Path
        A generated folder.
    prefix : str
        Its prefix.

    Returns
    -------
    dict
        ``sizes`` (JSON key to value, for the macros the header defines), ``precision``
        (``"double"`` or ``"float"``) and ``measures`` (``"state"``, ``"output"`` or ``None``).

    Raises
    ------
    BuildError
        A header is missing or does not define the precision, in one line naming the file.
    """
    import re

    folder = Path(folder)
    header = folder / "include" / f"{prefix}.h"
    config = folder / "include" / f"{prefix}_config.h"
    texts = {}
    for path in (header, config):
        try:
            texts[path] = path.read_text(encoding="utf-8", errors="replace")
        except OSError as exc:
            raise BuildError(f"{folder}: cannot read {path.relative_to(folder)} ({exc.strerror or exc}); regenerate "
                             "the folder with mpcgen generate") from None
    up = re.escape(prefix.upper())
    sizes = {}
    for key in _SIZE_KEYS:
        m = re.search(rf"^\s*#\s*define\s+{up}_{key.upper()}\s+\(?\s*(\d+)\s*\)?\s*(?:/\*.*)?$", texts[header],
                      re.MULTILINE)
        if m:
            sizes[key] = int(m.group(1))
    m = re.search(rf"^\s*typedef\s+(double|float)\s+{re.escape(prefix)}_real\s*;", texts[config], re.MULTILINE)
    if not m:
        raise BuildError(f"{config}: defines no {prefix}_real as double or float; regenerate the folder with "
                         "mpcgen generate")
    measures = None
    for what in ("STATE", "OUTPUT"):
        if re.search(rf"^\s*#\s*define\s+{up}_MEASURES_{what}\s+1\b", texts[header], re.MULTILINE):
            measures = what.lower()
    return {"sizes": sizes, "precision": m.group(1), "measures": measures}


def checked_metadata(folder):
    """``NAME.json`` of a generated folder, checked against the C it describes.

    The sizes, the precision and the measurement that :class:`CController` uses to size the
    buffers it passes to the C are compared with the generated header's
    (:func:`header_description`): a ``NAME.json`` that disagrees would make the C read or write
    beyond those buffers, or compare nothing.

    Parameters
    ----------
    folder : str or Path

    Returns
    -------
    dict
        The metadata.

    Raises
    ------
    BuildError
        A disagreement, in one line naming the folder, the field, the JSON's value and the C's.
    """
    folder = Path(folder)
    try:
        path, meta = controller_metadata(folder)
    except MpcgenError as exc:
        raise BuildError(str(exc)) from None
    prefix = meta["prefix"]
    c = header_description(folder, prefix)
    where = f"{folder}: {path.name}"
    header = f"include/{prefix}.h"

    def differ(field, js, cv, source):
        return BuildError(f"{where}: {field} = {js!r} but the C has {cv!r} ({source}); the JSON does not describe "
                          f"this C: regenerate the folder with mpcgen generate")

    if meta.get("precision") != c["precision"]:
        raise differ("precision", meta.get("precision"), c["precision"], f"include/{prefix}_config.h")
    sizes = meta.get("sizes")
    if not isinstance(sizes, dict):
        raise BuildError(f"{where}: sizes: expected a table of sizes, got {sizes!r}; regenerate the folder with "
                         "mpcgen generate")
    for key in _SIZE_KEYS:
        js, cv = sizes.get(key), c["sizes"].get(key)
        if js is None and cv is None:
            continue
        if type(js) is not int or js != cv:
            raise differ(f"sizes.{key}", js, cv, f"{header}: {prefix.upper()}_{key.upper()}" if cv is not None else
                         f"{header} defines no {prefix.upper()}_{key.upper()}")
    if c["measures"] is not None and meta.get("measures") != c["measures"]:
        raise differ("measures", meta.get("measures"), c["measures"], f"{header}: {prefix.upper()}_MEASURES_"
                     f"{c['measures'].upper()}")
    return meta


class CController:
    """A compiled controller loaded with ctypes, with the Python controller's ``step``.

    Parameters
    ----------
    folder : str or Path
        The generated folder.
    lib : str or Path, optional
        A library built from it (built on the fly when omitted, into a temporary folder the
        controller owns: it is removed by :meth:`close`, at the end of a ``with`` block, when the
        controller is garbage collected, or at exit).

    Raises
    ------
    BuildError
        ``NAME.json`` disagrees with the generated header (:func:`checked_metadata`), or the
        library lacks a function.
    """

    def _symbol(self, name):
        """A function of the compiled library; a missing one means a missing or edited source file."""
        try:
            return getattr(self._lib, name)
        except AttributeError:
            raise BuildError(f"{self.folder}: the compiled library has no function {name}; a source file is "
                             "missing or was edited (regenerate the folder with mpcgen generate)") from None

    def __init__(self, folder, lib=None):
        folder = Path(folder)
        self.folder = folder
        meta = checked_metadata(folder)           # sizes and precision as the C has them, or a one-line error
        self.meta = meta
        self.prefix = p = meta["prefix"]
        self.precision = meta["precision"]
        self._ct = ctypes.c_double if self.precision == "double" else ctypes.c_float
        self._np = np.float64 if self.precision == "double" else np.float32
        self._build_dir = None
        if lib is None:
            self._build_dir = tempfile.TemporaryDirectory(prefix="mpcgen_build_")   # removed when collected
            lib = build_library(folder, out_dir=self._build_dir.name)
        self.lib_path = Path(lib)
        self._lib = ctypes.CDLL(str(self.lib_path))
        sizes = meta["sizes"]
        self.nx, self.nu, self.ny, self.N = sizes["nx"], sizes["nu"], sizes["ny"], sizes["N"]
        self.nr, self.nmeas = sizes["nr"], sizes["nmeas"]
        self.nt = sizes.get("nt", self.ny)          # set points per step: the tracked outputs
        self.measures = meta["measures"]
        self.horizon = self.N
        size = self._symbol(f"{p}_workspace_size")
        size.restype = ctypes.c_size_t
        self._ws = ctypes.create_string_buffer(int(size()))
        self._step = self._symbol(f"{p}_step")
        ptr = ctypes.POINTER(self._ct)
        self._step.argtypes = [ctypes.c_void_p, ptr, ptr, ptr]
        self._step.restype = ctypes.c_int
        self._reset = self._symbol(f"{p}_reset")
        self._reset.argtypes = [ctypes.c_void_p, ptr]
        self._symbol(f"{p}_init").argtypes = [ctypes.c_void_p]
        self._symbol(f"{p}_init")(self._ws)
        self.status = 0
        self.nz = sizes.get("nz")
        self.np = sizes.get("np")
        self.qp_iterations = 0
        if self.nz is not None:
            self._solve_qp = self._symbol(f"{p}_solve_qp")
            self._solve_qp.argtypes = [ctypes.c_void_p, ptr, ptr]
            self._solve_qp.restype = ctypes.c_int
            self._forget = self._symbol(f"{p}_qp_forget")
            self._forget.argtypes = [ctypes.c_void_p]
            self._iter = self._symbol(f"{p}_qp_iterations")
            self._iter.argtypes = [ctypes.c_void_p]
            self._iter.restype = ctypes.c_int
        self.ntheta = sizes.get("ntheta")
        self._set_feedback = None
        if self.ntheta is not None:
            self._theta = self._symbol(f"{p}_theta")
            self._theta.argtypes = [ctypes.c_void_p, ptr]
            self._set_feedback = self._symbol(f"{p}_set_feedback")
            self._set_feedback.argtypes = [ctypes.c_void_p, ctypes.c_int]
        self._setters = {}
        for what in ("u", "du", "y"):
            fn = getattr(self._lib, f"{p}_set_{what}_bounds", None)
            if fn is not None:
                fn.argtypes = [ctypes.c_void_p, ptr, ptr]
                fn.restype = ctypes.c_int
                self._setters[what] = fn

    def close(self):
        """Remove the temporary folder of the library built on the fly (the loaded library stays usable)."""
        if self._build_dir is not None:
            self._build_dir.cleanup()
            self._build_dir = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def solve_qp(self, p):
        """The QP alone at parameter p: ``(z, status, iterations)`` (hot-started like ``step``)."""
        if self.nz is None:
            raise MpcgenError(f"{self.prefix} has no QP (it is a closed-form law)")
        p_arr, p_ptr = self._buf(p, self.np, "p")
        z = np.zeros(self.nz, dtype=self._np)
        st = int(self._solve_qp(self._ws, p_ptr, z.ctypes.data_as(ctypes.POINTER(self._ct))))
        self.qp_iterations = int(self._iter(self._ws))
        return z.astype(float), st, self.qp_iterations

    def qp_forget(self):
        """Make the next QP a cold start."""
        self._forget(self._ws)

    def set_bounds(self, what, lo, hi):
        """Call ``NAME_set_{what}_bounds`` (``what`` is ``u``, ``du`` or ``y``); returns the status."""
        if what not in self._setters:
            raise MpcgenError(f"{self.prefix} has no {what} bounds to set (available: {sorted(self._setters)})")
        n = self.ny if what == "y" else self.nu
        lo_arr, lo_ptr = self._buf(lo, n, f"{what}_min")
        hi_arr, hi_ptr = self._buf(hi, n, f"{what}_max")
        return int(self._setters[what](self._ws, lo_ptr, hi_ptr))

    def _buf(self, values, n, what):
        arr = np.ascontiguousarray(np.asarray(values, dtype=self._np).reshape(-1))
        if arr.size != n:
            raise MpcgenError(f"{what} has {arr.size} values, expected {n}")
        return arr, arr.ctypes.data_as(ctypes.POINTER(self._ct))

    def reset(self, x0=None):
        """Reset the workspace (state estimate x0, zeros when omitted)."""
        if x0 is None:
            self._reset(self._ws, None)
        else:
            arr, ptr = self._buf(x0, self.nx, "x0")
            self._reset(self._ws, ptr)

    @property
    def theta(self):
        """The self-tuning GPC's estimate θ̂(t) (``NAME_theta``), as floats."""
        if self.ntheta is None:
            raise MpcgenError(f"{self.prefix} estimates no parameters (it is not a self-tuning controller)")
        out = np.zeros(self.ntheta, dtype=self._np)
        self._theta(self._ws, out.ctypes.data_as(ctypes.POINTER(self._ct)))
        return out.astype(float)

    def step(self, meas, r_future, feedback=True):
        """u(t) from the measurement and r(t) ... r(t+N) (a scalar for a constant set point).

        ``feedback=False`` cuts the feedback path for this sample, as
        :func:`mpcgen.app.sim.simulate` does after ``feedback_cut``: the self-tuning
        GPC's law then sees 0 while its identifier keeps the measurement
        (``NAME_set_feedback``); every other controller is given a zero measurement.
        """
        if self._set_feedback is not None:
            self._set_feedback(self._ws, 1 if feedback else 0)
        elif not feedback:
            meas = np.zeros(self.nmeas)
        r = np.asarray(r_future, dtype=float)
        if r.size == 1 or (r.ndim == 1 and r.size == self.nt):
            r = np.tile(r.reshape(-1), self.N + 1)
        m_arr, m_ptr = self._buf(meas, self.nmeas, "measurement")
        r_arr, r_ptr = self._buf(r.reshape(-1)[: self.nr], self.nr, "r_future")
        u = np.zeros(self.nu, dtype=self._np)
        self.status = int(self._step(self._ws, m_ptr, r_ptr, u.ctypes.data_as(ctypes.POINTER(self._ct))))
        if self.nz is not None:
            self.qp_iterations = int(self._iter(self._ws))
        return u.astype(float)
