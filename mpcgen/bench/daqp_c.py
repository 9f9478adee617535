"""DAQP's own C, built from the ``csrc/`` of its PyPI source distribution, timed on a QP sequence.

The sources are not shipped with mpcgen (DAQP is MIT licensed, a separate
project): :func:`daqp_sources` fetches the sdist at run time with
``pip download --no-binary daqp --no-deps daqp==VERSION`` (VERSION: the
installed ``daqp`` package's, else the newest) into a cache folder
(``$MPCGEN_CACHE/daqp``, default ``~/.cache/mpcgen/daqp``), extracts only its
``csrc/`` and archives the objects per build (``libdaqp.a``, gcc with the
bench's flags).  ``$MPCGEN_DAQP_SDIST`` names a tarball to use instead of
the download.  When neither works the row says why in one line.

The QP ``min 1/2 z'Hz + f'z, lo <= A z <= hi`` goes to DAQP with its box
rows as *simple bounds*: a row with one nonzero coefficient bounds its
column; the columns with such a row come first (DAQP's simple bounds refer
to ``x[0..ms-1]``), several box rows of one column are merged into the
tightest interval before the clock starts, and the other rows are DAQP's
general rows.  The driver updates ``f`` and the bounds with
``daqp_update_ldp(DAQP_UPDATE_v | DAQP_UPDATE_d)`` and calls
``daqp_solve``, both inside the timed, counted ``bench_solve``; the
workspace is reused (warm: DAQP keeps its working set from the previous
QP), and cold clears the working set with ``daqp_deactivate_constraints``
before each solve (outside the count).  DAQP runs at its default settings.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

import numpy as np

from .native import BUILDS, DRIVER_IO_C, BenchError, CompiledDriver, compile_c, write_sequence

__all__ = ["DaqpC", "daqp_sources", "daqp_library", "split_bounds", "cache_dir", "NOTE"]

_INF = 1e30
NOTE = ("DAQP's own C (csrc/ of its PyPI sdist, default settings), box rows as simple bounds (bounded columns "
        "first); time includes daqp_update_ldp of f and the bounds; warm reuses the workspace, cold calls "
        "daqp_deactivate_constraints before each solve")


def cache_dir():
    """``$MPCGEN_CACHE/daqp`` (default ``~/.cache/mpcgen/daqp``)."""
    base = os.environ.get("MPCGEN_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "mpcgen")
    return Path(base) / "daqp"


def _version():
    try:
        from importlib.metadata import PackageNotFoundError, version
    except ImportError:          # pragma: no cover
        return None
    try:
        return version("daqp")
    except PackageNotFoundError:
        return None


def _extract_csrc(tarball, dest):
    """Extract the ``csrc/`` members of an sdist into ``dest`` (no absolute paths, no ``..``)."""
    dest = Path(dest)
    tmp = Path(tempfile.mkdtemp(prefix="csrc_", dir=dest.parent))
    try:
        with tarfile.open(tarball) as tf:
            members = []
            for mem in tf.getmembers():
                parts = Path(mem.name).parts
                if "csrc" not in parts or mem.name.startswith("/") or ".." in parts:
                    continue
                if not (mem.isfile() or mem.isdir()):
                    continue
                rel = Path(*parts[parts.index("csrc") + 1:]) if parts.index("csrc") + 1 < len(parts) else None
                if rel is None:
                    continue
                members.append((mem, rel))
            if not any(rel.parts[0] == "src" and rel.suffix == ".c" for _, rel in members):
                raise BenchError(f"{tarball}: no csrc/src/*.c in the DAQP sdist")
            for mem, rel in members:
                if mem.isdir():
                    continue
                out = tmp / rel
                out.parent.mkdir(parents=True, exist_ok=True)
                with tf.extractfile(mem) as src, open(out, "wb") as fh:
                    shutil.copyfileobj(src, fh)
        try:
            tmp.rename(dest)
        except OSError:          # another run extracted it meanwhile
            if not (dest / "src" / "daqp.c").is_file():
                raise
    except (tarfile.TarError, OSError) as exc:
        raise BenchError(f"{tarball}: cannot extract DAQP's csrc/: {exc}") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return dest


def _download(folder, version, timeout=300):
    spec = f"daqp=={version}" if version else "daqp"
    # --no-binary daqp, not :all: (that would build every build dependency from source as well)
    cmd = [sys.executable, "-m", "pip", "download", "--no-binary", "daqp", "--no-deps", "--no-build-isolation",
           "--disable-pip-version-check", "-q", spec, "-d", str(folder)]
    for attempt in (cmd, [c for c in cmd if c != "--no-build-isolation"]):
        try:
            res = subprocess.run(attempt, capture_output=True, text=True, timeout=timeout)
        except (subprocess.TimeoutExpired, OSError) as exc:
            raise BenchError(f"DAQP C: pip download {spec} did not finish ({exc.__class__.__name__})") from None
        found = sorted(Path(folder).glob("daqp-*.tar.gz"))
        if res.returncode == 0 and found:
            return found[-1]
    last = (res.stderr or res.stdout).strip().splitlines()
    raise BenchError(f"DAQP C: pip download {spec} failed ({last[-1] if last else 'no output'})")


def daqp_sources(cache=None, download=None):
    """The folder holding DAQP's ``src/`` and ``include/`` (fetched and extracted on first use).

    The sdist is ``$MPCGEN_DAQP_SDIST`` when set, else one in the cache, else downloaded with pip
    unless ``download`` is false (by default it is, when ``MPCGEN_NO_DOWNLOAD`` is set: the tests set
    it, so that no test needs the network).  Raises :class:`BenchError` with a one-line reason when
    the sdist cannot be obtained.
    """
    if download is None:
        download = not os.environ.get("MPCGEN_NO_DOWNLOAD")
    cache = Path(cache) if cache is not None else cache_dir()
    version = _version()
    tag = version or "latest"
    csrc = cache / f"csrc-{tag}"
    if (csrc / "src" / "daqp.c").is_file() and (csrc / "include" / "api.h").is_file():
        return csrc
    try:
        cache.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BenchError(f"DAQP C: cache folder {cache}: {exc.strerror or exc}") from None
    given = os.environ.get("MPCGEN_DAQP_SDIST")
    if given:
        if not Path(given).is_file():
            raise BenchError(f"DAQP C: MPCGEN_DAQP_SDIST={given} is not a file")
        tarball = Path(given)
    else:
        have = sorted(cache.glob(f"daqp-{version}.tar.gz" if version else "daqp-*.tar.gz"))
        if have:
            tarball = have[-1]
        elif not download:
            raise BenchError("DAQP C: no sdist in the cache and downloads are off (MPCGEN_NO_DOWNLOAD; give "
                             "the file with MPCGEN_DAQP_SDIST=daqp-VERSION.tar.gz)")
        else:
            tarball = _download_into(cache, version)
    return _extract_csrc(tarball, csrc)


def _download_into(cache, version):
    """Download the sdist into a private folder, then move it into ``cache`` (concurrent runs never
    see a half-written tarball)."""
    tmp = Path(tempfile.mkdtemp(prefix="download_", dir=cache))
    try:
        got = _download(tmp, version)
        target = cache / got.name
        os.replace(got, target)
        return target
    except OSError as exc:
        raise BenchError(f"DAQP C: cache folder {cache}: {exc.strerror or exc}") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def daqp_library(csrc, build, cache=None):
    """``libdaqp.a`` of one build (keys of :data:`BUILDS`), compiled once into the cache."""
    csrc = Path(csrc)
    flags = BUILDS[build]
    out = csrc.parent / f"lib-{csrc.name}-{'_'.join(f.strip('-').replace('=', '') for f in flags)}"
    lib = out / "libdaqp.a"
    if lib.is_file():
        return lib
    if shutil.which("gcc") is None or shutil.which("ar") is None:
        raise BenchError("DAQP C: gcc or ar not found")
    tmp = Path(tempfile.mkdtemp(prefix="build_", dir=csrc.parent))
    try:
        objs = []
        for src in sorted((csrc / "src").glob("*.c")):
            obj = tmp / (src.stem + ".o")
            cmd = ["gcc", "-std=c99", *flags, "-I", str(csrc / "include"), "-c", str(src), "-o", str(obj)]
            res = subprocess.run(cmd, capture_output=True, text=True)
            if res.returncode != 0:
                raise BenchError(f"DAQP C: compiling {src.name} failed: {res.stderr.strip().splitlines()[-1:]}")
            objs.append(str(obj))
        res = subprocess.run(["ar", "rcs", str(tmp / "libdaqp.a"), *objs], capture_output=True, text=True)
        if res.returncode != 0:
            raise BenchError(f"DAQP C: ar failed: {res.stderr.strip()}")
        try:
            tmp.rename(out)
        except OSError:          # another run built it meanwhile
            if not lib.is_file():
                raise BenchError(f"DAQP C: cannot install {out}") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return lib


def split_bounds(A, lo, hi):
    """DAQP's layout of ``lo <= A z <= hi``: simple bounds on the bounded columns first, then general rows.

    Parameters
    ----------
    A : ndarray (m, n)
    lo, hi : ndarray (K, m)
        The bounds of the K QPs (+-inf allowed).

    Returns
    -------
    perm : ndarray (n,) of int
        x = z[perm]: the bounded columns (ascending), then the others.
    ms : int
        Simple bounds (columns with a box row).
    general : ndarray of int
        Indices of the rows that stay general.
    blo, bhi : ndarray (K, ms + len(general))
        Bounds in DAQP's order, clipped to +-1e30.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    m, n = A.shape
    lo = np.asarray(lo, dtype=float).reshape(-1, m)
    hi = np.asarray(hi, dtype=float).reshape(-1, m)
    K = lo.shape[0]
    col_lo = np.full((K, n), -np.inf)
    col_hi = np.full((K, n), np.inf)
    bounded = np.zeros(n, dtype=bool)
    general = []
    for i in range(m):
        nzc = np.flatnonzero(A[i])
        if nzc.size != 1:
            general.append(i)
            continue
        c = int(nzc[0])
        a = A[i, c]
        l, h = (lo[:, i] / a, hi[:, i] / a) if a > 0 else (hi[:, i] / a, lo[:, i] / a)
        col_lo[:, c] = np.maximum(col_lo[:, c], l)
        col_hi[:, c] = np.minimum(col_hi[:, c], h)
        bounded[c] = True
    perm = np.concatenate([np.flatnonzero(bounded), np.flatnonzero(~bounded)]).astype(int)
    ms = int(bounded.sum())
    general = np.array(general, dtype=int)
    blo = np.hstack([col_lo[:, perm[:ms]], lo[:, general]])
    bhi = np.hstack([col_hi[:, perm[:ms]], hi[:, general]])
    return perm, ms, general, np.clip(blo, -_INF, _INF), np.clip(bhi, -_INF, _INF)


def _c_array(name, values, ctype="c_float"):
    conv = (lambda v: str(int(v))) if ctype == "int" else (lambda v: repr(float(v)))  # noqa: E731
    vals = [conv(v) for v in np.ravel(values)] or ["0"]
    lines = [", ".join(vals[i:i + 6]) for i in range(0, len(vals), 6)]
    return f"static {ctype} {name}[{max(len(vals), 1)}] = {{\n    " + ",\n    ".join(lines) + "\n};\n"


DRIVER_TEMPLATE = r"""/* driver.c: times DAQP's own C on a QP sequence (written by mpcgen bench). */
#define _POSIX_C_SOURCE 199309L
#include "api.h"
#include "utils.h"
#include "auxiliary.h"
@IO@
#define NV @NV@
#define NM @NM@
#define NS @NS@
@DATA@
static c_float bf[NV], bu[NM > 0 ? NM : 1], bl[NM > 0 ? NM : 1], x[NV], lam[NM > 0 ? NM : 1];
static int sense[NM > 0 ? NM : 1];
static DAQPProblem qp;
static DAQPWorkspace work;
static DAQPResult res;

__attribute__((noinline)) int bench_solve(void)
{
    int flag = daqp_update_ldp(DAQP_UPDATE_v | DAQP_UPDATE_d, &work, &qp);
    if (flag < 0) { return flag; }
    daqp_solve(&res, &work);
    return res.exitflag;
}

__attribute__((noinline)) void bench_forget(void)
{
    daqp_deactivate_constraints(&work);
}

int main(int argc, char **argv)
{
    int rep, reps, k, i, flag;
    const char *m;
    if (argc < 4) {
        fprintf(stderr, "usage: %s IN OUT MODES [REPEAT]\n", argv[0]);
        return 2;
    }
    bench_read(argv[1]);
    if (bench_W != NV + 2 * NM) { bench_fail("record width does not match the QP in", argv[1]); }
    bench_outw = 5 + NV;
    reps = argc > 4 ? atoi(argv[4]) : 1;
    for (i = 0; i < NV; ++i) { bf[i] = (c_float)bench_in[i]; }
    for (i = 0; i < NM; ++i) { bl[i] = (c_float)bench_in[NV + i]; bu[i] = (c_float)bench_in[NV + NM + i]; sense[i] = 0; }
    qp.n = NV; qp.m = NM; qp.ms = NS;
    qp.H = dH; qp.f = bf; qp.A = dA; qp.bupper = bu; qp.blower = bl; qp.sense = sense;
    flag = setup_daqp(&qp, &work, NULL);
    if (flag < 0) { fprintf(stderr, "bench driver: setup_daqp failed with %d\n", flag); return 3; }
    res.x = x; res.lam = lam;
    for (rep = 0; rep < reps; ++rep) {
        for (m = argv[3]; *m; ++m) {
            int mode = (*m == 'c');
            bench_forget();
            for (k = 0; k < bench_K; ++k) {
                const double *rec = bench_in + (size_t)k * (size_t)bench_W;
                struct timespec t0, t1;
                int st;
                double *z;
                for (i = 0; i < NV; ++i) { bf[i] = (c_float)rec[i]; }
                for (i = 0; i < NM; ++i) { bl[i] = (c_float)rec[NV + i]; bu[i] = (c_float)rec[NV + NM + i]; }
                if (mode) { bench_forget(); }
                clock_gettime(CLOCK_MONOTONIC, &t0);
                st = bench_solve();
                clock_gettime(CLOCK_MONOTONIC, &t1);
                z = bench_record(mode, k, bench_ns(&t0, &t1), (double)res.iter, st == 1 ? 0.0 : (double)(st == 0 ? -99 : st));
                for (i = 0; i < NV; ++i) { z[dperm[i]] = (double)x[i]; }
            }
        }
    }
    bench_write(argv[2]);
    return 0;
}
"""


class DaqpC(CompiledDriver):
    """DAQP's own C for one sequence, in every build.

    Parameters
    ----------
    seq : QPSequence
    builds : sequence of str
    workdir : str or Path, optional
    cache : str or Path, optional
        Where the sdist, its ``csrc/`` and the libraries are kept (:func:`cache_dir`).

    Raises
    ------
    BenchError
        The sources cannot be obtained or built (one line).
    """

    solver = "daqp-c"
    setting = "defaults"

    def __init__(self, seq, builds=tuple(BUILDS), workdir=None, cache=None):
        self.seq = seq
        self.note = NOTE
        csrc = daqp_sources(cache)
        work = Path(workdir) if workdir is not None else Path(tempfile.mkdtemp(prefix="mpcgen_bench_daqp_"))
        self.work = work / "daqp_c"
        self.work.mkdir(parents=True, exist_ok=True)
        qp = seq.qp
        perm, ms, general, blo, bhi = split_bounds(qp.Ac, seq.lo, seq.hi)
        self.perm, self.ms = perm, ms
        H = np.asarray(qp.H, dtype=float)[np.ix_(perm, perm)]
        Ag = np.asarray(qp.Ac, dtype=float)[general][:, perm] if general.size else np.zeros((0, qp.nz))
        nm = blo.shape[1]
        records = np.hstack([np.asarray(seq.f)[:, perm], blo, bhi])
        self.input = self.work / "sequence.bin"
        write_sequence(self.input, records)
        data = _c_array("dH", H) + _c_array("dA", Ag) + _c_array("dperm", perm, "int")
        driver = self.work / "driver.c"
        driver.write_text(DRIVER_TEMPLATE.replace("@IO@", DRIVER_IO_C).replace("@DATA@", data)
                          .replace("@NV@", str(qp.nz)).replace("@NM@", str(nm)).replace("@NS@", str(ms)))
        self.exes = {}
        for b in builds:
            lib = daqp_library(csrc, b)
            exe = self.work / f"driver_{b.replace(' ', '_').replace('-', '')}"
            self.exes[b] = compile_c([driver], exe, BUILDS[b], [csrc / "include"], libs=(str(lib), "-lm"))
        self.note = NOTE + f" ({ms} simple bounds, {nm - ms} general rows here)"
