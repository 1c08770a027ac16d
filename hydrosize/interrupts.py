"""Ctrl-C and SIGTERM: one handler records them; the code acts on them where it is safe.

A Python signal handler runs between bytecodes, so one that raises can do so
anywhere: inside numba's dispatcher or its cache loading, in h5py, in a
``__del__``. That gave segfaults, swallowed interrupts and ``SystemError``
tracebacks (issue 17). Here the handler only records the signal (and, the
first time, calls the stop hooks of a stage that can stop softly); the code
asks :func:`check` at its safe points (between the chunks of a numba kernel,
before a write) and that raises :class:`Interrupted` there.

- The command line installs the handler once for the whole process, as its
  first act (``hydrosize/__init__.py``), and never swaps it: a handler swapped
  in and out around a block loses a signal that lands during the swap.
- A run outside the command line (a library call, a test) has no handler
  installed and :func:`check` does nothing; :func:`command` installs one for
  a block.
- Inside :func:`deferred` (a stage that stops softly: the optimiser finishes
  its evaluations in hand and saves them) :func:`check` does not raise.
- Inside :func:`held` (a write) nothing ends the process.
- A second signal outside a write ends the process at once, with one line and
  the exit code 128 + its number ("a second Ctrl-C stops at once"): nothing
  is raised into code that cannot take it, and every artefact is written
  through a temporary and a rename, so none is left half written.
- Worker processes call :func:`disarm`: only the parent decides what an
  interrupt means.
"""
from __future__ import annotations

import os
import signal
import sys
import threading
from contextlib import contextmanager

__all__ = ["SIGNALS", "act_on", "acted_on", "check", "command", "deferred", "disarm", "held", "install",
           "installed", "Interrupted", "launched_as_the_command", "received", "record", "settle",
           "signal_name"]

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(BaseException):
    """A Ctrl-C or SIGTERM acted on at a safe point.

    A ``BaseException``, as ``KeyboardInterrupt`` is: no ``except Exception``
    (a failed sweep point, a failed evaluation) may take it for a failure.

    Parameters
    ----------
    signum : int
        The number of the signal acted on (the first received).

    Attributes
    ----------
    signum : int
        The signal's number.
    """

    def __init__(self, signum: int):
        self.signum = int(signum)
        super().__init__(f"interrupted by {self.name}")

    @property
    def name(self) -> str:
        """``SIGINT`` or ``SIGTERM``."""
        return signal_name(self.signum)

    @property
    def exit_code(self) -> int:
        """128 + the signal's number: 130 for Ctrl-C, 143 for SIGTERM."""
        return 128 + self.signum


def signal_name(signum: int) -> str:
    """``SIGINT`` for 2, ``SIGTERM`` for 15.

    Parameters
    ----------
    signum : int
        A signal's number (ValueError for one that names no signal).
    """
    return signal.Signals(signum).name


class _State:
    def __init__(self):
        self.installed = False  # the handler is in place (for the process, or for a command block)
        self.process_wide = False  # installed for the whole process (the command line's)
        self.received = []      # signal numbers, in order of arrival
        self.hooks = []         # stop hooks of the stages that stop softly, called on the first signal
        self.deferring = 0      # depth of deferred() blocks
        self.holding = 0        # depth of held() blocks
        self.acted_on = False   # the command has said what the signals did


_STATE = _State()


def _handler(signum, frame):
    state = _STATE
    state.received.append(signum)
    if len(state.received) == 1:
        for hook in list(state.hooks):
            hook()
        return
    if state.holding:
        return  # the write finishes; the command acts on the signal after it
    try:
        sys.stdout.flush()
    except Exception:  # a closed or broken stdout must not stop the exit
        pass
    os.write(2, f"stopped at once by a second {signal_name(signum)}; nothing more was written\n".encode())
    os._exit(128 + signum)


def install():
    """Install the handler of Ctrl-C and SIGTERM for the rest of the process (the command line's)."""
    for number in SIGNALS:
        signal.signal(number, _handler)
    _STATE.installed = _STATE.process_wide = True


def settle() -> list:
    """The command's outcome is decided: in the command line's process, ignore
    Ctrl-C and SIGTERM from here to the exit, and return the signals that came
    before (acted on or not).

    Without this a signal during the interpreter's shutdown (0.2 s with numba
    loaded), when Python has put the default handlers back, killed the process
    after its artefact and its success were written (exit -2 or -15). Ignoring
    is process-wide, unlike blocking, which would leave the threads numpy's
    BLAS starts at import open to the signal; Python leaves an ignored signal
    ignored at shutdown, and ``signal.signal`` runs the handlers of signals
    already delivered before it changes them, so none of those is lost.
    """
    if _STATE.process_wide:
        for number in SIGNALS:
            signal.signal(number, signal.SIG_IGN)
    return list(_STATE.received)


def disarm():
    """In a worker process: forget the parent's signals, hooks and blocks
    (a forked worker inherits them) and ask nothing of the handler."""
    _STATE.__init__()


def installed() -> bool:
    """True while the handler is in place."""
    return _STATE.installed


def received() -> list:
    """The signals received so far (their numbers, in order)."""
    return list(_STATE.received)


def record() -> list:
    """The live list of the signals received (it grows as they come)."""
    return _STATE.received


def act_on():
    """Note that the command has said what the signals did (its line, its exit code)."""
    _STATE.acted_on = True


def acted_on() -> bool:
    """True once :func:`act_on` was called in this command."""
    return _STATE.acted_on


def check():
    """Raise :class:`Interrupted` if a signal has come, unless a stage is
    stopping softly (:func:`deferred`) or a write is under way (:func:`held`).

    Cheap (a list's length): the kernels call it between chunks.
    """
    state = _STATE
    if state.received and state.installed and not state.deferring and not state.holding:
        raise Interrupted(state.received[0])


def launched_as_the_command(argv=None) -> bool:
    """True if this process is the ``hydrosize`` command (its console script,
    or ``python -m hydrosize``), read off the interpreter's own arguments.

    Parameters
    ----------
    argv : sequence of str, optional
        The interpreter's command line, the interpreter first (as ``sys.orig_argv``);
        default ``sys.orig_argv`` (empty where Python has none).
    """
    argv = list(getattr(sys, "orig_argv", []) if argv is None else argv)
    options_with_value = {"-X", "-W", "-Q"}
    i = 1
    while i < len(argv):
        arg = argv[i]
        if arg == "-m":
            return argv[i + 1:i + 2] == ["hydrosize"]
        if arg.startswith("-m"):
            return arg[2:] == "hydrosize"
        if arg == "-c" or arg == "-":
            return False
        if arg in options_with_value:
            i += 2
            continue
        if not arg.startswith("-"):
            return os.path.basename(arg) == "hydrosize"
        i += 1
    return False


@contextmanager
def command():
    """The block of one command: the handler installed for it if the process
    has none (a command run in-process, by a test), with a fresh record, and
    the previous handlers back after it; nothing changes where it is installed."""
    if _STATE.installed or threading.current_thread() is not threading.main_thread():
        yield  # (only the main thread may set a handler)
        return
    previous = {number: signal.signal(number, _handler) for number in SIGNALS}
    _STATE.__init__()
    _STATE.installed = True
    try:
        yield
    finally:
        _STATE.installed = False
        for number, old in previous.items():
            signal.signal(number, old)
        _STATE.__init__()


@contextmanager
def deferred(*hooks):
    """A stage that stops softly: inside, the first signal calls ``hooks``
    (e.g. the optimiser's ``request_stop``) and :func:`check` does not raise.
    A signal that came before the block calls them on entry.

    Parameters
    ----------
    *hooks : callable
        Called with no arguments on the first signal, in this block only.
    """
    state = _STATE
    state.hooks = state.hooks + list(hooks)
    state.deferring += 1
    try:
        if state.received:
            for hook in hooks:
                hook()
        yield
    finally:
        state.deferring -= 1
        state.hooks = [h for h in state.hooks if h not in hooks]


@contextmanager
def held():
    """A write: inside, no signal ends the process or raises; the ones that
    come are acted on after it (a SIGTERM during optimize's final write once
    lost the finished search)."""
    _STATE.holding += 1
    try:
        yield
    finally:
        _STATE.holding -= 1
