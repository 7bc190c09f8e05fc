"""Child processes that never outlive qtoolkit, and signals held while one starts.

Every process qtoolkit starts — the report's figure and section workers, the comparison's
workers, the child that compiles a batch kernel — ends when qtoolkit ends, however it ends (Ctrl-C,
SIGTERM, SIGKILL): :func:`die_with_parent`, run first thing in the child. A pool's children also ignore
Ctrl-C and SIGTERM (:func:`start_pool_worker`): only the parent handles them, and stops them.
While a pool's first worker starts, the parent holds those signals back (:func:`interrupts_held`).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
import time

__all__ = [
    "PARENT_POLL_SECONDS", "available_cores", "die_with_parent", "forget_handled_interrupt", "interrupts_held",
    "start_pool_worker",
]

#: prctl(2) option PR_SET_PDEATHSIG (linux/prctl.h): the signal the kernel sends this process
#: when the thread that created it ends.
_PR_SET_PDEATHSIG = 1
#: Where the kernel offers no parent-death signal, how often a watchdog thread checks that the
#: parent is still alive [s]: the longest an orphaned worker keeps running.
PARENT_POLL_SECONDS = 0.5


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity where the system reports one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def die_with_parent(parent_pid: int) -> None:
    """End this process as soon as ``parent_pid`` (the process that started it) ends, however it ends.

    On Linux the kernel sends SIGKILL when the parent dies (``prctl(PR_SET_PDEATHSIG)``, through
    ctypes on the C library); elsewhere a daemon thread polls the parent's pid every
    :data:`PARENT_POLL_SECONDS`. Either way the parent is checked once more afterwards, because it
    may have died before this was set up (the child is then already an orphan). The parent-death
    signal fires when the *thread* that started this process ends, so the process must be started
    from a thread that outlives it (the main thread, here).
    """
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:
            _watch_parent(parent_pid)
    else:
        _watch_parent(parent_pid)
    if os.getppid() != parent_pid:
        os._exit(1)


def _watch_parent(parent_pid: int) -> None:
    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(PARENT_POLL_SECONDS)
        os._exit(1)

    threading.Thread(target=watch, name="qtoolkit-parent-watchdog", daemon=True).start()


def start_pool_worker(parent_pid: int) -> None:
    """A pool's initializer (``initargs=(os.getpid(),)``): ignore Ctrl-C and SIGTERM, which reach the
    whole process group — only the parent handles them, and shuts the pool down — and die with the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):  # blocked since the spawn (see interrupts_held); ignored now
        signal.pthread_sigmask(signal.SIG_UNBLOCK, (signal.SIGINT, signal.SIGTERM))
    die_with_parent(parent_pid)


@contextlib.contextmanager
def interrupts_held():
    """Ctrl-C and SIGTERM held back while the worker is started, then delivered to their handlers.

    Two races are closed. In this process: a worker is spawned, then handed its start-up data
    through a pipe, and an interrupt raised in between would close the pipe first (the worker then
    prints an ``EOFError`` traceback of its own). In the worker: a Ctrl-C to the process group
    during its interpreter's start-up, before it ignores interrupts, would print a
    ``KeyboardInterrupt`` traceback. So the signals are held in Python (the handlers record them)
    and blocked for this thread, a mask that the spawned worker inherits until it ignores them
    (CPython starts its resource tracker the same way). Only the main thread can install handlers;
    a signal whose handler is not Python's to restore is only blocked.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    # CPython's resource tracker, started by a process's first spawn, blocks both signals for its
    # own start and then unblocks them, whatever the mask was: a worker spawned after it inside
    # the held section would start with them unblocked. So it is started first, here.
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()
    numbers = (signal.SIGINT, signal.SIGTERM)
    held: list[int] = []

    def hold(signal_number: int, _frame) -> None:
        held.append(signal_number)

    previous = {number: signal.signal(number, hold) for number in numbers if signal.getsignal(number) is not None}
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, numbers) if hasattr(signal, "pthread_sigmask") else None
    try:
        yield
    finally:
        if mask is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # a pending signal now reaches `hold`
        for number, handler in previous.items():
            signal.signal(number, handler)
        for number in dict.fromkeys(held):
            signal.raise_signal(number)


#: ``PyRun_String``'s start symbol for a single expression (Python.h's ``Py_eval_input``).
_PY_EVAL_INPUT = 258


def forget_handled_interrupt() -> None:
    """Tell the interpreter that the last Ctrl-C was handled, so that it exits with the code returned.

    CPython 3.11 records a KeyboardInterrupt that escapes *any* ``PyRun_String`` call as "unhandled",
    and when the process ends it then kills itself with SIGINT (exit status -2, no traceback), even
    though the exception was caught afterwards and the program returned its own exit code. Compiled
    modules run Python that way while they load (pydrake's, among others), so a Ctrl-C landing while
    one loads made ``qtoolkit report`` die by SIGINT after printing its one line (about one Ctrl-C in
    thirty, in tests/test_hostile_signals.py). Each ``PyRun_String`` clears that record before it runs
    (CPython's ``run_eval_code_obj``), so one that evaluates ``None`` forgets it; a Ctrl-C that truly
    escapes the program is recorded again by the outermost run. Called only where the interrupt was
    caught and answered.
    """
    run = ctypes.pythonapi.PyRun_String
    run.restype = ctypes.py_object
    run.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.py_object, ctypes.py_object]
    namespace: dict = {}
    run(b"None", _PY_EVAL_INPUT, namespace, namespace)
