"""The station's audit log: one JSON line per operator action (login, selection, command,
alarm acknowledge), with the user, the role, the time, the PackML state and the outcome.

A file of its own (default ``hmi_audit.jsonl`` beside the results database), appended and
fsynced line by line, never rewritten: ``tail -f`` it, or read it with any JSON-lines tool.
"""
from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path


class AuditLog:
    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()

    def write(self, *, user: str, role: str, action: str, outcome: str, **detail) -> dict:
        """Append one entry; ``outcome``: accepted, requested, refused, failed, ok."""
        now = time.time()
        entry = {"time": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(now)) + f".{int(now % 1 * 1000):03d}Z",
                 "t": round(now, 3), "user": user, "role": role, "action": action, "outcome": outcome, **detail}
        line = json.dumps(entry, sort_keys=False, default=str) + "\n"
        with self._lock:
            with open(self.path, "a", encoding="utf-8") as fh:
                fh.write(line)
                fh.flush()
                os.fsync(fh.fileno())
        return entry

    def entries(self) -> list[dict]:
        if not self.path.is_file():
            return []
        with open(self.path, encoding="utf-8") as fh:
            return [json.loads(line) for line in fh if line.strip()]
