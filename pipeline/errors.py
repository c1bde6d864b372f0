"""Input errors that CLIs turn into one line on stderr and exit code 2; the input limits; the
bounded JSON reader; the command-line edge (one-line messages, exit codes, SIGINT/SIGTERM).

* :class:`InputError` -- bad user input; ``error: <message>``, exit status 2, nothing written.
* The limits (``MAX_*``, ``SEED_MAX``): the one place they are chosen; docs/formats.md,
  "Limits", lists them. Every entry point checks against these and names the limit it hit.
* :func:`read_json_file`, :func:`parse_json` -- JSON with bounded size, nesting and integer
  length (a 100,000-deep array or a 5,001-digit index is refused, not a RecursionError).
* :func:`run_cli` -- the edge every command line goes through: an InputError is one line and
  exit 2, Ctrl-C is ``interrupted`` and exit 130, SIGTERM ``terminated`` and exit 143, and both
  unwind through ``finally`` blocks so that temporary files and folders are removed.
"""
from __future__ import annotations

import contextlib
import io
import json
import os
import reprlib
import signal
import stat
import sys
import tempfile
import threading
import warnings
from pathlib import Path
from typing import Callable, Iterator

# ---------------------------------------------------------------------------------- limits
MAX_JSON_BYTES = 16 * 2**20          # any JSON input file (graph, layout, camera, cut-offs, ...)
MAX_JSON_DEPTH = 64                  # nesting of arrays/objects (our formats need 4)
MAX_JSON_INT_DIGITS = 20             # digits of one JSON integer (2^64 has 20)
MAX_OBJECTS = 200                    # objects of one scene graph or layout
MAX_RELATIONS = 20_000               # relations of one scene graph (200 objects, every pair once)
MAX_LENGTH_M = 1000.0                # room sides, box coordinates and target depths, metres
MAX_RESOLUTION = 4096                # image side in pixels (render, refinement, pictures, export)
MAX_SPP = 65536                      # samples per pixel
MAX_SAMPLES_PER_IMAGE = 2**26        # width x height x spp of one rendered image (67 M)
SEED_MAX = 2**32 - 1                 # seeds are 0..2^32-1
MAX_LAYOUTS = 1000                   # -n of sample, generate, exemplar, pictures sheet
MAX_EVALUATE_N = 50_000              # evaluate --n and --diversity-graphs (the largest split)
MAX_STEPS = 100_000                  # refinement steps per attempt
MAX_ATTEMPTS = 1000                  # refinement attempts
MAX_THREADS = 256                    # render / torch threads


class InputError(ValueError):
    """Bad user input: a malformed file, an unknown name, a wrong shape.

    The message is one line that names the problem and the fix. CLIs print it as
    ``error: <message>`` and exit with status 2 without writing any output.
    """


class InputWarning(UserWarning):
    """Input that works but will likely give a poor result (a room too small for the graph's
    furniture). The message is one line naming the problem and what to do; CLIs print it as
    ``warning: <message>`` on stderr and go on."""


def _show_input_warning(default):
    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, InputWarning):
            print(f"warning: {one_line(message)}", file=sys.stderr, flush=True)
        else:
            default(message, category, filename, lineno, file, line)
    return show


def one_line(message: object) -> str:
    """``message`` as one line (a library's multi-line text joined with spaces)."""
    return " ".join(part.strip() for part in str(message).splitlines() if part.strip())


def short_repr(value: object, limit: int = 80) -> str:
    """A bounded, one-line ``repr`` for messages: nested (even 100,000 levels deep), huge or
    multi-line values (numpy arrays) do not blow up the message or the stack."""
    r = reprlib.Repr()
    r.maxlevel, r.maxstring, r.maxother, r.maxlong = 3, 40, 40, 24
    r.maxlist = r.maxtuple = r.maxdict = r.maxset = 6
    try:
        text = one_line(r.repr(value))
    except Exception:  # noqa: BLE001 -- a broken __repr__
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def check_int(value, name: str, lo: int, hi: int, *, hint: str = "") -> int:
    """``value`` if it is an integer in ``lo..hi``, else an InputError naming the range."""
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise InputError(f"{name} must be an integer in {lo}..{hi}, got {value!r}{hint}")
    return value


def check_seed(value, name: str = "--seed") -> int:
    return check_int(value, name, 0, SEED_MAX)


def check_image(resolution, spp, *, what: str = "", pixels: int | None = None) -> None:
    """``--resolution`` in 1..MAX_RESOLUTION, ``--spp`` in 1..MAX_SPP and their product within
    MAX_SAMPLES_PER_IMAGE (``pixels``: the image's pixel count, default resolution^2)."""
    prefix = f"{what}: " if what else ""
    if resolution is not None:
        check_int(resolution, f"{prefix}--resolution", 1, MAX_RESOLUTION)
    if spp is not None:
        check_int(spp, f"{prefix}--spp", 1, MAX_SPP)
    if resolution is not None and spp is not None:
        count = (pixels if pixels is not None else resolution * resolution) * spp
        if count > MAX_SAMPLES_PER_IMAGE:
            raise InputError(
                f"{prefix}--resolution {resolution} with --spp {spp} is {count:,} samples per "
                f"image; the limit is {MAX_SAMPLES_PER_IMAGE:,} (e.g. 1024 px at 64 spp): lower "
                "one of them")


DEVICE_TYPES = ("cpu", "cuda")  # torch devices the models run on


def check_device(device, what: str = "--device") -> str:
    """``device`` if the models can run there: ``cpu`` or ``cuda[:N]`` with that GPU present.
    InputError otherwise: not a torch device, a device type such as ``meta`` or ``mps`` that
    torch accepts but our models do not run on, CUDA absent or an index beyond the GPUs."""
    import torch

    try:
        parsed = torch.device(device)
    except (RuntimeError, TypeError, ValueError):
        raise InputError(f"{what} {short_repr(device)} is not a torch device; use cpu or "
                         "cuda") from None
    if parsed.type not in DEVICE_TYPES:
        raise InputError(f"{what} {short_repr(device)}: the models run on cpu or cuda, not "
                         f"{parsed.type!r}")
    if parsed.type == "cuda":
        if not torch.cuda.is_available():
            raise InputError(f"{what} {short_repr(device)}: CUDA is not available here; use "
                             "cpu")
        count = torch.cuda.device_count()
        if parsed.index is not None and parsed.index >= count:
            raise InputError(f"{what} {short_repr(device)}: this machine has {count} CUDA "
                             f"device(s), 0..{count - 1}")
    return device


# ------------------------------------------------------------------------------------ JSON
class _LongInt(ValueError):
    pass


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_JSON_INT_DIGITS:
        raise _LongInt(len(text.lstrip("-")))
    return int(text)


def _too_deep(data: object, limit: int) -> bool:
    if not isinstance(data, (list, dict)):
        return False
    stack = [(data, 1)]
    while stack:
        item, depth = stack.pop()
        if depth > limit:
            return True
        children = item.values() if isinstance(item, dict) else item
        stack.extend((c, depth + 1) for c in children if isinstance(c, (list, dict)))
    return False


def parse_json(text: str, *, where: str) -> object:
    """Parse JSON text with the limits above; InputError (naming ``where``) on any problem."""
    if len(text) > MAX_JSON_BYTES:
        raise InputError(f"{where} is {len(text) / 2**20:.1f} MB of JSON; the limit is "
                         f"{MAX_JSON_BYTES // 2**20} MB")
    try:
        data = json.loads(text, parse_int=_bounded_int)
    except _LongInt as exc:
        raise InputError(f"{where} holds an integer of {exc.args[0]} digits; the limit is "
                         f"{MAX_JSON_INT_DIGITS} digits") from None
    except RecursionError:
        data = None
        deep = True
    except json.JSONDecodeError as exc:
        raise InputError(
            f"{where} is not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg}); "
            "fix the syntax") from None
    else:
        deep = _too_deep(data, MAX_JSON_DEPTH)
    if deep:
        raise InputError(f"{where} nests arrays/objects deeper than {MAX_JSON_DEPTH} levels; "
                         "this is not a file of ours")
    return data


def read_json_file(path: str | Path, *, what: str) -> object:
    """Parse a JSON file, raising InputError with the file name and the parse position.

    Refused: a missing file, a folder or device, more than MAX_JSON_BYTES, nesting deeper than
    MAX_JSON_DEPTH, integers longer than MAX_JSON_INT_DIGITS, invalid UTF-8 or JSON.
    """
    where = f"{what} file {str(path)!r}"
    if isinstance(path, str) and not path.strip():
        raise InputError(f"{what}: the file name is empty; pass a JSON file")
    try:
        path = Path(path)
        st = path.stat()
    except FileNotFoundError:
        raise InputError(f"{where} does not exist; check the path") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read {where}: {one_line(exc)}") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"{where} is a folder; pass a JSON file")
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"{where} is not a regular file (a device, pipe or socket); pass a "
                         "JSON file")
    if st.st_size > MAX_JSON_BYTES:
        raise InputError(f"{where} is {st.st_size / 2**20:.1f} MB; JSON inputs may be at most "
                         f"{MAX_JSON_BYTES // 2**20} MB")
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_JSON_BYTES + 1)
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"cannot read {where}: not UTF-8 text (byte {exc.start}); pass a "
                         "JSON file") from None
    except OSError as exc:
        raise InputError(f"cannot read {where}: {one_line(exc)}") from None
    return parse_json(text, where=where)


# ------------------------------------------------------------------ library noise on fd 1, 2
@contextlib.contextmanager
def captured_output() -> Iterator[list[str]]:
    """Capture what C/C++ libraries print on file descriptors 1 and 2 (OpenEXR prints its own
    lines about corrupt files, on both) and through ``sys.stdout`` / ``sys.stderr``. Yields a
    list that holds the captured texts (stderr's first) once the block ends."""
    box: list[str] = []
    saved: dict[int, int] = {}
    try:
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        for fd in (1, 2):
            saved[fd] = os.dup(fd)
    except (OSError, ValueError, AttributeError):  # no real fds 1, 2 (an embedding host)
        for fd in saved.values():
            os.close(fd)
        yield box
        return
    py_err, py_out = io.StringIO(), io.StringIO()  # bindings may print through sys.stdout
    with tempfile.TemporaryFile() as err, tempfile.TemporaryFile() as out, \
            contextlib.redirect_stderr(py_err), contextlib.redirect_stdout(py_out):
        os.dup2(err.fileno(), 2)
        os.dup2(out.fileno(), 1)
        try:
            yield box
        finally:
            for stream in (sys.stdout, sys.stderr):
                try:
                    stream.flush()
                except (OSError, ValueError):
                    pass
            for fd, copy in saved.items():
                os.dup2(copy, fd)
                os.close(copy)
            for tmp in (err, out):
                tmp.seek(0)
                box.append(tmp.read().decode("utf-8", "replace"))
            box += [py_err.getvalue(), py_out.getvalue()]


# ------------------------------------------------------------------------ the command line
def worker_ignores_interrupts() -> None:
    """Initializer of worker processes: Ctrl-C reaches the whole process group, and only the
    parent reports it (the pool's exit then terminates the workers), so workers ignore it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class Terminated(BaseException):
    """SIGTERM arrived. Like KeyboardInterrupt it is no Exception, so ``except Exception``
    never swallows it, and it unwinds through ``finally`` blocks (temporary outputs removed)."""


_received: int | None = None     # the first SIGINT/SIGTERM of this run_cli
_pending = False                 # it arrived inside signals_deferred: raise at its end
_defer_depth = 0
_handlers_installed = False
_reminders = 0
REMINDER_S = 1.0                 # a signal swallowed by library code is raised again this often
MAX_REMINDERS = 30


def _stop_listening() -> None:
    """After the first signal: ignore more, so a second Ctrl-C cannot cut the clean-up short."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)


def _raise_for(signum: int) -> None:
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Terminated(signum)


def _on_signal(signum, frame) -> None:
    global _received, _pending
    if _received is None:
        _received = signum
        _stop_listening()
        # Library code may catch the exception (Dr.Jit turns it into a RuntimeError, a
        # finalizer only reports it): raise it again every REMINDER_S until run_cli has it.
        if hasattr(signal, "setitimer"):
            signal.signal(signal.SIGALRM, _on_reminder)
            signal.setitimer(signal.ITIMER_REAL, REMINDER_S, REMINDER_S)
    if _defer_depth:
        _pending = True
        return
    _raise_for(_received)


def _on_reminder(signum, frame) -> None:
    global _reminders, _pending
    if _received is None or not _handlers_installed:
        return
    _reminders += 1
    if _reminders > MAX_REMINDERS:
        signal.setitimer(signal.ITIMER_REAL, 0)
        return
    if _defer_depth:
        _pending = True
        return
    _raise_for(_received)


def raise_if_signalled() -> None:
    """Raise the SIGINT/SIGTERM this run received, if any (the atomic writers call it before
    they commit: nothing is written after a signal, even one that library code swallowed)."""
    if _received is not None and _handlers_installed:
        _raise_for(_received)


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """SIGINT/SIGTERM arriving inside take effect when the block ends (used around the atomic
    writers' final renames and clean-up). Only with :func:`run_cli`'s handlers installed."""
    global _defer_depth, _pending
    _defer_depth += 1
    try:
        yield
    finally:
        _defer_depth -= 1
        if _defer_depth == 0 and _pending:
            _pending = False
            if _handlers_installed and _received is not None:
                _raise_for(_received)


def _quiet_unraisable(hook):
    def quiet(info):  # "Exception ignored in ...": a signal raised inside a finalizer
        if isinstance(info.exc_value, (KeyboardInterrupt, Terminated)):
            return
        hook(info)
    return quiet


def run_cli(main: Callable[[], int | None]) -> int:
    """Run a command-line ``main`` and return its exit status.

    InputError: ``error: <one line>``, 2. Ctrl-C: ``interrupted``, 130. SIGTERM:
    ``terminated``, 143 (also when library code wrapped or swallowed the interrupt). A closed
    stdout (``| head``): silent, 141. Other exceptions pass.
    """
    global _handlers_installed, _received, _pending, _reminders
    previous = {}
    hook = sys.unraisablehook
    _received, _pending, _reminders = None, False, 0
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, _on_signal)
        if hasattr(signal, "SIGALRM"):
            previous[signal.SIGALRM] = signal.getsignal(signal.SIGALRM)
        _handlers_installed = True
        sys.unraisablehook = _quiet_unraisable(hook)

    def signalled() -> int:
        if _received == signal.SIGINT:
            print("interrupted", file=sys.stderr, flush=True)
            return 130
        print("terminated", file=sys.stderr, flush=True)
        return 143

    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_input_warning(warnings.showwarning)
            status = int(main() or 0)
    except (KeyboardInterrupt, Terminated) as exc:
        if _received is None:  # a KeyboardInterrupt without our handler (another thread's)
            print("terminated" if isinstance(exc, Terminated) else "interrupted",
                  file=sys.stderr, flush=True)
            return 143 if isinstance(exc, Terminated) else 130
        return signalled()
    except InputError as exc:
        if _received is not None:
            return signalled()
        print(f"error: {one_line(exc)}", file=sys.stderr, flush=True)
        return 2
    except BrokenPipeError:
        try:  # stdout's reader went away: no "Exception ignored" at exit either
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError, AttributeError):
            pass
        return 141
    except BaseException:
        if _received is not None:  # e.g. Dr.Jit's RuntimeError around our KeyboardInterrupt
            return signalled()
        raise
    finally:
        if hasattr(signal, "setitimer") and _handlers_installed:
            signal.setitimer(signal.ITIMER_REAL, 0)
        for sig, handler in previous.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
        if _handlers_installed:
            sys.unraisablehook = hook
        _handlers_installed = False
        _pending = False
    if _received is not None:  # swallowed by library code; the writers refused to commit
        return signalled()
    return status
