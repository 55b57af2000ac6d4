"""Atomic file writes: a reader (or a crash) sees the old file or the new one, never half of one.

Every card, result, summary, config, checkpoint and stored map goes through here: the bytes go
to a temporary file in the same folder (so the rename cannot cross file systems), are fsynced,
and the temporary file is renamed over the target; the folder is then fsynced so the rename
itself survives a power cut.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

#: Permissions of a new file (before the umask): what ``open(path, "w")`` would give it.
_NEW_FILE_MODE = 0o666


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Replace ``path`` with ``data`` atomically; returns the path. The file keeps the mode of
    the one it replaces (a new one gets the usual umask-based mode)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fchmod(fh.fileno(), _mode_for(path))
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """:func:`atomic_write_bytes` of ``text`` in UTF-8."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def _mode_for(path: Path) -> int:
    try:
        return os.stat(path).st_mode & 0o777
    except OSError:
        umask = os.umask(0)  # reading the umask means setting it; put it straight back
        os.umask(umask)
        return _NEW_FILE_MODE & ~umask


def _fsync_dir(directory: Path) -> None:
    # Not every platform or file system lets a directory be opened and synced; the file's own
    # fsync already holds the data, so this is best effort.
    with contextlib.suppress(OSError):
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
