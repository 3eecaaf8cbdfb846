"""Worker threads for calls into ur_rtde, and what outlives a connection.

:class:`Caller` is a persistent thread for the per-period real-time call (servoJ);
:func:`keep_forever` keeps ur_rtde objects from ever being destroyed (their destructor
sleeps with the GIL held, or waits on a reconnecting thread); threads that may still be
inside the library are registered in :data:`PENDING` and waited for at interpreter exit.
"""

from __future__ import annotations

import _thread
import atexit
import ctypes
import threading
import time as _time
from collections.abc import Callable
from typing import Any

from urctl.backends.rtde.capture import library_output

__all__ = [
    "EXIT_WAIT_S",
    "PENDING",
    "RELEASE_WAIT_S",
    "WHY_STOPPED_S",
    "Caller",
    "Running",
    "keep_forever",
    "release_later",
]

#: ur_rtde objects that are never destroyed: their destructor calls disconnect() again,
#: which sleeps 500 ms with the GIL held, and after a lost link it can wait forever on the
#: library's own reconnecting thread. Kept alive (one extra reference each) instead.
KEPT: list[Any] = []


#: Worker threads that may still be inside ur_rtde (disconnects, abandoned calls). The
#: interpreter waits for them at exit (at most :data:`EXIT_WAIT_S`): a thread still inside
#: the library while the process tears down its C++ runtime can crash it.
PENDING: list[Any] = []
EXIT_WAIT_S = 5.0


def wait_pending() -> None:
    t_end = _time.monotonic() + EXIT_WAIT_S
    for th in list(PENDING):
        th.join(max(0.0, t_end - _time.monotonic()))


atexit.register(wait_pending)

#: After a lost link, how long (s) the output capture outlives close() at most, waiting
#: for ur_rtde's threads to finish.
RELEASE_WAIT_S = 3.0


def release_later(pending: list[Any]) -> None:
    t_end = _time.monotonic() + RELEASE_WAIT_S
    for th in pending:
        th.join(max(0.0, t_end - _time.monotonic()))
    library_output.release()


def keep_forever(obj: Any) -> None:
    if obj is None:
        return
    KEPT.append(obj)
    try:
        ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))
    except (AttributeError, OSError):  # not CPython: the list's reference is all we have
        pass


#: How long (s) a program-stopped fault waits for the receive interface to show its cause
#: (the arm is stopped already; the two RTDE streams can be 10+ ms apart on a busy client).
WHY_STOPPED_S = 0.05


class Running:
    """Stands in for the control interface in :func:`read_fault` (connected, running), so
    only the receive interface's safety state is read."""

    @staticmethod
    def isConnected() -> bool:
        return True

    @staticmethod
    def isProgramRunning() -> bool:
        return True


class Caller:
    """A persistent worker thread for ur_rtde's per-period calls (a new thread per call
    costs more than the 2 ms period allows). Duck-types ``join``/``is_alive`` of a thread
    for the call in progress.

    The hand-over is two bare locks (``_thread`` locks, acquired and released in C), not
    ``threading.Event``s (a Python-level condition variable, ~4 times the bytecode): the
    worker holds the GIL only for a few microseconds per call, so it is rarely preempted by
    the OS while holding it, which would stop the period's own thread until the worker got
    a core again (measured: up to 5 ms at load average 6 on 2 cores)."""

    def __init__(self) -> None:
        self._go = _thread.allocate_lock()
        self._go.acquire()  # released by submit
        self._done = _thread.allocate_lock()  # held while a call is in progress
        self._job: tuple[Callable[..., Any], tuple[Any, ...]] | None = None
        self._err: BaseException | None = None
        self._result: Any = None
        self._stopped = False
        self._th = threading.Thread(target=self._run, name="urctl-rtde-rt", daemon=True)
        self._th.start()

    def _run(self) -> None:
        go, done = self._go, self._done
        while True:
            go.acquire()
            job = self._job
            if job is None:
                return
            fn, args = job
            try:
                self._result, self._err = fn(*args), None
            except BaseException as exc:  # handed to the caller
                self._result, self._err = None, exc
            done.release()

    def submit(self, fn: Callable[..., Any], args: tuple[Any, ...]) -> None:
        """Start ``fn(*args)`` on the worker (the previous call must have finished)."""
        if not self._done.acquire(False):
            raise RuntimeError("the previous ur_rtde call is still running")
        self._job = (fn, args)
        self._go.release()

    def wait(self, timeout: float) -> bool:
        """Whether the call in progress (if any) has finished, waiting up to ``timeout`` s."""
        done = self._done
        if timeout <= 0.0:
            ok = done.acquire(False)
        else:
            ok = done.acquire(True, timeout)
        if ok:
            done.release()
        return ok

    def outcome(self) -> tuple[BaseException | None, Any]:
        return self._err, self._result

    def join(self, timeout: float | None = None) -> None:
        self.wait(3600.0 if timeout is None else timeout)

    def is_alive(self) -> bool:
        return self._done.locked()

    def stop(self) -> None:
        """End the thread once its call (if any) has returned."""
        if not self._stopped:
            self._stopped = True
            self._job = None
            if self._go.locked():
                self._go.release()
