"""Wire-level EF-232 emulator: a pty pair and a TCP port (for ``socket://``).

The real driver opens ``emulator.pty_path`` with pyserial exactly as it would
open /dev/ttyUSB0, or ``emulator.socket_url`` as it would a serial-over-Ethernet
converter. Both feed one ``EF232Controller`` (sim/sim_lens.py); replies to moves
are delayed by the simulated motor time. Faults are injected on
``emulator.controller`` (``inject_error``, ``inject_no_reply``, ``inject_garbled``,
``remove_lens``).

Run as a process::

    python -m sim.ef232_emulator --cell config/cells/hil.yaml   # TCP port from lens.port
    python -m sim.ef232_emulator --port 5601

Use in pytest as a context manager (``with EF232Emulator() as emu: ...``); ``stop()``
joins the thread and closes every fd and socket.

A bad line (a byte that is not printable ASCII, an over-long line) is answered
``ERR1`` and serving goes on. Should the serving thread end by itself anyway,
``alive`` turns False and ``failure`` says why (``viper sim up`` watches it).
"""
from __future__ import annotations

import argparse
import errno
import heapq
import itertools
import os
import select
import signal
import socket
import sys
import threading
import time
import traceback
import tty
from urllib.parse import urlparse

from .sim_lens import Chunk, EF232Controller


class _Channel:
    def __init__(self, name: str, fd: int, sock: socket.socket | None = None):
        self.name = name
        self.fd = fd
        self.sock = sock
        self.inbuf = b""
        self.busy_until = 0.0
        self.alive = True

    def send(self, data: bytes) -> None:
        try:
            if self.sock is not None:
                self.sock.sendall(data)
            else:
                view = memoryview(data)
                while view:
                    n = os.write(self.fd, view)
                    view = view[n:]
        except OSError:
            self.alive = False


class EF232Emulator:
    def __init__(self, controller: EF232Controller | None = None, *, tcp_host: str = "127.0.0.1",
                 tcp_port: int | None = 0, pty: bool = True):
        self.controller = controller or EF232Controller()
        self._tcp_addr = (tcp_host, tcp_port) if tcp_port is not None else None
        self._use_pty = pty
        self._master: int | None = None
        self._slave: int | None = None
        self.pty_path: str | None = None
        self._listener: socket.socket | None = None
        self._client: _Channel | None = None
        self._pty_ch: _Channel | None = None
        self._wake_r: int | None = None
        self._wake_w: int | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._queue: list = []            # (due, seq, channel, bytes)
        self._seq = itertools.count()
        self._pending_drop = False
        self.failure: str | None = None   # why the serving thread ended, if it did by itself

    # ------------------------------------------------------------------ lifecycle
    @property
    def socket_url(self) -> str | None:
        if self._listener is None:
            return None
        host, port = self._listener.getsockname()[:2]
        return f"socket://{host}:{port}"

    def start(self) -> "EF232Emulator":
        if self._thread is not None:
            return self
        try:
            if self._use_pty:
                master, slave = self._master, self._slave = os.openpty()
                tty.setraw(slave)
                self.pty_path = os.ttyname(slave)
                self._pty_ch = _Channel("pty", master)
            if self._tcp_addr is not None:
                ls = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
                ls.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                ls.bind(self._tcp_addr)
                ls.listen(1)
                self._listener = ls
            self._wake_r, self._wake_w = os.pipe()
        except BaseException:
            self._close_all()
            raise
        self._thread = threading.Thread(target=self._serve, name="ef232-emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._wake_w is not None:
            try:
                os.write(self._wake_w, b"x")
            except OSError:
                pass
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self._close_all()

    def drop_client(self) -> None:
        """Close the TCP client connection (a converter losing its link)."""
        self._pending_drop = True
        if self._wake_w is not None:
            os.write(self._wake_w, b"d")

    def __enter__(self) -> "EF232Emulator":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def _close_all(self) -> None:
        if self._client is not None and self._client.sock is not None:
            self._client.sock.close()
        self._client = None
        if self._listener is not None:
            self._listener.close()
            self._listener = None
        for fd in (self._master, self._slave, self._wake_r, self._wake_w):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = self._wake_r = self._wake_w = None

    # ------------------------------------------------------------------ loop
    @property
    def alive(self) -> bool:
        """The serving thread is running (False before ``start``, after ``stop`` or a failure)."""
        return self._thread is not None and self._thread.is_alive() and self.failure is None

    def _serve(self) -> None:
        try:
            self._loop()
        except BaseException as exc:     # recorded for whoever watches (EmulatedCell, viper sim up)
            if not self._stop.is_set():
                self.failure = f"EF-232 emulator thread died: {exc!r}"
                print(f"ef232_emulator: {self.failure}\n{traceback.format_exc()}", file=sys.stderr,
                      flush=True)

    def _loop(self) -> None:
        wake_r, master, pty_ch = self._wake_r, self._master, self._pty_ch
        assert wake_r is not None                       # start() opens the wake pipe first
        while not self._stop.is_set():
            rlist: list[int | socket.socket] = [wake_r]
            if pty_ch is not None and master is not None:
                rlist.append(master)
            if self._listener is not None:
                rlist.append(self._listener)
            if self._client is not None and self._client.sock is not None:
                rlist.append(self._client.sock)
            now = time.monotonic()
            timeout = max(0.0, self._queue[0][0] - now) if self._queue else 0.5
            try:
                ready, _, _ = select.select(rlist, [], [], timeout)
            except (OSError, ValueError):
                if self._stop.is_set():      # stop() closed the fds under us
                    return
                raise
            for r in ready:
                if r == wake_r:
                    os.read(wake_r, 64)
                    if self._pending_drop and self._client is not None:
                        self._close_client()
                    self._pending_drop = False
                elif pty_ch is not None and master is not None and r == master:
                    try:
                        data = os.read(master, 4096)
                    except OSError as exc:
                        if exc.errno == errno.EIO:
                            continue
                        raise
                    self._feed(pty_ch, data)
                elif self._listener is not None and r == self._listener:
                    try:
                        sock, _ = self._listener.accept()
                    except OSError:              # the peer gave up before the accept: keep listening
                        continue
                    try:
                        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                    except OSError:
                        sock.close()
                        continue
                    if self._client is not None:       # one client at a time: newest wins
                        self._close_client()
                    self._client = _Channel("tcp", sock.fileno(), sock)
                elif self._client is not None and r == self._client.sock:
                    try:
                        data = self._client.sock.recv(4096)
                    except OSError:
                        data = b""
                    if not data:
                        self._close_client()
                    else:
                        self._feed(self._client, data)
            self._flush_unsolicited()
            self._flush_due()

    def _close_client(self) -> None:
        ch, self._client = self._client, None
        if ch is not None:
            ch.alive = False
            if ch.sock is not None:
                ch.sock.close()
        self._queue = [q for q in self._queue if q[2].alive]
        heapq.heapify(self._queue)

    MAX_LINE = 256          # a line longer than this without CR is noise: dropped, answered ERR1

    def _feed(self, ch: _Channel, data: bytes) -> None:
        ch.inbuf += data
        if b"\r" not in ch.inbuf and len(ch.inbuf) > self.MAX_LINE:
            ch.inbuf = b""
            heapq.heappush(self._queue, (time.monotonic(), next(self._seq), ch, b"ERR1\r"))
            return
        while b"\r" in ch.inbuf:
            line, _, ch.inbuf = ch.inbuf.partition(b"\r")
            text = line.decode("ascii", "replace").strip("\n")
            now = time.monotonic()
            start = max(now, ch.busy_until)
            last = start
            try:
                chunks = self.controller.handle(text)
            except Exception as exc:        # a line the state machine cannot take: ERR1, keep serving
                print(f"ef232_emulator: line {line!r} answered ERR1: {exc!r}", file=sys.stderr, flush=True)
                chunks = [Chunk(0.0, b"ERR1\r")]
            for chunk in chunks:
                due = start + chunk.delay_s
                last = max(last, due)
                heapq.heappush(self._queue, (due, next(self._seq), ch, chunk.data))
            ch.busy_until = last

    def _flush_unsolicited(self) -> None:
        while self.controller.unsolicited:
            data = self.controller.unsolicited.popleft()
            for ch in (self._pty_ch, self._client):
                if ch is not None and ch.alive:
                    ch.send(data)

    def _flush_due(self) -> None:
        now = time.monotonic()
        while self._queue and self._queue[0][0] <= now:
            _, _, ch, data = heapq.heappop(self._queue)
            if ch.alive:
                ch.send(data)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m sim.ef232_emulator", description=__doc__.split("\n")[0])
    p.add_argument("--cell", help="cell config; lens.sim sets the lens, lens.port (socket://) the TCP port")
    p.add_argument("--host", default=None, help="TCP bind address (default from the cell, else 127.0.0.1)")
    p.add_argument("--port", type=int, default=None, help="TCP port (0 = any free port)")
    p.add_argument("--no-pty", action="store_true")
    args = p.parse_args(argv)
    host, port, controller = "127.0.0.1", 0, None
    if args.cell:
        from drivers.cell_config import load_cell_config
        from drivers.errors import ConfigError
        try:
            cell = load_cell_config(args.cell)
        except ConfigError as exc:
            print(f"ef232_emulator: {exc}", file=sys.stderr)
            return 2
        controller = EF232Controller.from_lens_config(cell.lens)
        if cell.lens.port and cell.lens.port.startswith("socket://"):
            u = urlparse(cell.lens.port)
            host, port = u.hostname or host, u.port if u.port is not None else port
    host = args.host or host
    port = args.port if args.port is not None else port
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        emu = EF232Emulator(controller, tcp_host=host, tcp_port=port, pty=not args.no_pty).start()
    except OSError as exc:
        print(f"ef232_emulator: cannot bind {host}:{port}: {exc.strerror}", file=sys.stderr)
        return 1
    print(f"ef232 emulator: pty {emu.pty_path}  tcp {emu.socket_url}", flush=True)
    try:
        while not stop.wait(0.5):
            if not emu.alive:
                print(f"ef232_emulator: {emu.failure or 'serving thread ended'}", file=sys.stderr, flush=True)
                return 1
    finally:
        emu.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
