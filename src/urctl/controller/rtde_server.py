"""The RTDE server (port 30004): protocol negotiation, recipes, data both ways.

Packets are ``>HB`` (size including the 3-byte header, type) plus a payload (UR's RTDE
guide):

- ``V`` request protocol version (``>H``) -> ``V`` + accepted byte (versions 1 and 2);
- ``v`` get controller version -> ``v`` + four ``>I`` (major, minor, bugfix, build);
- ``O`` output setup (protocol 2: ``>d`` frequency, then comma-separated names) ->
  ``O`` + recipe id + comma-separated types (``NOT_FOUND`` for an unknown name, id 0);
- ``I`` input setup (names) -> ``I`` + recipe id + types (``IN_USE`` when another
  connection owns a variable, ``NOT_FOUND`` for an unknown one; id 0 then). Input and
  output recipe ids each count from 1 on every connection (ur_rtde hard-codes the input
  ids);
- ``S`` start / ``P`` pause -> one accepted byte; after ``S`` the controller sends ``U``
  packets (recipe id + values) at the recipe's frequency;
- ``U`` from the client: recipe id + values for its input recipe; inputs keep their last
  value (ur_rtde's IO interface never sends ``S`` and still writes inputs);
- ``M`` text messages from the client are ignored.
"""

from __future__ import annotations

import logging
import socket
import struct
import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from urctl.controller import fields
from urctl.controller.tcp import recv_exact

try:
    from fcntl import ioctl as _ioctl
    from termios import FIONREAD as _FIONREAD
except ImportError:  # pragma: no cover - not POSIX: every arrival stamp counts as prompt
    _ioctl = None  # type: ignore[assignment]

if TYPE_CHECKING:
    from urctl.controller.core import Controller

log = logging.getLogger("urctl.controller")

HEADER = struct.Struct(">HB")
V_PROTOCOL, V_VERSION, TEXT = ord("V"), ord("v"), ord("M")
SETUP_OUT, SETUP_IN, START, PAUSE, DATA = ord("O"), ord("I"), ord("S"), ord("P"), ord("U")


@dataclass
class Recipe:
    rid: int
    names: list[str]
    types: list[str]
    packer: struct.Struct | None
    every: int = 1  # send every n-th control period (outputs)


class RtdeConnection:
    """One client connection: its recipes and whether it streams outputs."""

    _next_id = 0

    def __init__(self, sock: socket.socket, ctl: Controller) -> None:
        RtdeConnection._next_id += 1
        self.cid = RtdeConnection._next_id
        self.sock = sock
        self.ctl = ctl
        self.protocol = 1
        self.outputs: list[Recipe] = []
        self.inputs: dict[int, Recipe] = {}
        self.started = False
        self._send_lock = threading.Lock()
        self._pending = b""  # the unsent tail of a data packet (a slow client)
        #: Output packets skipped because the client did not read fast enough.
        self.dropped = 0

    def send(self, kind: int, payload: bytes) -> None:
        """Send a reply (blocking; after any unsent tail of a data packet)."""
        with self._send_lock:
            data, self._pending = self._pending + HEADER.pack(len(payload) + 3, kind) + payload, b""
            self.sock.sendall(data)

    def _send_data(self, packet: bytes) -> None:
        """Send a data packet without ever blocking the control loop: a client that does
        not read loses packets (counted in :attr:`dropped`), never the loop's timing."""
        with self._send_lock:
            if self._pending:
                try:
                    n = self.sock.send(self._pending, socket.MSG_DONTWAIT)
                    self._pending = self._pending[n:]
                except BlockingIOError:
                    pass
                if self._pending:
                    self.dropped += 1
                    return
            try:
                n = self.sock.send(packet, socket.MSG_DONTWAIT)
            except BlockingIOError:
                self.dropped += 1
                return
            self._pending = packet[n:]

    # ------------------------------------------------------------------ client -> us
    def serve(self) -> None:
        try:
            while True:
                size, kind = HEADER.unpack(recv_exact(self.sock, 3))
                payload = recv_exact(self.sock, size - 3) if size > 3 else b""
                self._handle(kind, payload)
        finally:
            self.started = False
            self.ctl.rtde_closed(self)

    def _handle(self, kind: int, payload: bytes) -> None:
        ctl = self.ctl
        if kind == DATA:
            self._data(payload)
        elif kind == V_PROTOCOL:
            (version,) = struct.unpack(">H", payload[:2])
            ok = version in (1, 2)
            if ok:
                self.protocol = version
            self.send(V_PROTOCOL, bytes([1 if ok else 0]))
        elif kind == V_VERSION:
            self.send(V_VERSION, struct.pack(">IIII", *ctl.state.version))
        elif kind == SETUP_OUT:
            self._setup_outputs(payload)
        elif kind == SETUP_IN:
            self._setup_inputs(payload)
        elif kind == START:
            self.started = True
            self.send(START, b"\x01")
        elif kind == PAUSE:
            self.started = False
            self.send(PAUSE, b"\x01")
        elif kind == TEXT:
            pass
        else:
            log.info("RTDE: unknown packet type %r ignored", chr(kind))

    def _setup_outputs(self, payload: bytes) -> None:
        if self.protocol >= 2:
            (freq,) = struct.unpack(">d", payload[:8])
            names_raw = payload[8:]
        else:
            freq, names_raw = self.ctl.rate_hz, payload
        names = [n for n in names_raw.decode("ascii", "replace").split(",") if n]
        types = [fields.output_type(n) for n in names]
        if "NOT_FOUND" in types:
            missing = [n for n, t in zip(names, types, strict=True) if t == "NOT_FOUND"]
            log.warning("RTDE: outputs not found: %s", ", ".join(missing))
            self.send(SETUP_OUT, b"\x00" + ",".join(types).encode())
            return
        rate = self.ctl.rate_hz
        every = max(1, round(rate / freq)) if freq > 0 else 1
        recipe = Recipe(len(self.outputs) + 1, names, types, fields.struct_for(types), every)
        self.outputs.append(recipe)
        self.send(SETUP_OUT, bytes([recipe.rid]) + ",".join(types).encode())

    def _setup_inputs(self, payload: bytes) -> None:
        names = [n for n in payload.decode("ascii", "replace").split(",") if n]
        with self.ctl.state.lock:
            owners = self.ctl.state.owners
            types = []
            for n in names:
                t = fields.input_type(n)
                if t != "NOT_FOUND" and owners.get(n, self.cid) != self.cid:
                    t = "IN_USE"
                types.append(t)
            bad = any(t in ("NOT_FOUND", "IN_USE") for t in types)
            if not bad:
                for n in names:
                    owners[n] = self.cid
        if bad:
            log.warning("RTDE: input setup refused: %s", dict(zip(names, types, strict=True)))
            self.send(SETUP_IN, b"\x00" + ",".join(types).encode())
            return
        rid = len(self.inputs) + 1
        self.inputs[rid] = Recipe(rid, names, types, fields.struct_for(types))
        self.send(SETUP_IN, bytes([rid]) + ",".join(types).encode())

    def _data(self, payload: bytes) -> None:
        if not payload:
            return
        recipe = self.inputs.get(payload[0])
        if recipe is None or recipe.packer is None:
            log.info("RTDE: data for unknown input recipe %d ignored", payload[0])
            return
        t_arrival = time.perf_counter()
        flat = recipe.packer.unpack(payload[1 : 1 + recipe.packer.size])
        values = fields.unflatten(recipe.types, flat)
        self.ctl.rtde_inputs(recipe.names, values, t_arrival, self._caught_up())

    def _caught_up(self) -> bool:
        """Nothing more waiting in the socket: the packet just read was read promptly
        (less than one client period after it came), so its arrival stamp is good."""
        if _ioctl is None:  # pragma: no cover - not POSIX
            return True
        try:
            buf = _ioctl(self.sock.fileno(), _FIONREAD, b"\0\0\0\0")
        except OSError:
            return False
        return int(struct.unpack("i", buf)[0]) == 0

    def release(self) -> None:
        """Give up this connection's input variables (another client may take them)."""
        with self.ctl.state.lock:
            owners = self.ctl.state.owners
            for n in [n for n, c in owners.items() if c == self.cid]:
                del owners[n]

    # ------------------------------------------------------------------ us -> client
    def publish(self, k: int, values: dict[str, Any]) -> None:
        """Send the output recipes due at control period ``k`` (called by the loop)."""
        if not self.started:
            return
        for r in self.outputs:
            if k % r.every or r.packer is None:
                continue
            inputs = self.ctl.state.inputs  # input registers read back as outputs
            row = [
                values[n] if n in values else inputs.get(n, fields.zero(t))
                for n, t in zip(r.names, r.types, strict=True)
            ]
            body = bytes([r.rid]) + r.packer.pack(*fields.flatten(row))
            try:
                self._send_data(HEADER.pack(len(body) + 3, DATA) + body)
            except OSError:
                self.started = False
