"""Waiting on a condition in the system tests: ``from waits import wait_until`` (pytest puts
tests/system on sys.path; tests/ is not a package)."""
from __future__ import annotations

import time


def wait_until(pred, timeout, what, poll_s: float = 0.01):
    """Poll ``pred`` every ``poll_s`` until it returns a true value (returned), or raise
    AssertionError naming ``what`` once ``timeout`` s have passed."""
    deadline = time.monotonic() + timeout
    while True:
        v = pred()
        if v:
            return v
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(poll_s)
