"""Capture what ur_rtde prints, so it reaches the one-line error and the log, not the console.

ur_rtde writes its own lines from C++ to the process's file descriptors 1 and 2 (``std::cout``
and ``std::cerr``): "RTDEControlInterface: RTDE control script is not running!" after a
protective stop, "Reconnecting..." and "Robot is disconnected, reconnecting..." from its
background threads, a realtime-kernel note on every connect. Those lines come from other
threads at any time, so redirecting around each call is not enough.

:class:`LibraryOutput` points fd 1 and fd 2 at pipes while at least one robot connection is
open (reference counted, process wide) and reads them from a daemon thread each. Python's own
``sys.stdout``/``sys.stderr`` are pointed at duplicates of the original descriptors meanwhile
(only when they write to fd 1/2 themselves, i.e. not under pytest's capture), so urctl's own
output still goes straight to the console. A captured line that looks like ur_rtde's is kept
(and logged at debug level on the "urctl.rtde" logger); any other line is passed through to
the original descriptor unchanged.
"""

from __future__ import annotations

import io
import logging
import os
import re
import sys
import threading
from collections import deque
from typing import Any, TextIO

__all__ = ["LIBRARY_LINE", "LibraryOutput", "library_output"]

log = logging.getLogger("urctl.rtde")

#: What a line printed by ur_rtde looks like (its class names, its reconnect and script
#: messages, exception texts it prints from its receive threads).
LIBRARY_LINE = re.compile(
    r"RTDE|rtde|[Rr]econnect|[Rr]obot (closed|is disconnected)|[Ll]ost connection|"
    r"control script|realtime|[Dd]ashboard|[Ss]cript[ _]?[Cc]lient|Exception|"
    r"boost|[Cc]ould not|Failed to|[Ww]aiting for|Successfully"
)


class _Stream:
    """One captured descriptor: a pipe in its place and a thread reading the pipe."""

    def __init__(self, fd: int, sink: LibraryOutput) -> None:
        self.fd = fd
        self.sink = sink
        self.saved = os.dup(fd)
        r, w = os.pipe()
        self._r = r
        os.dup2(w, fd)
        os.close(w)
        self.py_stream: TextIO | None = None
        self.py_replaced: TextIO | None = None
        self.synced = threading.Event()
        self.sync_tag = b""
        self._thread = threading.Thread(target=self._read, name=f"urctl-rtde-fd{fd}", daemon=True)
        self._thread.start()

    def _read(self) -> None:
        buf = b""
        while True:
            try:
                chunk = os.read(self._r, 4096)
            except OSError:
                break
            if not chunk:
                break
            buf += chunk
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                self.sink._line(self, line)
        if buf:
            self.sink._line(self, buf)
        os.close(self._r)

    def passthrough(self, raw: bytes) -> None:
        try:
            os.write(self.saved, raw + b"\n")
        except OSError:
            pass

    def restore(self) -> None:
        """Put the original descriptor back; the reader sees end-of-file and ends."""
        try:
            for s in (sys.stdout, sys.stderr):
                s.flush()
        except (OSError, ValueError):
            pass
        os.dup2(self.saved, self.fd)
        self._thread.join(timeout=0.2)
        os.close(self.saved)


class LibraryOutput:
    """Process-wide capture of fd 1/2 while robot connections are open (see the module).

    :meth:`acquire` / :meth:`release` count the users; :meth:`drain` returns (and forgets)
    the ur_rtde lines captured since the last drain; :attr:`recent` keeps the last 200.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._users = 0
        self._streams: list[_Stream] = []
        self._pending: list[str] = []
        self._sync_n = 0
        self.recent: deque[str] = deque(maxlen=200)

    @property
    def active(self) -> bool:
        return self._users > 0

    def acquire(self) -> None:
        """Start capturing (the first user redirects fd 1 and 2)."""
        with self._lock:
            self._users += 1
            if self._users > 1:
                return
            try:
                for s in (sys.stdout, sys.stderr):
                    s.flush()
            except (OSError, ValueError):
                pass
            for fd, name in ((1, "stdout"), (2, "stderr")):
                st = _Stream(fd, self)
                cur = getattr(sys, name)
                if _writes_to(cur, fd):
                    dup = os.dup(st.saved)
                    repl = io.TextIOWrapper(
                        io.FileIO(dup, "w", closefd=True), line_buffering=True, errors="replace"
                    )
                    st.py_stream, st.py_replaced = cur, repl
                    setattr(sys, name, repl)
                self._streams.append(st)

    def release(self) -> None:
        """Stop capturing when the last user is gone (the original descriptors are back)."""
        with self._lock:
            if self._users == 0:
                return
            self._users -= 1
            if self._users:
                return
            streams, self._streams = self._streams, []
        for st, name in zip(streams, ("stdout", "stderr"), strict=True):
            # the descriptor first, then the Python object: a write in between must not
            # land in the pipe. The replacement stream is flushed, not closed (another
            # thread may be writing to it right now; it writes to a valid duplicate).
            if st.py_replaced is not None:
                try:
                    st.py_replaced.flush()
                except (OSError, ValueError):
                    pass
            st.restore()
            if st.py_replaced is not None and getattr(sys, name) is st.py_replaced:
                setattr(sys, name, st.py_stream)

    def drain(self, sync_s: float = 0.05) -> list[str]:
        """The ur_rtde lines captured since the last call (oldest first).

        First makes sure everything written to the pipes so far has been read: writes a
        marker to each and waits (at most ``sync_s`` seconds) until its reader has seen it.
        """
        if self._streams and sync_s > 0:
            with self._lock:
                self._sync_n += 1
                tag = f"\x00urctl-sync-{self._sync_n}".encode()
                streams = list(self._streams)
            for st in streams:
                st.synced.clear()
                st.sync_tag = tag
                try:
                    os.write(st.fd, tag + b"\n")
                except OSError:
                    continue
                st.synced.wait(sync_s)
        with self._lock:
            out, self._pending = self._pending, []
        return out

    def _line(self, stream: _Stream, raw: bytes) -> None:
        if raw.startswith(b"\x00urctl-sync-"):
            if raw == stream.sync_tag:
                stream.synced.set()
            return
        text = raw.decode("utf-8", errors="replace").strip()
        if not text:
            return
        log.debug("ur_rtde (fd %d): %s", stream.fd, text)
        with self._lock:
            self._pending.append(text)
            self.recent.append(text)


def _writes_to(stream: Any, fd: int) -> bool:
    try:
        return int(stream.fileno()) == fd
    except (AttributeError, OSError, ValueError, io.UnsupportedOperation):
        return False


#: The process's one capture (used by :class:`~urctl.backends.rtde.RtdeRobot` for ur_rtde).
library_output = LibraryOutput()
