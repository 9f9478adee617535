"""Issue 23's hostile peers and memory: a --scheduler that is not a Dask scheduler, and a MemoryError.

A peer on the scheduler's port that accepts and never answers, or answers like a web server, is
refused in one line (exit 2) within about --connect-timeout; running out of memory anywhere in a
command is one line naming the command and the ``[limits]`` that allowed the size.
"""

import socket
import struct
import threading
import time

import numpy as np
import pytest

from clirun import run_mpcgen
from conftest import ROOT

STUDY = ROOT / "problems" / "studies" / "tank_constrained.toml"
TIMEOUT = 2.0
MARGIN = 1.0          # the imports are done before the clock starts (see _study_against)


class Peer:
    """A local TCP server on a free port: ``silent`` accepts and never answers; ``banner`` and ``reply``
    answer like a web server, at once or after reading the request; ``truncated`` announces a
    handshake of 300 bytes and sends 10."""

    def __init__(self, mode):
        self.mode = mode
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.conns = []
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self):
        answer = b"HTTP/1.1 200 OK\r\nContent-Type: text/html\r\nContent-Length: 5\r\n\r\nhello"
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(conn)
            try:
                if self.mode == "reply":
                    conn.recv(65536)
                if self.mode in ("banner", "reply"):
                    conn.sendall(answer)
                if self.mode == "truncated":                        # a plausible length, then nothing
                    conn.sendall(struct.pack("<Q", 300) + b"\x01" * 10)
            except OSError:
                pass

    def close(self):
        for c in self.conns:
            c.close()
        self.sock.close()


def _study_against(peer, tmp_path):
    pytest.importorskip("distributed")
    # the same command against a closed port first: the imports and the study's loading are done before the clock
    warm = run_mpcgen("study", STUDY, "--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", TIMEOUT,
                      "--out", tmp_path / "s")
    assert "no scheduler answered" in warm.stderr, warm.stderr
    t0 = time.monotonic()
    res = run_mpcgen("study", STUDY, "--scheduler", peer.address, "--connect-timeout", TIMEOUT,
                     "--out", tmp_path / "s")
    return res, time.monotonic() - t0


def _one_line(res):
    assert res.returncode == 2, res.stdout + res.stderr
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("mpcgen: error: "), res.stderr
    return lines[0]


@pytest.mark.parametrize("mode", ["silent", "reply"])
def test_a_peer_that_never_greets_is_refused_within_the_timeout(tmp_path, mode):
    """Silent, or a web server waiting for a request: nothing comes, so it is not a scheduler (was: > 300 s)."""
    peer = Peer(mode)
    try:
        res, elapsed = _study_against(peer, tmp_path)
    finally:
        peer.close()
    line = _one_line(res)
    assert line == (f"mpcgen: error: --scheduler {peer.address}: a peer accepted the connection but sent nothing "
                    f"within --connect-timeout {TIMEOUT:g} s; not a Dask scheduler (a scheduler greets at once)")
    assert TIMEOUT - 0.1 < elapsed < TIMEOUT + MARGIN, elapsed
    assert not (tmp_path / "s").exists()


def test_a_peer_that_stops_half_way_is_refused_within_the_timeout(tmp_path):
    peer = Peer("truncated")
    try:
        res, elapsed = _study_against(peer, tmp_path)
    finally:
        peer.close()
    line = _one_line(res)
    assert line == (f"mpcgen: error: --scheduler {peer.address}: the peer announced a handshake of 300 bytes but "
                    f"sent 10 within --connect-timeout {TIMEOUT:g} s; not a Dask scheduler")
    assert TIMEOUT - 0.1 < elapsed < TIMEOUT + MARGIN, elapsed


def test_a_web_server_is_refused_not_allocated(tmp_path):
    """'HTTP/1.1 ' read as a frame length made Dask allocate 3 EiB: a traceback; now one line, at once."""
    peer = Peer("banner")
    try:
        res, elapsed = _study_against(peer, tmp_path)
    finally:
        peer.close()
    line = _one_line(res)
    assert line == (f"mpcgen: error: --scheduler {peer.address}: the peer answered as a web server (HTTP), not "
                    "with a Dask handshake (it began b'HTTP/1.1'); not a Dask scheduler")
    assert elapsed < TIMEOUT + MARGIN, elapsed


def test_a_real_scheduler_still_connects(tmp_path):
    """The probe reads a real scheduler's greeting and lets Dask connect: the study runs on it."""
    distributed = pytest.importorskip("distributed")
    from mpcgen.app.study import run_study

    path = tmp_path / "s.toml"
    path.write_text(f'name = "s"\nbase = "{ROOT / "problems" / "tank_ogpc.toml"}"\nsteps = 20\n'
                    '[sweep]\nfields = {"controller.lam" = [0.1, 1.0]}\n[monte_carlo]\nseeds = 1\n')
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        _, runs = run_study(path, scheduler=cluster.scheduler_address, connect_timeout=10)
    _, local = run_study(path, workers=1)
    assert [r["u"] for r in runs] == [r["u"] for r in local] and len(runs) == 2


@pytest.mark.parametrize("args,module,name", [
    (("study", STUDY, "--workers", "1", "--out", "OUT"), "mpcgen.app.study.runner", "run_one"),
    (("simulate", ROOT / "problems" / "tank_ogpc.toml", "--csv", "OUT"), "mpcgen.app.scenario", "run_problem"),
    (("generate", ROOT / "problems" / "tank_ogpc.toml", "-o", "OUT"), "mpcgen.codegen", "generate_problem"),
])
def test_running_out_of_memory_is_one_line_naming_the_command_and_the_limits(monkeypatch, tmp_path, args, module,
                                                                             name):
    """A MemoryError inside a command (forced here in a function it calls) is one line, exit 2, no traceback."""
    import importlib

    def huge(*args, **kwargs):
        return np.empty(1 << 62, dtype=np.uint8)                 # numpy's own MemoryError: 4 EiB

    monkeypatch.setattr(importlib.import_module(module), name, huge)
    res = run_mpcgen(*(tmp_path / "s" if a == "OUT" else a for a in args))
    line = _one_line(res)
    assert line.startswith(f"mpcgen: error: {args[0]}: out of memory (Unable to allocate 4.00 EiB"), line
    assert line.endswith("); the size was allowed by the problem's [limits] (horizon, variables, memory_mb, steps, "
                         "runs; by default 1,000 samples, 1,000 variables, 1,024 MB, 1,000,000 steps, 10,000 runs): "
                         "lower the raised ones or shrink the problem"), line
    assert not (tmp_path / "s").exists()
