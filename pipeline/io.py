"""The one way this package writes files and folders: all at once, with ordinary permissions.

Everything is written under a temporary name beside its destination and renamed into place
only when complete, so an interrupted or failing writer never leaves a partial file or folder
behind. Finished files get mode 0644 and folders 0755 (``tempfile`` would leave them 0600 and
0700).

* :func:`atomic_file` -- yields a temporary path (same suffix) that replaces ``path`` on success;
* :func:`write_bytes`, :func:`write_text` -- the same for content already in memory;
* :func:`atomic_dir` -- yields a temporary folder that becomes ``out`` on success (or, with
  ``merge``, whose entries replace the same-named entries of an existing ``out``).
* :func:`check_output_path` -- refuses, before any work, an output that cannot be written
  (under a regular file, on a read-only file system, a file where a folder is wanted, ...).
* :func:`claim_output` -- the same check, then holds the output against other writers (a lock
  file ``.<name>.lock`` beside it) until the command ends; a second writer is refused.

The final renames and the clean-up of the temporary names run with SIGINT/SIGTERM deferred
(:func:`pipeline.errors.signals_deferred`), so an interrupt leaves either the old or the new
output and no temporary file or folder.
"""
from __future__ import annotations

import contextlib
import errno
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterator

from .errors import InputError, one_line, raise_if_signalled, short_repr, signals_deferred

FILE_MODE = 0o644
DIR_MODE = 0o755


@contextlib.contextmanager
def atomic_file(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary file name beside ``path`` (same suffix); on success it replaces ``path``.

    The caller writes the file by name (``torch.save``, ``fig.savefig``, an EXR writer, ...).
    Missing parent folders are created.
    """
    path = Path(path)
    _make_parent(path, "output")
    try:
        fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix or ".tmp",
                                    dir=path.parent)
    except OSError as exc:
        raise InputError(f"cannot write {str(path)!r}: {exc.strerror or one_line(exc)}; "
                         "choose a writable place") from None
    os.close(fd)
    tmp = Path(name)
    done = False
    try:
        yield tmp
        raise_if_signalled()  # a signal that library code swallowed: write nothing
        with signals_deferred():
            os.chmod(tmp, FILE_MODE)
            os.replace(tmp, path)
            done = True
    finally:
        if not done:
            with signals_deferred():
                tmp.unlink(missing_ok=True)


def _make_parent(path: Path, what: str) -> None:
    """Create ``path``'s missing parent folders; InputError when that is impossible."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        blocker = _first_existing(path.parent)
        if blocker is not None and not blocker.is_dir():
            raise InputError(f"{what} {str(path)!r} cannot be created: {str(blocker)!r} is a "
                             "file, not a folder; choose another path") from None
        raise InputError(f"{what} {str(path)!r} cannot be created: "
                         f"{exc.strerror or one_line(exc)}; choose a writable place") from None


def _first_existing(path: Path) -> Path | None:
    """``path`` or its nearest ancestor that exists (as anything), or None."""
    for p in (path, *path.parents):
        try:
            if p.exists() or p.is_symlink():
                return p
        except OSError:
            return p
    return None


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
    if isinstance(out, str) and not out.strip():
        raise InputError(f"{what} is an empty name; name a folder")
    out = Path(out)
    if not merge and holds_cwd(out):  # rmtree + rename of '.' would delete and then fail
        raise InputError(f"{what} {str(out)!r} is the current folder or holds it, which cannot "
                         "be replaced from inside; name a new folder")
    if out.exists() and not out.is_dir():
        raise InputError(f"{what} {str(out)!r} is a file; name a folder")
    if out.is_dir() and any(out.iterdir()) and not (overwrite or merge):
        raise InputError(f"{what} {str(out)!r} is not empty; choose a new folder or pass "
                         "--overwrite")
    _make_parent(out, what)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    except OSError as exc:
        raise InputError(f"{what} {str(out)!r} cannot be written: "
                         f"{exc.strerror or one_line(exc)}; choose a writable place") from None
    try:
        yield tmp
        raise_if_signalled()  # a signal that library code swallowed: write nothing
        with signals_deferred():  # old or new output, never half of each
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
        with signals_deferred():
            shutil.rmtree(tmp, ignore_errors=True)


# ------------------------------------------------------------------ checks before the work
def holds_cwd(path: str | os.PathLike) -> bool:
    """Is ``path`` the current folder or one of its ancestors (a folder that cannot be replaced
    as a whole from inside it)?"""
    try:
        here, there = Path.cwd().resolve(), Path(path).resolve()
    except (OSError, RuntimeError):
        return False
    return there == here or there in here.parents


def check_output_path(path: str | os.PathLike, *, kind: str = "dir", what: str = "--out",
                      must_be_empty: bool = False, whole: bool = False) -> Path:
    """Refuse, before any work, an output that could not be written at the end.

    Args:
        path: the output folder (``kind="dir"``) or file (``kind="file"``).
        what: how messages name it (the option it came from).
        must_be_empty: a folder that exists must be empty (commands without ``--overwrite``).
        whole: the folder will be replaced as a whole (:func:`atomic_dir` without ``merge``):
            the current folder or one holding it is refused.
    Raises:
        InputError: an empty name, a file where a folder is wanted or the reverse, a non-empty
            folder with ``must_be_empty``, the current folder with ``whole``, a regular file
            among the parents, a first existing parent that cannot be written (permissions, a
            read-only file system), a name the system refuses (too long).
    """
    if kind not in ("dir", "file"):
        raise ValueError(f"kind must be 'dir' or 'file', got {kind!r}")
    if isinstance(path, str) and not path.strip():
        raise InputError(f"{what} is an empty name; name a {'folder' if kind == 'dir' else 'file'}")
    path = Path(path)
    try:
        return _check_output_path(path, kind, what, must_be_empty, whole)
    except OSError as exc:  # e.g. ENAMETOOLONG from stat()
        raise InputError(f"{what} {short_repr(str(path))} cannot be used: "
                         f"{exc.strerror or one_line(exc)}; choose another path") from None


def _check_output_path(path: Path, kind: str, what: str, must_be_empty: bool,
                       whole: bool) -> Path:
    if kind == "dir" and whole and holds_cwd(path):
        raise InputError(f"{what} {str(path)!r} is the current folder or holds it, which cannot "
                         "be replaced from inside; name a new folder")
    if kind == "dir" and path.exists() and not path.is_dir():
        raise InputError(f"{what} {str(path)!r} is a file; name a folder")
    elif kind == "file" and path.is_dir():
        raise InputError(f"{what} {str(path)!r} is a folder; name a file")
    elif kind == "file" and path.exists() and not path.is_file():
        raise InputError(f"{what} {str(path)!r} is not a regular file (a device, pipe or "
                         "socket); name a file")
    if must_be_empty and path.is_dir() and any(path.iterdir()):
        raise InputError(f"{what} {str(path)!r} is not empty; choose a new folder or pass "
                         "--overwrite")
    base = _first_existing(path.parent if path.parent != path else path)
    if base is None:
        base = Path.cwd()
    if not base.is_dir():
        raise InputError(f"{what} {str(path)!r} cannot be created: {str(base)!r} is a file, "
                         "not a folder; choose another path")
    if not os.access(base, os.W_OK | os.X_OK):
        reason = "read-only file system" if _read_only(base) else "permission denied"
        raise InputError(f"{what} {str(path)!r} cannot be written: {str(base)!r} is not "
                         f"writable ({reason}); choose a writable place")
    return path


def _read_only(path: Path) -> bool:
    try:
        return bool(os.statvfs(path).f_flag & os.ST_RDONLY)
    except (OSError, AttributeError):
        return False


@contextlib.contextmanager
def claim_output(path: str | os.PathLike, *, kind: str = "dir", what: str = "--out",
                 must_be_empty: bool = False, whole: bool = False) -> Iterator[Path]:
    """:func:`check_output_path`, then hold ``path`` against other writers while the block runs.

    The claim is an exclusive ``flock`` on ``.<name>.lock`` beside ``path`` (holding this
    process's id); it is removed at the end, and a killed process's lock is released by the
    system (the stale file is reused). Parent folders created for it are removed again when the
    block fails and they stayed empty. Creating the lock file is also the real test that the
    place is writable.

    Raises:
        InputError: see :func:`check_output_path`; or another run holds ``path``.
    """
    path = check_output_path(path, kind=kind, what=what, must_be_empty=must_be_empty,
                             whole=whole)
    parent = path.absolute().parent
    created = [p for p in (parent, *parent.parents) if not p.exists()]
    _make_parent(path.absolute(), what)
    lock = parent / f".{path.absolute().name}.lock"
    ok = False
    fd = None
    try:
        fd = _lock(lock, path, what)
        yield path
        ok = True
    finally:
        with signals_deferred():
            if fd is not None:
                try:
                    if os.path.samestat(os.fstat(fd), os.stat(lock)):
                        os.unlink(lock)
                except OSError:
                    pass
                os.close(fd)
            if not ok:
                for p in created:  # deepest first
                    try:
                        p.rmdir()
                    except OSError:
                        break


def _lock(lock: Path, path: Path, what: str) -> int:
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no claim, only the checks
        return os.open(os.devnull, os.O_RDONLY)
    for _ in range(10):
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise InputError(f"{what} {str(path)!r} cannot be written: "
                             f"{exc.strerror or one_line(exc)} in {str(lock.parent)!r}; choose "
                             "a writable place") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            try:
                pid = os.read(fd, 32).decode("ascii", "replace").strip() or "?"
            finally:
                os.close(fd)
            if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise InputError(f"{str(path)} is being written by another run (pid {pid}); "
                                 f"wait for it or choose another {what}") from None
            raise InputError(f"{what} {str(path)!r}: cannot lock {str(lock)!r} "
                             f"({exc.strerror or one_line(exc)})") from None
        try:  # the holder before us may have removed the file we opened: lock the new one
            if os.path.samestat(os.fstat(fd), os.stat(lock)):
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode())
                return fd
        except FileNotFoundError:
            pass
        os.close(fd)
    raise InputError(f"{what} {str(path)!r}: cannot take the lock {str(lock)!r}; retry")
