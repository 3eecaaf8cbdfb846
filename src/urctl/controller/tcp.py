"""A small threaded TCP server: one accept thread, one thread per client connection.

Each server keeps its open connections so the controller can drop them all (the
connection-drop fault) and close them on shutdown.
"""

from __future__ import annotations

import logging
import socket
import threading
import time
from collections.abc import Callable

log = logging.getLogger("urctl.controller")


def recv_exact(sock: socket.socket, n: int) -> bytes:
    """Read exactly ``n`` bytes; raises ``ConnectionError`` when the peer closes first."""
    buf = bytearray()
    while len(buf) < n:
        chunk = sock.recv(n - len(buf))
        if not chunk:
            raise ConnectionError("peer closed the connection")
        buf += chunk
    return bytes(buf)


def serve_lines(
    sock: socket.socket, answer: Callable[[str], str], *, last: str | None = None
) -> None:
    """Answer a line protocol: each non-empty line (UTF-8, stripped) gets ``answer(line)``
    and a newline back, until the peer closes, or after answering the line ``last``
    (case-insensitive; the dashboard's ``quit``)."""
    buf = b""
    while True:
        chunk = sock.recv(4096)
        if not chunk:
            return
        buf += chunk
        while b"\n" in buf:
            raw, buf = buf.split(b"\n", 1)
            line = raw.decode("utf-8", "replace").strip()
            if not line:
                continue
            sock.sendall((answer(line) + "\n").encode())
            if last is not None and line.lower() == last:
                return


class TcpServer:
    """Listen on ``(host, port)`` and run ``handler(sock)`` in a thread per connection.

    ``refuse`` is asked on every accept; while it answers true the connection is closed at
    once (the robot is unreachable).
    """

    def __init__(
        self,
        name: str,
        host: str,
        port: int,
        handler: Callable[[socket.socket], None],
        refuse: Callable[[], bool] = lambda: False,
    ) -> None:
        self.name = name
        self.host = host
        self.port = port
        self._handler = handler
        self._refuse = refuse
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind((host, port))
        self._sock.listen(16)
        self._clients: set[socket.socket] = set()
        self._lock = threading.Lock()
        self._closed = False
        self._thread = threading.Thread(
            target=self._accept_loop, name=f"{name}-accept", daemon=True
        )

    def start(self) -> None:
        self._thread.start()

    def _accept_loop(self) -> None:
        while not self._closed:
            try:
                conn, _ = self._sock.accept()
            except OSError:
                return
            if self._refuse():
                conn.close()
                continue
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            with self._lock:
                self._clients.add(conn)
            threading.Thread(
                target=self._serve, args=(conn,), name=f"{self.name}-client", daemon=True
            ).start()

    def _serve(self, conn: socket.socket) -> None:
        try:
            self._handler(conn)
        except (ConnectionError, OSError, TimeoutError):
            pass
        except Exception:  # a bug in a handler: log it, keep serving the others
            log.exception("%s: handler failed", self.name)
        finally:
            with self._lock:
                self._clients.discard(conn)
            try:
                conn.close()
            except OSError:
                pass

    def drop_clients(self) -> int:
        """Close every open client connection (they see the robot go away); how many."""
        with self._lock:
            clients = list(self._clients)
        for c in clients:
            try:
                c.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            try:
                c.close()
            except OSError:
                pass
        return len(clients)

    def close(self) -> None:
        self._closed = True
        try:
            self._sock.close()
        except OSError:
            pass
        self.drop_clients()


def wait_until_accepting(host: str, port: int, timeout: float) -> bool:
    """Whether ``(host, port)`` accepted a TCP connection within ``timeout`` seconds."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            with socket.create_connection((host, port), timeout=0.5):
                return True
        except OSError:
            time.sleep(0.05)
    return False
