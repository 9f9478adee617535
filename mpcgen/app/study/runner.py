"""Running a study: every run simulated, in this process, local processes or on a Dask cluster."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ...errors import StudyError
from .schema import expand_runs, load_study, run_problem_of

__all__ = ["run_one", "run_study", "local_workers"]


def run_one(base_data, base_path, overrides, seed, steps=None, where="study"):
    """Build and simulate one run; returns its metrics and trajectories (plain data, picklable).

    Everything is in the run's absolute frame (see
    :func:`mpcgen.app.scenario.run_problem`) and per channel: ``metrics`` (the
    aggregates of :data:`mpcgen.app.scenario.AGGREGATES`, the numbers the
    report ranks by), ``outputs`` and ``inputs`` (the metrics of every channel,
    with the activity of every input and the first set-point segment of every
    output), ``activity`` (its aggregate), ``t`` and ``y``, ``u``, ``r`` (one
    list per channel), ``names``, ``units``, ``time_unit``, ``op`` (the
    operating point), ``bounds`` (:func:`mpcgen.app.scenario.problem_bounds`:
    absolute amplitude bounds, rate bounds, one pair per channel),
    ``metric_units`` and ``channel_units``, the disturbances ``w`` (one list
    per channel) and, for a self-tuning controller, its estimates θ̂(t) after
    each sample.
    """
    from ..problem import build
    from ..recorder import EstimateRecorder
    from ..scenario import OUTPUT_METRICS, problem_bounds, run_metrics, run_problem

    problem = run_problem_of(base_data, overrides, seed, where)
    built = build(problem, Path(base_path))
    recorder = EstimateRecorder.wrap(built)
    res = run_problem(built, steps)
    bounds = problem_bounds(problem, res)
    rm = run_metrics(res, bounds)
    outputs = {}
    for name, m in rm["outputs"].items():
        outputs[name] = {k: m[k] for k in OUTPUT_METRICS + ("y_outside_pct",)}
        seg = m["segment"]
        outputs[name]["segment"] = None if seg is None else {
            k: seg[k] for k in ("t_start", "t_end", "cause", "until", "y0", "target")}
    out = {"metrics": rm["metrics"], "outputs": outputs, "inputs": rm["inputs"], "activity": rm["activity"],
           "t": res.t.tolist(), "y": res.y.T.tolist(), "u": res.u.T.tolist(), "r": res.r.T.tolist(),
           "names": {"y": list(res.names["y"]), "u": list(res.names["u"])},
           "units": {"y": list(res.units["y"]), "u": list(res.units["u"])}, "time_unit": res.time_unit,
           "op": {"y": np.asarray(res.op["y"]).tolist(), "u": np.asarray(res.op["u"]).tolist()},
           "bounds": bounds, "metric_units": rm["units"], "channel_units": rm["per_channel_units"],
           "qp_failures": len(res.qp_failures), "qp_failure_statuses": _status_counts(res.qp_failures),
           "steps": len(res.t), "w": res.w.T.tolist(), "w_names": list(res.names.get("w", []))}
    if recorder is not None:
        out["estimates"] = recorder.estimates
    return out


def _status_counts(failures):
    """How many samples ended with each status of an unsolved QP, ``{status: count}`` in order of first appearance."""
    counts = {}
    for f in failures:
        counts[f["status"]] = counts.get(f["status"], 0) + 1
    return counts


def _run_tuple(args):
    return run_one(*args)


def local_workers(requested, n_runs, cpus=None):
    """How many local worker processes a study uses.

    At most the number of runs and the CPU count (default: both); a request
    beyond four times the CPU count is refused rather than silently cut.

    Raises
    ------
    StudyError
        ``requested`` below 1 or beyond four processes per CPU.
    """
    cpus = cpus or os.cpu_count() or 1
    if requested is not None:
        requested = int(requested)
        if requested < 1:
            raise StudyError(f"--workers {requested}: expected at least 1")
        if requested > 4 * cpus:
            raise StudyError(f"--workers {requested}: more than four processes per CPU ({cpus} CPUs here); "
                             f"the runs are CPU bound, so at most {cpus} run at once (limit {4 * cpus})")
    return max(1, min(requested or cpus, cpus, n_runs))


#: The most a Dask handshake may announce: a scheduler's first message is a few hundred bytes.
_HANDSHAKE_MAX = 1 << 20


def _first_line(exc):
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__


def _probe_scheduler(scheduler, host, port, deadline, budget):
    """Refuse a tcp peer that is not a Dask scheduler before Dask talks to it.

    A Dask scheduler writes its handshake as soon as it accepts a connection (an 8-byte
    little-endian length, then that many bytes), so the probe connects, sends nothing and
    reads the whole handshake until ``deadline`` (``time.monotonic``, ``budget`` seconds after
    the start): a peer that accepts and stays silent or stops half-way, or answers with
    anything else (a web server's ``HTTP/1.1 200 OK``, an absurd length), is refused in one
    line instead of hanging Dask's handshake or making it allocate the announced length.
    """
    import socket
    import struct
    import time

    try:
        sock = socket.create_connection((host, port), timeout=max(deadline - time.monotonic(), 1e-3))
    except (OSError, TimeoutError) as exc:
        raise StudyError(f"--scheduler {scheduler}: no scheduler answered within {budget:g} s ({_first_line(exc)}); "
                         "is one running there (dask scheduler)? --connect-timeout waits longer") from None

    def read(n):
        """Up to n bytes, as many as arrive before the deadline."""
        data = b""
        while len(data) < n and (left := deadline - time.monotonic()) > 0:
            sock.settimeout(left)
            try:
                chunk = sock.recv(min(n - len(data), 65536))
            except (TimeoutError, socket.timeout):
                break
            except OSError as exc:
                raise StudyError(f"--scheduler {scheduler}: the peer dropped the connection ({_first_line(exc)}); "
                                 "not a Dask scheduler") from None
            if not chunk:
                raise StudyError(f"--scheduler {scheduler}: the peer closed the connection without a Dask handshake; "
                                 "not a Dask scheduler") from None
            data += chunk
        return data

    try:
        head = read(8)
        if len(head) < 8:
            said = "nothing" if not head else f"only {len(head)} bytes"
            raise StudyError(f"--scheduler {scheduler}: a peer accepted the connection but sent {said} within "
                             f"--connect-timeout {budget:g} s; not a Dask scheduler (a scheduler greets at once)")
        (length,) = struct.unpack("<Q", head)
        if head.startswith(b"HTTP/") or length > _HANDSHAKE_MAX:
            what = "a web server (HTTP)" if head.startswith(b"HTTP/") else f"a first message of {length:,} bytes"
            raise StudyError(f"--scheduler {scheduler}: the peer answered as {what}, not with a Dask handshake "
                             f"(it began {head!r}); not a Dask scheduler")
        body = read(length)
        if len(body) < length:
            raise StudyError(f"--scheduler {scheduler}: the peer announced a handshake of {length:,} bytes but sent "
                             f"{len(body):,} within --connect-timeout {budget:g} s; not a Dask scheduler")
    finally:
        sock.close()


def _dask_client(scheduler, timeout):
    """A ``distributed.Client`` of ``scheduler``, or a one-line StudyError within about ``timeout`` seconds."""
    import time

    from distributed import Client
    from distributed.comm.addressing import parse_address, parse_host_port

    deadline = time.monotonic() + timeout

    try:
        scheme, location = parse_address(scheduler)
        if scheme == "tcp":
            _probe_scheduler(scheduler, *parse_host_port(location), deadline, timeout)
        return Client(scheduler, timeout=max(deadline - time.monotonic(), 0.5))
    except StudyError:
        raise
    except (ValueError, TypeError) as exc:
        raise StudyError(f"--scheduler {scheduler}: not a scheduler address ({_first_line(exc)}); "
                         "expected tcp://HOST:PORT") from None
    except (OSError, TimeoutError) as exc:
        raise StudyError(f"--scheduler {scheduler}: no scheduler answered within {timeout:g} s ({_first_line(exc)}); "
                         "is one running there (dask scheduler)? --connect-timeout waits longer") from None
    except MemoryError:
        raise StudyError(f"--scheduler {scheduler}: the peer announced a message larger than memory; "
                         "not a Dask scheduler") from None


def run_study(study_path, workers=None, scheduler=None, client=None, progress=None, connect_timeout=10.0):
    """Run every run of a study, locally or on a Dask cluster.

    Parameters
    ----------
    study_path : str or Path
    workers : int, optional
        Local worker processes (default: the CPU count); 1 runs in this process.
        Capped at the number of runs and the CPU count (:func:`local_workers`).
    scheduler : str, optional
        Address of an existing Dask distributed scheduler (``tcp://HOST:PORT``).
    client : distributed.Client, optional
        An existing client (used by the tests with a LocalCluster).
    progress : callable, optional
        Called with (done, total) after each run.
    connect_timeout : float, optional
        Seconds to wait for the scheduler before giving up (10 by default).

    Returns
    -------
    (StudyFile, list of dict)
        The study and the runs with their results, ordered by index.

    Raises
    ------
    StudyError
        The study file, a run, an absurd worker count or an unreachable scheduler.
    """
    study, path, base_data, base_path = load_study(study_path)
    runs = expand_runs(study)
    if not runs:
        raise StudyError(f"{path}: the sweep defines no run")
    if scheduler is None and client is None:
        workers = local_workers(workers, len(runs))
    args = [(base_data, str(base_path), r["overrides"], r["seed"], study.steps, str(path)) for r in runs]
    results = [None] * len(runs)
    if scheduler is not None or client is not None:
        if not (isinstance(connect_timeout, (int, float)) and connect_timeout > 0):
            raise StudyError(f"--connect-timeout {connect_timeout!r}: expected a positive number of seconds")
        from distributed import as_completed

        own = client is None
        client = client or _dask_client(scheduler, connect_timeout)
        try:
            futures = {client.submit(_run_tuple, a, pure=False): i for i, a in enumerate(args)}
            for done, fut in enumerate(as_completed(futures), 1):
                results[futures[fut]] = fut.result()
                if progress:
                    progress(done, len(runs))
        finally:
            if own:
                client.close()
    elif workers == 1:
        for i, a in enumerate(args):
            results[i] = _run_tuple(a)
            if progress:
                progress(i + 1, len(runs))
    else:
        from concurrent.futures import ProcessPoolExecutor, as_completed as cf_completed

        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(_run_tuple, a): i for i, a in enumerate(args)}
            for done, fut in enumerate(cf_completed(futures), 1):
                results[futures[fut]] = fut.result()
                if progress:
                    progress(done, len(runs))
    for r, res in zip(runs, results):
        r.update(res)
    return study, runs
