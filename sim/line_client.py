"""The client side of the emulators' one-line ports (the UR emulator's control port, the GigE
emulator's scene port): one request on a new TCP connection, one newline-ended reply."""
from __future__ import annotations

import socket


def line_exchange(host: str, port: int, data: bytes, timeout: float, *, half_close: bool = False) -> bytes:
    """Send ``data`` and return the reply up to its newline (or all the peer sent before closing).
    ``timeout`` bounds the connect and every read; ``half_close`` shuts the sending side after
    ``data`` (for a server that reads to the end). OSError when the port cannot be reached."""
    with socket.create_connection((host, port), timeout=timeout) as s:
        s.sendall(data)
        if half_close:
            s.shutdown(socket.SHUT_WR)
        reply = b""
        while not reply.endswith(b"\n"):
            chunk = s.recv(4096)
            if not chunk:
                break
            reply += chunk
    return reply
