"""Child-process host of a ``URRtdeSession``: ``python -m drivers.ur_rtde_host``.

ur_rtde's constructors hold the GIL and block without a deadline on a silent
peer; its reconnect path can block forever or crash (a segfault was seen here
while tearing down after a drop). In a child process every call is bounded: the
parent (``_Host.call``) waits for each reply with a deadline and kills the child
when it does not come. Requests and replies are length-prefixed pickles on the
child's stdin and a duplicate of its original stdout (ur_rtde's own prints go to
stderr). The child exits on end of input, without running ur_rtde's destructors.
"""
from __future__ import annotations

import os
import select
import signal
import struct
import subprocess
import sys
import time

from drivers.errors import (DeviceConnectionError, DeviceError, DeviceFault, DeviceTimeout,
                            ProtocolError, SetpointOutOfRange)
from drivers.ur_rtde_session import URRtdeSession


_ERRORS = {cls.__name__: cls for cls in (DeviceError, DeviceConnectionError, DeviceTimeout, DeviceFault,
                                         ProtocolError, SetpointOutOfRange)}
_FRAME = struct.Struct(">I")


def _write_frame(fd: int, obj) -> None:
    import pickle
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    view = memoryview(_FRAME.pack(len(data)) + data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def _read_frame(fd: int, deadline: float | None):
    import pickle

    def exact(n: int) -> bytes | None:
        buf = b""
        while len(buf) < n:
            if deadline is not None:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError
                r, _, _ = select.select([fd], [], [], left)
                if not r:
                    raise TimeoutError
            chunk = os.read(fd, n - len(buf))
            if not chunk:
                return None
            buf += chunk
        return buf

    head = exact(_FRAME.size)
    if head is None:
        return None
    body = exact(_FRAME.unpack(head)[0])
    if body is None:
        return None
    return pickle.loads(body)


class _Host:
    """The child process running a ``URRtdeSession``; every call has a deadline."""

    def __init__(self, name: str, session_kwargs: dict):
        self.name = name
        self.session_kwargs = session_kwargs
        self.proc: subprocess.Popen | None = None

    @property
    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def start(self, timeout: float) -> None:
        self.kill()
        self.proc = subprocess.Popen([sys.executable, "-m", "drivers.ur_rtde_host"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=None,
                                     close_fds=True)
        self.call("init", self.session_kwargs, timeout=timeout)

    def call(self, op: str, *args, timeout: float, **kwargs):
        proc = self.proc
        if not self.alive or proc is None:
            raise DeviceConnectionError("not connected (call connect())", device=self.name)
        assert proc.stdin is not None and proc.stdout is not None      # start() opens both pipes
        try:
            _write_frame(proc.stdin.fileno(), (op, args, kwargs))
            reply = _read_frame(proc.stdout.fileno(), time.monotonic() + timeout)
        except TimeoutError:
            self.kill()
            raise DeviceTimeout(f"ur_rtde did not complete {op} within {timeout:.1f} s; its host "
                                "process was stopped", device=self.name) from None
        except (BrokenPipeError, OSError):
            reply = None
        if reply is None:
            rc = self.kill()
            raise DeviceConnectionError(f"ur_rtde host process ended during {op} (exit status {rc})",
                                        device=self.name, code="HOST_DIED")
        if reply[0] == "ok":
            return reply[1]
        _, cls_name, message, code = reply
        if cls_name in _ERRORS:
            raise _ERRORS[cls_name](message, device=self.name, code=code)
        if cls_name == "ValueError":
            raise ValueError(message)
        raise ProtocolError(f"ur_rtde host: {cls_name}: {message}", device=self.name)

    def kill(self) -> int | None:
        proc, self.proc = self.proc, None
        if proc is None:
            return None
        if proc.poll() is None:
            proc.kill()
        rc = proc.wait()
        for f in (proc.stdin, proc.stdout):
            try:
                if f is not None:
                    f.close()
            except OSError:
                pass
        return rc

    def stop(self, timeout: float) -> None:
        if self.alive:
            try:
                self.call("close", timeout=timeout)
            except DeviceError:
                pass
        proc = self.proc
        if proc is not None and proc.stdin is not None:
            try:
                proc.stdin.close()           # the child exits on end of input
                proc.wait(timeout)
            except (OSError, subprocess.TimeoutExpired):
                pass
        self.kill()


def serve(in_fd: int = 0) -> int:
    """Child side: run one URRtdeSession, answering framed requests until end of input."""
    out_fd = os.dup(1)
    os.dup2(2, 1)                    # ur_rtde prints to stdout: keep it off the protocol pipe
    URRtdeSession.keep_disposed = True
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # the parent decides when to stop
    session: URRtdeSession | None = None
    while True:
        req = _read_frame(in_fd, None)
        if req is None:
            break
        op, args, kwargs = req
        try:
            if op == "init":
                session = URRtdeSession(**args[0])
                result: object = None
            elif session is None:
                raise RuntimeError(f"{op} before init")
            elif op == "is_connected":
                result = session.is_connected
            elif op == "controller_info":
                result = session.controller_info
            else:
                result = getattr(session, op)(*args, **kwargs)
            _write_frame(out_fd, ("ok", result))
        except DeviceError as exc:
            _write_frame(out_fd, ("err", type(exc).__name__, exc.args[0] if exc.args else "", exc.code))
        except Exception as exc:     # reported to the parent, which raises the hierarchy
            _write_frame(out_fd, ("err", type(exc).__name__, str(exc), None))
    if session is not None:
        session.close()
    sys.stderr.flush()
    os._exit(0)                      # skip ur_rtde's destructors (see URRtdeSession.keep_disposed)


if __name__ == "__main__":
    sys.exit(serve())
