"""Progress on the terminal for the long commands: planning (a tqdm bar fed by the planner's
progress callback), a run's parts and a study's repeats (done / total, elapsed, the time left
at the mean pace so far), and a notice before numba compiles the error model for the first
time (about 20 s once after an install; numba then caches it on disk).

tqdm (a well-kept bar that sizes itself to the terminal, rate-limits its redraws and writes
plain lines when stderr is not a terminal) draws the planning bar; everything goes to stderr,
so stdout stays the command's result.
"""
from __future__ import annotations

import sys
import time
from typing import Callable, TextIO

# the commands that evaluate the error model (and so may compile it)
MODEL_COMMANDS = frozenset({"plan", "run", "study", "evaluate", "curve", "view", "hmi"})


def compile_notice(command: str, stream: TextIO | None = None) -> bool:
    """Before a command that evaluates the error model: when numba's on-disk cache holds no
    compiled kernel for this source (the first command after an install or an edit of the
    kernel), one line on stderr saying so. -> whether the notice was given."""
    if command not in MODEL_COMMANDS:
        return False
    from planner.error_model.default_kernel import compiled_cache_cold

    if not compiled_cache_cold():
        return False
    print("viper: first use: compiling the error model (numba, about 20 s, once; cached on disk "
          "for the next commands) ...", file=stream or sys.stderr, flush=True)
    return True


class PlanningBar:
    """The planner's ``progress(fraction, text)`` callback as a tqdm bar on stderr (percent,
    elapsed, estimated time left, the planner's current step)."""

    def __init__(self, stream: TextIO | None = None, desc: str = "planning"):
        from tqdm import tqdm  # type: ignore[import-untyped]  # no stubs in the lock

        tqdm.monitor_interval = 0      # no monitor thread: the bar is closed when planning ends
        stream = stream or sys.stderr
        tty = bool(getattr(stream, "isatty", lambda: False)())
        self.bar = tqdm(total=100, desc=desc, file=stream, unit="%", leave=True, dynamic_ncols=True,
                        mininterval=0.2 if tty else 5.0,
                        bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining} {postfix}")

    def __call__(self, frac: float, text: str) -> None:
        target = max(0.0, min(100.0, 100.0 * float(frac)))
        self.bar.set_postfix_str(str(text)[:60], refresh=False)
        self.bar.update(max(0.0, target - self.bar.n))
        if frac >= 1.0:
            self.close()

    def close(self) -> None:
        self.bar.close()


class Eta:
    """Done / total with the time elapsed and left (the mean pace so far), for a run's parts
    and a study's repeats: ``step()`` after each one -> '2/5, 0:12 elapsed, ~0:18 left'."""

    def __init__(self, total: int, clock: Callable[[], float] = time.monotonic):
        self.total, self.clock = int(total), clock
        self.t0: float | None = None
        self.done = 0

    def start(self) -> None:
        if self.t0 is None:
            self.t0 = self.clock()

    def step(self) -> str:
        self.start()
        assert self.t0 is not None
        self.done += 1
        elapsed = self.clock() - self.t0
        left = max(self.total - self.done, 0)
        text = f"{self.done}/{self.total}, {_clock(elapsed)} elapsed"
        if left:
            text += f", ~{_clock(elapsed / self.done * left)} left"
        return text


def _clock(seconds: float) -> str:
    s = int(round(max(seconds, 0.0)))
    h, rem = divmod(s, 3600)
    return f"{h}:{rem // 60:02d}:{rem % 60:02d}" if h else f"{rem // 60}:{rem % 60:02d}"
