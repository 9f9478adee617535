"""Output folders written whole or not at all, that never lose a file mpcgen did not write.

Every folder mpcgen writes (a generated controller, a study's report) is
written into a temporary sibling ``.NAME.tmp-PID-XXXX`` and moved into place
with two renames, so a reader sees the old folder or the new one, never half
of one.  The folder carries a manifest, :data:`MANIFEST`, listing the files
mpcgen wrote; regenerating replaces those files only, and carries every other
file (one the user added) over into the new folder.  A folder that exists, is
not empty and has no manifest was not made by mpcgen and is refused.

A run that is killed leaves its temporary folder behind; the next run into the
same parent removes the temporary and backup folders whose process is gone.
SIGTERM and SIGHUP are turned into :class:`SystemExit` while a folder is
written, so the temporary folder is removed on those exits as on errors.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import signal
import tempfile
from pathlib import Path

from .errors import FolderError

__all__ = ["MANIFEST", "FolderError", "controller_metadata", "install_folder", "is_mpcgen_folder",
           "manifest_files", "remove_stale_temporaries"]

#: The manifest file of an mpcgen folder: ``{"generator": "mpcgen", "kind": ..., "files": [...]}``.
MANIFEST = ".mpcgen-manifest.json"

_TEMP_RE = re.compile(r"^\.(?P<name>.+)\.(?P<kind>tmp|old)-(?P<pid>\d+)-[A-Za-z0-9_]+$")


def manifest_files(folder):
    """The files mpcgen wrote into ``folder`` (relative paths), or ``None`` without a manifest."""
    path = Path(folder) / MANIFEST
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("generator") != "mpcgen" or not isinstance(data.get("files"), list):
        return None
    return [str(f) for f in data["files"] if isinstance(f, str)]


def controller_metadata(folder):
    """The metadata file ``NAME.json`` of a generated controller folder and its contents.

    Parameters
    ----------
    folder : path-like

    Returns
    -------
    path : Path
    meta : dict
        With at least ``generator = "mpcgen"`` and ``prefix``.

    Raises
    ------
    FolderError
        The folder does not exist, has no such file or more than one, or the
        file is not valid JSON, each named in one line.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FolderError(f"{folder}: not a folder")
    found = []
    for path in sorted(folder.glob("*.json")):
        if path.name.startswith("."):
            continue
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except UnicodeDecodeError:
            raise FolderError(f"{path}: not UTF-8 text; regenerate the folder with mpcgen generate") from None
        except ValueError as exc:
            raise FolderError(f"{path}: not valid JSON ({exc}); regenerate the folder with mpcgen generate") \
                from None
        except OSError as exc:
            raise FolderError(f"{path}: cannot be read ({exc.strerror})") from None
        if isinstance(data, dict) and data.get("generator") == "mpcgen" and isinstance(data.get("prefix"), str):
            found.append((path, data))
    if not found:
        raise FolderError(f"{folder}: not a generated folder (no NAME.json written by mpcgen generate)")
    if len(found) > 1:
        raise FolderError(f"{folder}: more than one controller description: "
                          f"{', '.join(p.name for p, _ in found)}; a generated folder holds one")
    return found[0]


def is_mpcgen_folder(folder, legacy=None):
    """Whether ``folder`` was written by mpcgen: it has a manifest, or ``legacy(folder)`` says so."""
    if manifest_files(folder) is not None:
        return True
    return bool(legacy is not None and legacy(Path(folder)))


def _pid_alive(pid):
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_temporaries(parent, name=None):
    """Remove the temporary and backup folders in ``parent`` whose writing process is gone.

    Parameters
    ----------
    parent : path
    name : str, optional
        Only those of this folder name.

    Returns
    -------
    list of pathlib.Path
        The folders removed.
    """
    removed = []
    try:
        entries = list(Path(parent).iterdir())
    except OSError:
        return removed
    for entry in entries:
        m = _TEMP_RE.match(entry.name)
        if not m or not entry.is_dir() or (name is not None and m["name"] != name):
            continue
        if not _pid_alive(int(m["pid"])):
            target = Path(parent) / m["name"]
            if m["kind"] == "old" and (entry / "folder").is_dir() and not target.exists():
                os.replace(entry / "folder", target)     # killed between the renames: the old folder back
            shutil.rmtree(entry, ignore_errors=True)
            removed.append(entry)
    return removed


@contextlib.contextmanager
def _exit_on_termination():
    """SIGTERM and SIGHUP raise SystemExit (so ``finally`` blocks run) while the block runs."""
    def handler(signum, frame):
        raise SystemExit(128 + signum)

    previous = {}
    try:
        for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
            if sig is not None:
                previous[sig] = signal.signal(sig, handler)
    except ValueError:          # not the main thread: signals stay as they are
        previous = {}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def _all_files(root):
    return sorted(str(p.relative_to(root)) for p in Path(root).rglob("*") if p.is_file() and p.name != MANIFEST)


def _previous_files(out, legacy):
    """The files mpcgen wrote into an existing ``out`` (None when there is nothing there)."""
    try:
        if not out.exists() or not any(out.iterdir()):
            return None
    except FileNotFoundError:       # another writer is swapping it in right now: nothing there this instant
        return None
    previous = manifest_files(out)
    if previous is None:
        if legacy is None or not legacy(out):
            raise FolderError(f"{out}: the folder exists and was not made by mpcgen (no {MANIFEST}); "
                              "refusing to overwrite it; choose another output folder")
        previous = _all_files(out)          # an mpcgen folder from before manifests: all its files are mpcgen's
    return previous


@contextlib.contextmanager
def _locked(folder):
    """An exclusive lock on a folder (flock on its descriptor; no lock where flock is missing)."""
    try:
        import fcntl
    except ImportError:                     # not POSIX
        yield
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def _output_path(out):
    """The folder to write for ``out``: a symbolic link's target; refused when it holds the current folder."""
    given = Path(out)
    out = Path(os.path.normpath(given))         # "g/." is "g"; ".." and "." are checked below
    if out.is_symlink():
        target = Path(os.path.realpath(out))
        if target.exists() and not target.is_dir():
            raise FolderError(f"{given}: is a symbolic link to {target}, which is not a folder")
        out = target                            # write into the link's target, the link stays
    try:
        here = Path.cwd().resolve()
    except OSError:                             # the current folder was removed: nothing to protect
        here = None
    if here is not None and (out.resolve() == here or out.resolve() in here.parents):
        raise FolderError(f"{given}: is the current folder or one of its parents; mpcgen replaces its output "
                          "folder as a whole, so it writes a folder of its own: give a new or generated "
                          "folder (e.g. -o generated/NAME)")
    return out


def _refuse_clashes(out, users, written):
    """Refuse when a file the user put into ``out`` is where the new generation writes (one line naming it)."""
    written = set(written)
    above = {str(p) for w in written for p in Path(w).parents if str(p) != "."}
    for rel in sorted(users):
        parents = {str(p) for p in Path(rel).parents if str(p) != "."}
        if rel in written or rel in above or parents & written:
            raise FolderError(f"{out / rel}: a file mpcgen did not write, where the new generation writes "
                              f"{'one' if rel in written else 'a folder' if rel in above else 'a file'}; "
                              "refusing to overwrite it; move it away or choose another output folder")


def install_folder(out, write, kind, legacy=None):
    """Write a folder atomically: ``write(tmp)`` fills a temporary folder that then replaces ``out``.

    Parameters
    ----------
    out : path
        The folder to write.
    write : callable
        ``write(tmp_path)`` writes every file; an exception leaves ``out`` as it was.
    kind : str
        What the folder holds (recorded in the manifest), e.g. ``"controller"`` or ``"study"``.
    legacy : callable, optional
        ``legacy(path) -> bool`` recognises an mpcgen folder written before manifests (all its
        files are then taken to be mpcgen's).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    FolderError
        ``out`` is a file, or a non-empty folder mpcgen did not write, or cannot be written.
    """
    out = _output_path(out)
    if out.exists() and not out.is_dir():
        raise FolderError(f"{out}: exists and is not a folder")
    parent = out.parent if str(out.parent) else Path(".")
    if parent.is_dir():
        with _locked(parent):                       # not while another writer swaps its folder in
            _previous_files(out, legacy)            # refuse a foreign folder before any work
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FolderError(f"{out}: cannot create the parent folder: {exc.strerror}") from None
    remove_stale_temporaries(parent)
    tag = f"{os.getpid()}-"
    with _exit_on_termination():
        try:
            tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-{tag}", dir=parent))
        except OSError as exc:
            raise FolderError(f"{out}: cannot create a folder there: {exc.strerror}") from None
        backup = None
        try:
            write(tmp)
            written = _all_files(tmp)
            with _locked(parent):                   # one writer swaps at a time
                previous = _previous_files(out, legacy)
                if previous is not None:            # carry the user's own files over
                    _refuse_clashes(out, set(_all_files(out)) - set(previous), written)
                    ours = set(previous) | set(written)
                    for rel in _all_files(out):
                        if rel not in ours:
                            target = tmp / rel
                            target.parent.mkdir(parents=True, exist_ok=True)
                            shutil.copy2(out / rel, target)
                (tmp / MANIFEST).write_text(json.dumps({"generator": "mpcgen", "kind": kind, "files": written},
                                                       indent=1) + "\n")
                os.chmod(tmp, 0o755)
                if out.exists():
                    backup = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-{tag}", dir=parent))
                    os.replace(out, backup / "folder")
                os.replace(tmp, out)
        except OSError as exc:
            raise FolderError(f"{out}: writing the folder failed: {exc}") from None
        finally:
            if backup is not None and (backup / "folder").exists() and not out.exists():
                os.replace(backup / "folder", out)       # interrupted between the renames: the old folder back
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
            if backup is not None:
                shutil.rmtree(backup, ignore_errors=True)
    return out
