"""The viper CLI keeps pymodbus's own log lines off the operator's terminal: a PLC that cannot be
reached is reported once, as the driver's typed error, not also as pymodbus's bare
"Connection to (host, port) failed" line (logging's last-resort handler). Subprocesses: a fresh
interpreter's logging, as a user's `viper` has."""
from __future__ import annotations

import socket
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

SCRIPT = textwrap.dedent("""
    import socket, sys
    from drivers.cell_config import load_cell_config
    from drivers.factory import quiet_client_logs
    from drivers.modbus_plc import ModbusPlc
    if sys.argv[2] == "quiet":
        quiet_client_logs()
    p = ModbusPlc("127.0.0.1", int(sys.argv[1]), signals=load_cell_config("config/cells/hil.yaml").plc.signals, timeout_s=0.5)
    try:
        p.connect()
    except Exception as e:
        print(type(e).__name__)
""")


def _closed_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _connect(mode: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", SCRIPT, str(_closed_port()), mode], cwd=ROOT, capture_output=True,
                          text=True, timeout=60)


def test_pymodbus_logs_a_failed_connect_unless_quieted():
    loud, quiet = _connect("loud"), _connect("quiet")
    assert loud.stdout.strip() == quiet.stdout.strip() == "DeviceConnectionError"
    assert "Connection to (127.0.0.1" in loud.stderr          # the line the test is about exists
    assert quiet.stderr == ""


def test_the_viper_entry_point_quiets_it(tmp_path):
    """controller.cli.main.main (the `viper` script) quiets pymodbus before any command runs."""
    code = ("import logging\nimport controller.cli.main as m\n"
            f"rc = m.main(['check', {str(tmp_path / 'missing.yaml')!r}])\n"
            "print(rc, logging.getLogger('pymodbus').level)\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.stdout.strip().splitlines()[-1] == "2 50", (r.stdout, r.stderr)      # exit 2; logging.CRITICAL
