"""The pre-constructor watchdog of the UR driver: before ur_rtde's constructors run (they can
block for minutes on a silent port while holding the GIL), ``probe_controller`` speaks to the
dashboard and RTDE ports with plain sockets, each read bounded by one deadline."""
from __future__ import annotations

import re
import socket
import struct
import time

from drivers.errors import DeviceConnectionError, DeviceFault, DeviceTimeout, ProtocolError

RTDE_PORT, SCRIPT_PORT, DASHBOARD_PORT = 30004, 30003, 29999

# --- the pre-constructor watchdog ------------------------------------------------------

def _recv_exact(sock: socket.socket, n: int, deadline: float, what: str) -> bytes:
    buf = b""
    while len(buf) < n:
        left = deadline - time.monotonic()
        if left <= 0:
            raise DeviceTimeout(f"no answer to {what}", device="robot")
        sock.settimeout(left)
        try:
            chunk = sock.recv(n - len(buf))
        except socket.timeout:
            raise DeviceTimeout(f"no answer to {what}", device="robot") from None
        if not chunk:
            raise DeviceConnectionError(f"connection closed during {what}", device="robot")
        buf += chunk
    return buf


def _recv_line(sock: socket.socket, deadline: float, what: str) -> str:
    buf = b""
    while not buf.endswith(b"\n"):
        buf += _recv_exact(sock, 1, deadline, what)
        if len(buf) > 4096:
            raise ProtocolError(f"over-long line in {what}", device="robot")
    return buf.decode(errors="replace").strip()


def _connect(host: str, port: int, deadline: float) -> socket.socket:
    left = deadline - time.monotonic()
    if left <= 0:
        raise DeviceTimeout(f"connect to {host}:{port} timed out", device="robot")
    try:
        return socket.create_connection((host, port), timeout=left)
    except socket.timeout:
        raise DeviceTimeout(f"connect to {host}:{port} timed out", device="robot") from None
    except OSError as exc:
        raise DeviceConnectionError(f"cannot connect to {host}:{port}: {exc.strerror or exc}",
                                    device="robot") from None


def _rtde_exchange(sock: socket.socket, ptype: int, payload: bytes, deadline: float) -> bytes:
    sock.sendall(struct.pack(">HB", 3 + len(payload), ptype) + payload)
    what = f"RTDE request {chr(ptype)!r}"
    while True:
        size, rtype = struct.unpack(">HB", _recv_exact(sock, 3, deadline, what))
        if size < 3:
            raise ProtocolError(f"RTDE packet size {size} in reply to {what}", device="robot")
        body = _recv_exact(sock, size - 3, deadline, what)
        if rtype == ptype:
            return body
        if rtype != ord("M"):      # text messages may precede a reply
            raise ProtocolError(f"RTDE reply type {rtype} to {what}", device="robot")


def probe_controller(host: str, timeout: float, check_remote: bool) -> dict:
    """Speak to the dashboard, RTDE and script ports with plain sockets and a deadline.

    Returns {'polyscope': str, 'controller_version': (major, minor, bugfix, build)}.
    Raises DeviceTimeout (silent port), DeviceConnectionError (refused / closed),
    ProtocolError (wrong answer), DeviceFault (robot in local control).
    """
    deadline = time.monotonic() + timeout
    info: dict = {}
    with _connect(host, DASHBOARD_PORT, deadline) as s:
        welcome = _recv_line(s, deadline, "dashboard welcome")
        if "Dashboard" not in welcome:
            raise ProtocolError(f"unexpected dashboard welcome {welcome!r}", device="robot")
        s.sendall(b"PolyscopeVersion\n")
        ver = _recv_line(s, deadline, "dashboard PolyscopeVersion")
        if not re.search(r"\d+\.\d+\.\d+", ver):
            raise ProtocolError(f"unexpected PolyscopeVersion reply {ver!r}", device="robot")
        info["polyscope"] = ver
        if check_remote:
            s.sendall(b"is in remote control\n")
            remote = _recv_line(s, deadline, "dashboard 'is in remote control'")
            if "true" not in remote.lower():
                raise DeviceFault("robot is in local control: switch the teach pendant to remote "
                                  "control", device="robot", code="LOCAL_CONTROL")
    with _connect(host, RTDE_PORT, deadline) as s:
        body = _rtde_exchange(s, ord("V"), struct.pack(">H", 2), deadline)
        if body[:1] != b"\x01":
            raise ProtocolError(f"controller refused RTDE protocol 2 (reply {body!r})", device="robot")
        body = _rtde_exchange(s, ord("v"), b"", deadline)
        if len(body) < 16:
            raise ProtocolError(f"short controller version reply ({len(body)} bytes)", device="robot")
        info["controller_version"] = struct.unpack(">IIII", body[:16])
    with _connect(host, SCRIPT_PORT, deadline):
        pass
    return info


