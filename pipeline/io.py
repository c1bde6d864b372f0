"""The one way this package writes files and folders: all at once, with ordinary permissions.

Everything is written under a temporary name beside its destination and renamed into place
only when complete, so an interrupted or failing writer never leaves a partial file or folder
behind. Finished files get mode 0644 and folders 0755 (``tempfile`` would leave them 0600 and
0700).

* :func:`atomic_file` -- yields a temporary path (same suffix) that replaces ``path`` on success;
* :func:`write_bytes`, :func:`write_text` -- the same for content already in memory;
* :func:`atomic_dir` -- yields a temporary folder that becomes ``out`` on success (or, with
  ``merge``, whose entries replace the same-named entries of an existing ``out``).
"""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterator

from .errors import InputError

FILE_MODE = 0o644
DIR_MODE = 0o755


@contextlib.contextmanager
def atomic_file(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary file name beside ``path`` (same suffix); on success it replaces ``path``.

    The caller writes the file by name (``torch.save``, ``fig.savefig``, an EXR writer, ...).
    Missing parent folders are created.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix or ".tmp",
                                dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_file(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    return write_bytes(path, text.encode("utf-8"))


def _set_modes(root: Path) -> None:
    for dirpath, dirnames, filenames in os.walk(root):
        os.chmod(dirpath, DIR_MODE)
        for name in filenames:
            os.chmod(os.path.join(dirpath, name), FILE_MODE)


@contextlib.contextmanager
def atomic_dir(out: str | os.PathLike, *, overwrite: bool = False, merge: bool = False,
               what: str = "--out") -> Iterator[Path]:
    """Yield a temporary folder beside ``out``; on success it becomes ``out``.

    Args:
        out: the destination folder. Without ``overwrite`` or ``merge`` it must not exist yet
            or be empty.
        overwrite: replace a non-empty ``out`` as a whole.
        merge: keep ``out`` and its other files; each entry of the temporary folder replaces
            the entry of the same name in ``out``.
        what: how error messages name ``out`` (the option it came from).
    Raises:
        InputError: ``out`` is a file, or a non-empty folder without ``overwrite``/``merge``.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"{what} {str(out)!r} is a file; name a folder")
    if out.is_dir() and any(out.iterdir()) and not (overwrite or merge):
        raise InputError(f"{what} {str(out)!r} is not empty; choose a new folder or pass "
                         "--overwrite")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        yield tmp
        _set_modes(tmp)
        if merge and out.is_dir():
            for entry in sorted(tmp.iterdir()):
                dest = out / entry.name
                if dest.is_dir():
                    shutil.rmtree(dest)
                os.replace(entry, dest)
        else:
            if out.exists():
                shutil.rmtree(out)
            os.replace(tmp, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
