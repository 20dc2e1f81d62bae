"""Output paths: checks done before any work starts, so a bad path costs nothing, and
files that replace an old one only once they are done."""
from __future__ import annotations

import os
import tempfile

from reference_solver.errors import InputError


def check_writable(path: str) -> None:
    """Raise InputError when ``path`` cannot be created or overwritten."""
    if not str(path):
        raise InputError("cannot write '': the file name is empty")
    folder = os.path.dirname(os.path.abspath(path)) or "."
    if os.path.isdir(path):
        raise InputError(f"cannot write {path}: it is a directory")
    if not os.path.isdir(folder):
        raise InputError(f"cannot write {path}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK) or (os.path.exists(path) and not os.access(path, os.W_OK)):
        raise InputError(f"cannot write {path}: permission denied")
    try:   # os.access says yes to root and on read-only file systems: try for real
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".vcrw-write-check-")
    except OSError as e:
        raise InputError(f"cannot write {path}: {e.strerror}") from None
    os.close(fd)
    os.remove(probe)


def ensure_dir(path: str) -> None:
    """Create an output folder (and parents), or raise InputError saying why not."""
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as e:
        raise InputError(f"cannot create folder {path}: {e.strerror}") from None
    if not os.access(path, os.W_OK):
        raise InputError(f"cannot write into folder {path}: permission denied")


class Staged:
    """Where a streamed output is written, so that no command loses an existing file.

    A new file is written at ``path`` itself, as it goes (a process killed mid-way
    leaves what it wrote there). Where a file is already at ``path``, the output is
    written beside it, at ``write_path`` (NAME.partial-XXXX.EXT, made when first
    asked for), and moved over the old file by ``commit``: the old file stays until
    the new one is finished, and a command that then fails on bad input
    (``discard``) leaves it as it was. A process killed while replacing a file
    leaves both."""

    def __init__(self, path: str):
        self.path = str(path)
        self._replacing = os.path.exists(self.path)
        self._write: str | None = None

    @property
    def write_path(self) -> str:
        if self._write is None:
            self._write = self.path
            if self._replacing:
                folder, name = os.path.split(os.path.abspath(self.path))
                stem, ext = os.path.splitext(name)
                fd, self._write = tempfile.mkstemp(dir=folder, prefix=f"{stem}.partial-",
                                                   suffix=ext)
                os.close(fd)
        return self._write

    def commit(self) -> None:
        """The output is done: it takes the place of the old file, if any."""
        if self._write is not None and self._write != self.path:
            os.replace(self._write, self.path)
            self._write = self.path

    def discard(self) -> None:
        """Remove what was written (an old file at ``path`` stays)."""
        if self._write is not None and os.path.exists(self._write):
            os.remove(self._write)
        self._write = None
