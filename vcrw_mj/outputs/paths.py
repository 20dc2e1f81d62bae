"""Output-path checks done before any work starts, so a bad path costs nothing."""
from __future__ import annotations

import os
import tempfile

from reference_solver.errors import InputError


def check_writable(path: str) -> None:
    """Raise InputError when ``path`` cannot be created or overwritten."""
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
