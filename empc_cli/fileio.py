"""Atomic file writes: a temp file in the target directory, then ``os.replace``.

A crash, SIGKILL or Ctrl-C at any point leaves either the old file or the new
one, never a half-written file.

Temp files are named ``.<file name>.<host>-<pid>.<random>.tmp``: hidden, and
ending in ``.tmp``, so no glob of the real files (``*.partition.npz``,
``*.py``, ...) ever picks one up. Ctrl-C and ordinary errors remove them on
the way out. Only a SIGKILL (or a power cut) between the temp write and the
rename can leave one behind; the next successful write of the same file
removes it, once the process that made it (same host, its pid) is gone.
"""

from __future__ import annotations

import os
import re
import socket
import tempfile
from pathlib import Path

TEMP_SUFFIX = ".tmp"


def _host() -> str:
    """This machine's name, reduced to characters that are safe in a file name."""
    return re.sub(r"[^A-Za-z0-9_]", "_", socket.gethostname())[:32] or "host"


def _owner_tag() -> str:
    return f"{_host()}-{os.getpid()}"


def temp_prefix(path: Path) -> str:
    """The name prefix of every temp file made for ``path`` (by any process)."""
    return f".{path.name}."


def _mkstemp(path: Path):
    return tempfile.mkstemp(prefix=f"{temp_prefix(path)}{_owner_tag()}.", suffix=TEMP_SUFFIX, dir=path.parent)


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return True  # not a pid we can judge: keep the file
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # exists (another user's) or cannot tell: keep the file
    return True


def stale_temp_files(path) -> list:
    """Temp files left for ``path`` by processes of this host that no longer run (e.g. SIGKILLed)."""
    path = Path(path)
    prefix, host = temp_prefix(path), _host()
    out = []
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return out
    for entry in entries:
        name = entry.name
        if not (name.startswith(prefix) and name.endswith(TEMP_SUFFIX)):
            continue
        owner = name[len(prefix):-len(TEMP_SUFFIX)].split(".", 1)[0]
        tag_host, _, pid = owner.rpartition("-")
        if tag_host != host or not pid.isdigit():
            continue  # another machine's (shared directory) or not ours: leave it
        if int(pid) != os.getpid() and not _pid_alive(int(pid)):
            out.append(Path(entry.path))
    return sorted(out)


def remove_stale_temp_files(path) -> list:
    """Remove :func:`stale_temp_files` of ``path``; best effort, never raises. Returns what was removed."""
    removed = []
    for tmp in stale_temp_files(path):
        try:
            os.unlink(tmp)
            removed.append(tmp)
        except OSError:
            pass
    return removed


def _fsync_dir(directory: Path) -> None:
    """Make a rename in ``directory`` durable (best effort; not every platform allows it)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _write_temp(fd: int, tmp: str, data: bytes) -> None:
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.chmod(tmp, 0o644)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (creating parent directories)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = None
    try:
        fd, tmp = _mkstemp(path)
        _write_temp(fd, tmp, data)
        os.replace(tmp, path)
    except BaseException:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
        raise
    _fsync_dir(path.parent)
    remove_stale_temp_files(path)
    return path


def atomic_write_many(files: dict) -> list:
    """Write several ``{path: bytes}`` files; each atomically, all-or-nothing best effort.

    Every file is first written to its temp name; only when all temp files
    exist are they renamed into place (in the given order). An error or
    Ctrl-C before the renames leaves every old file; a SIGKILL during the
    renames leaves each file either old or new, never partial.
    """
    staged = []
    try:
        for path, data in files.items():
            path = Path(path)
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = _mkstemp(path)
            staged.append((tmp, path))
            _write_temp(fd, tmp, data)
        for tmp, path in staged:
            os.replace(tmp, path)
    except BaseException:
        for tmp, _ in staged:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
        raise
    for directory in sorted({path.parent for _, path in staged}):
        _fsync_dir(directory)
    for _, path in staged:
        remove_stale_temp_files(path)
    return [p for _, p in staged]
