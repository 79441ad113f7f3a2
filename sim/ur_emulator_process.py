"""The parent side of the UR controller emulator: start ``python -m sim.ur_emulator`` as a
child process (EmulatorProcess, ready within a timeout) and speak to its control port
(control_request: one line, one reply, every read bounded)."""
from __future__ import annotations

import os
import select
import subprocess
import sys
import time

from sim.line_client import line_exchange
from sim.ur_emulator import CONTROL_PORT


def control_request(host: str, port: int, command: str, timeout: float = 5.0) -> str:
    """One line to the emulator's control port and its one-line reply (stripped); a reply
    starting with ``error`` raises RuntimeError. ``timeout`` bounds the connect and every read."""
    reply = line_exchange(host, port, (command + "\n").encode(), timeout).decode().strip()
    if reply.startswith("error"):
        raise RuntimeError(f"emulator control {command!r}: {reply}")
    return reply


class EmulatorProcess:
    """Start ``python -m sim.ur_emulator`` as a subprocess and talk to its control port."""

    def __init__(self, host: str, *extra_args: str, control_port: int = CONTROL_PORT,
                 python: str = sys.executable, ready_timeout: float = 10.0):
        self.host = host
        self.control_port = control_port
        self.args = [python, "-m", "sim.ur_emulator", "--host", host,
                     "--control-port", str(control_port), *extra_args]
        self.ready_timeout = ready_timeout
        self.proc: subprocess.Popen | None = None

    def start(self) -> "EmulatorProcess":
        self.proc = subprocess.Popen(self.args, stdout=subprocess.PIPE, stderr=None,
                                     cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        deadline = time.monotonic() + self.ready_timeout
        assert self.proc.stdout is not None          # stdout=PIPE
        fd = self.proc.stdout.fileno()
        buf = b""
        while time.monotonic() < deadline:       # raw reads: a partial line cannot block
            r, _, _ = select.select([fd], [], [], 0.1)
            if not r:
                continue
            chunk = os.read(fd, 4096)
            buf += chunk
            if any(line.startswith(b"READY") for line in buf.split(b"\n")[:-1]):
                return self
            if not chunk:
                break
        self.stop()
        raise RuntimeError(f"UR emulator on {self.host} did not become ready: {buf[-200:]!r}")

    def control(self, command: str, timeout: float = 5.0) -> str:
        return control_request(self.host, self.control_port, command, timeout)

    def stop(self, timeout: float = 5.0) -> None:
        if self.proc is None:
            return
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout)
        if self.proc.stdout is not None:
            self.proc.stdout.close()
        self.proc = None

    def __enter__(self) -> "EmulatorProcess":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
