"""What native code does behind Python's back: the Ctrl-C it swallows, the stderr it writes.

**Ctrl-C.** CasADi checks for a signal inside its solvers and callbacks (IDAS's residual, the
linear solver's set-up) and turns the :class:`KeyboardInterrupt` that Python's handler raises
into a solver failure ("the residual function failed unrecoverably"), a ``RuntimeError``, or
returns with the exception still set (a ``SystemError``). Code that reports failures -- an
engine's :class:`~hedgedyn.errors.SimulationError`, a study that records a failed run -- would
then report the user's Ctrl-C as a failure, and ``except HedgedynError`` would swallow it.
:func:`interruptible` wraps the SIGINT (and a Python SIGTERM) handler while its body runs: the
handler records what it raised, any exception that follows it is replaced by the interrupt
itself, and :func:`check_interrupt` lets code that turns exceptions into results re-raise it
first. Contexts nest (an engine inside a study inside the CLI): the outermost one installs the
wrapper, all share what it recorded.

**stderr.** SUNDIALS and urdfdom print their diagnostics to the C-level stderr (file
descriptor 2), where Python cannot catch them: IDAS's "At t = 0.000138, mxstep steps taken
before reaching tout." before the exception CasADi raises without that time, urdfdom's parse
errors before the parser's one-line failure. :func:`captured_stderr` redirects descriptor 2
into a temporary file around such a call and hands back what was written, so the caller can
put it into its own exception (or drop it) instead of letting it reach the terminal.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import io
import os
import re
import signal
import sys
import tempfile
import threading
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

__all__ = [
    "STARTING_INTERRUPTED",
    "CapturedStderr",
    "Interrupts",
    "captured_stderr",
    "check_interrupt",
    "exit_if_starting_command",
    "idas_diagnostic",
    "idas_time",
    "interruptible",
    "interrupts_as_themselves",
    "restore_stderr",
    "started_as_command",
]


class Interrupts:
    """What the temporary signal handlers of :func:`interruptible` caught.

    ``pending`` is the exception a handler raised (a :class:`KeyboardInterrupt`, or whatever the
    handler it wraps raises, e.g. the CLI's SIGTERM), None if no signal came.
    """

    __slots__ = ("depth", "pending")

    def __init__(self) -> None:
        self.pending: BaseException | None = None
        self.depth = 0

    def check(self) -> None:
        """Re-raise the caught interrupt, if any (call it before reporting any failure)."""
        if self.pending is not None:
            raise self.pending


#: The state shared by every active :func:`interruptible` context of the process.
_STATE = Interrupts()

_GUARDED = (signal.SIGINT, signal.SIGTERM)


def check_interrupt() -> None:
    """Re-raise the interrupt an active :func:`interruptible` context caught, if any.

    Call it in an ``except`` clause that turns exceptions into results (a failed run of a
    study, a NaN sample) before doing so: the exception may be the trace of a Ctrl-C that
    native code swallowed.
    """
    _STATE.check()


def _wrap(previous: Callable[..., Any], state: Interrupts) -> Callable[..., Any]:
    def handler(signum: int, frame: Any) -> None:
        try:
            previous(signum, frame)
        except BaseException as exc:
            if state.pending is None:
                state.pending = exc
            raise

    return handler


@contextlib.contextmanager
def interruptible() -> Iterator[Interrupts]:
    """Run the body with SIGINT (and a Python SIGTERM handler) recorded, then re-raised.

    The outermost context wraps the SIGINT handler in force (Python's default raises
    :class:`KeyboardInterrupt`): what it raises is recorded in the yielded
    :class:`Interrupts` and raised as usual. In Python code that interrupts at once; inside
    CasADi it may become a solver failure, a ``RuntimeError`` or a ``SystemError``, which the
    body must not report: it calls :meth:`Interrupts.check` (or :func:`check_interrupt`)
    before it raises or returns a failure, and on leaving any context, an exception raised
    after an interrupt is replaced by the interrupt itself (unless it is a
    :class:`KeyboardInterrupt` too, e.g. one that says what a study kept), and a body that
    returns normally after one raises it. A SIGTERM handler is wrapped only when it is a
    Python function (e.g. the CLI's, which raises a :class:`KeyboardInterrupt` subclass);
    ignored or default signals are left alone. Outside the main thread (where Python cannot
    set handlers, and receives no signal) this does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield Interrupts()
        return
    state = _STATE
    saved: list[tuple[int, Any]] = []
    outermost = state.depth == 0
    state.depth += 1
    try:
        if outermost:
            state.pending = None
            for sig in _GUARDED:
                previous = signal.getsignal(sig)
                if sig == signal.SIGINT and previous in (signal.SIG_DFL, None):
                    previous = signal.default_int_handler
                if callable(previous):
                    saved.append((sig, signal.getsignal(sig)))
                    signal.signal(sig, _wrap(previous, state))
        try:
            yield state
        except BaseException as exc:
            # a KeyboardInterrupt raised in its place (e.g. one saying what a study kept) is
            # the interrupt, told better: it stays
            if state.pending is not None and not isinstance(exc, KeyboardInterrupt):
                raise state.pending from None
            raise
        state.check()
    finally:
        state.depth -= 1
        if outermost:
            restore_stderr()  # a capture an interrupt cut short
            for sig, previous in reversed(saved):
                signal.signal(sig, previous)
            state.pending = None


F = TypeVar("F", bound=Callable[..., Any])


def interrupts_as_themselves(function: F) -> F:
    """Decorate a public function so that its body runs inside :func:`interruptible`: a
    Ctrl-C anywhere in it (compiling, solving, training) propagates as the
    :class:`KeyboardInterrupt` itself, never as the failure native code made of it."""

    @functools.wraps(function)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with interruptible():
            return function(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


#: The line of a ``hedgedyn`` command interrupted before it started its work.
STARTING_INTERRUPTED = (
    "hedgedyn: interrupted while starting; nothing was written; run the same command again "
    "to start over"
)


def started_as_command() -> bool:
    """Whether this process is the ``hedgedyn`` command (or ``python -m hedgedyn``)."""
    argv = list(getattr(sys, "orig_argv", ()))
    by_module = "-m" in argv[:-1] and argv[argv.index("-m") + 1] == "hedgedyn"
    return by_module or os.path.basename(sys.argv[0] if sys.argv else "") == "hedgedyn"


def exit_if_starting_command() -> None:
    """In an ``except KeyboardInterrupt`` around the imports of the ``hedgedyn`` command
    (importing takes about a second): one line on stderr and exit status 130, as anywhere
    later in the command. Returns if this process is not the command (a script importing
    hedgedyn): the caller re-raises the interrupt."""
    if started_as_command():
        sys.stderr.write(STARTING_INTERRUPTED + "\n")
        raise SystemExit(130) from None


class CapturedStderr:
    """The text native code wrote to file descriptor 2 inside :func:`captured_stderr`."""

    __slots__ = ("text",)

    def __init__(self) -> None:
        self.text = ""


_SINK: dict[int, Any] = {}  # pid -> the temporary file descriptor 2 is redirected into


def _sink() -> Any:
    pid = os.getpid()
    if pid not in _SINK:  # one per process (a forked child must not share its parent's)
        _SINK.clear()
        _SINK[pid] = tempfile.TemporaryFile(mode="w+b")  # noqa: SIM115 - kept open, reused
        atexit.register(_SINK[pid].close)
    return _SINK[pid]


#: The captures in force, innermost last: (saved descriptor 2, Python's sys.stderr).
_CAPTURES: list[tuple[int, Any]] = []


def restore_stderr() -> None:
    """Undo every :func:`captured_stderr` still in force (innermost first).

    A Ctrl-C can land between the statements of :func:`captured_stderr`'s set-up, before the
    ``with`` block is entered (and its exit would run); :func:`interruptible` calls this on
    leaving, so that the report of the interrupt reaches the real stderr.
    """
    while _CAPTURES:
        saved, python = _CAPTURES[-1]
        os.dup2(saved, 2)
        sys.stderr = python
        _CAPTURES.pop()
        os.close(saved)


class captured_stderr:  # noqa: N801 - used as a function: ``with captured_stderr() as err``
    """Redirect the process's file descriptor 2 into a temporary file around the body.

    ``with captured_stderr() as err:`` gives a :class:`CapturedStderr` whose ``text`` holds,
    after the body, what was written to the descriptor (C libraries' ``fprintf(stderr,
    ...)``) and to Python's ``sys.stderr`` (CasADi's messages go there: it is flushed first and
    swapped meanwhile, also when it is not descriptor 2, e.g. a notebook's or a test runner's).
    Nothing reaches the real stderr; the caller decides what to do with it. Cheap enough to
    wrap every sample of a run (four system calls; the file is reused). The descriptor is
    process-wide, so only the main thread captures; in other threads the body runs with
    stderr as it is. Each step is recorded before it is taken, so that an interrupt between
    two of them is undone by :func:`restore_stderr`.
    """

    __slots__ = ("_captured", "_depth")

    def __enter__(self) -> CapturedStderr:
        self._captured = CapturedStderr()
        self._depth = -1
        if threading.current_thread() is not threading.main_thread():
            return self._captured
        with contextlib.suppress(Exception):
            sys.stderr.flush()
        try:
            saved = os.dup(2)
        except OSError:  # no descriptor 2 (a daemon): nothing to capture
            return self._captured
        _CAPTURES.append((saved, sys.stderr))
        self._depth = len(_CAPTURES)
        sys.stderr = io.StringIO()
        os.dup2(_sink().fileno(), 2)
        return self._captured

    def __exit__(self, *exc: object) -> None:
        if self._depth < 0 or len(_CAPTURES) < self._depth:
            return  # not captured, or undone already by restore_stderr
        buffer = sys.stderr
        said = buffer.getvalue() if isinstance(buffer, io.StringIO) else ""
        while len(_CAPTURES) >= self._depth:  # this capture and any left inside it
            saved, python = _CAPTURES[-1]
            os.dup2(saved, 2)
            sys.stderr = python
            _CAPTURES.pop()
            os.close(saved)
        if self._depth > 1:
            return  # nested: the outer capture reads the file
        fd = _sink().fileno()
        size = os.lseek(fd, 0, os.SEEK_CUR)  # the writes moved the shared offset from 0
        if size:
            said = os.pread(fd, size, 0).decode("utf-8", "replace") + said
            os.ftruncate(fd, 0)
            os.lseek(fd, 0, os.SEEK_SET)
        self._captured.text = said


_IDAS_TIME = re.compile(r"\bAt t\s*=\s*([-+0-9.eE]+)")


def idas_time(text: str) -> float | None:
    """The last time SUNDIALS names in its diagnostics ("At t = 0.000138, ..."), or None."""
    found = _IDAS_TIME.findall(text)
    if not found:
        return None
    try:
        return float(found[-1].rstrip("."))
    except ValueError:
        return None


def idas_diagnostic(text: str) -> tuple[float | None, str]:
    """The time and the words of SUNDIALS' diagnostics captured from stderr.

    ``"At t = 3.75e-06, , mxstep steps taken before reaching tout."`` gives
    ``(3.75e-06, "mxstep steps taken before reaching tout")``; several lines are joined with
    "; " (the time is the last one named). ``(None, "")`` if there is nothing.
    """
    words = []
    for line in text.splitlines():
        line = _IDAS_TIME.sub("", line).strip().lstrip(",").strip()
        line = line.lstrip(", ").rstrip(".").strip()
        if line and line not in words:
            words.append(line)
    return idas_time(text), "; ".join(words)
