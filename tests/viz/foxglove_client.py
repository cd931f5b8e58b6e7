"""A minimal Foxglove WebSocket client (RFC 6455 over a plain socket) for the live view's tests: handshake with
the ``foxglove.websocket.v1`` subprotocol, the server's JSON messages, subscribing, and its binary messages."""

from __future__ import annotations

import base64
import json
import os
import socket
import struct
import time
from typing import Any

#: The subprotocols a Foxglove client offers: the original one and foxglove-sdk's (which newer servers pick).
SUBPROTOCOLS = ("foxglove.websocket.v1", "foxglove.sdk.v1")


class FoxgloveClient:
    """Connects to ``ws://127.0.0.1:PORT`` with the Foxglove subprotocol (``timeout_s`` bounds every read)."""

    def __init__(self, port: int, timeout_s: float = 5.0) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=timeout_s)
        self.timeout_s = timeout_s
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                           f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
                           f"Sec-WebSocket-Protocol: {', '.join(SUBPROTOCOLS)}\r\n\r\n").encode())
        self.buf = b""
        while b"\r\n\r\n" not in self.buf:
            self._fill()
        head, self.buf = self.buf.split(b"\r\n\r\n", 1)
        self.response_head = head.decode("latin-1")

    def _fill(self) -> None:
        chunk = self.sock.recv(65536)
        if not chunk:
            raise ConnectionError("the server closed the connection")
        self.buf += chunk

    def _take(self, n: int) -> bytes:
        while len(self.buf) < n:
            self._fill()
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def frame(self) -> tuple[int, bytes]:
        """The next ``(opcode, payload)`` from the server (servers do not mask)."""
        b0, b1 = self._take(2)
        n = b1 & 0x7F
        if n == 126:
            n = struct.unpack(">H", self._take(2))[0]
        elif n == 127:
            n = struct.unpack(">Q", self._take(8))[0]
        return b0 & 0x0F, self._take(n)

    @property
    def subprotocol(self) -> str:
        """The subprotocol the server chose."""
        for line in self.response_head.split("\r\n"):
            name, _, value = line.partition(":")
            if name.strip().lower() == "sec-websocket-protocol":
                return value.strip()
        return ""

    def _send(self, opcode: int, data: bytes) -> None:
        """A masked frame (clients must mask)."""
        mask = os.urandom(4)
        n = len(data)
        head = bytes([0x80 | opcode]) + (bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + struct.pack(">H", n))
        self.sock.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))

    def send_json(self, msg: dict[str, Any]) -> None:
        """A JSON text message."""
        self._send(0x1, json.dumps(msg).encode())

    def until(self, want: Any) -> list[tuple[int, bytes]]:
        """Frames until ``want(frames so far)`` is true (or the timeout: ``TimeoutError``)."""
        frames: list[tuple[int, bytes]] = []
        end = time.monotonic() + self.timeout_s
        while not want(frames):
            if time.monotonic() > end:
                raise TimeoutError(f"no wanted message within {self.timeout_s} s: {frames[:5]}")
            frames.append(self.frame())
        return frames

    def close(self) -> None:
        """Send a close frame and close the socket."""
        try:
            self._send(0x8, struct.pack(">H", 1000))
        except OSError:
            pass
        self.sock.close()


def json_messages(frames: list[tuple[int, bytes]], op: str) -> list[dict[str, Any]]:
    """The server's JSON messages with this ``op`` (text frames)."""
    msgs = [json.loads(p) for code, p in frames if code == 1]
    return [m for m in msgs if m.get("op") == op]


def channels(frames: list[tuple[int, bytes]]) -> dict[str, dict[str, Any]]:
    """Topic → advertised channel (``id``, ``encoding``, ``schemaName``, ``schema``, ...)."""
    return {c["topic"]: c for m in json_messages(frames, "advertise") for c in m["channels"]}


def message_data(frames: list[tuple[int, bytes]]) -> list[tuple[int, int, bytes]]:
    """``(subscription id, log time ns, payload)`` of the server's binary message-data frames (opcode 0x01)."""
    out = []
    for code, p in frames:
        if code == 2 and p[:1] == b"\x01":
            sub, t_ns = struct.unpack("<IQ", p[1:13])
            out.append((sub, t_ns, p[13:]))
    return out
