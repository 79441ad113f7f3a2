"""Peak memory and time of refusing hostile config files (issue 14: "a 1.6 KB alias bomb
took 1.64 GB"), each loaded by `viper check` in a fresh process.

Cases: the 1.6 KB "billion laughs" recipe (9 levels of 9 aliases, 387 million nodes when
expanded), a recipe with a duplicate key, a UTF-16 recipe, and, for scale, the shipped
stepped_block recipe (which loads). Prints, per case: exit code, wall time, peak RSS of the
child (ru_maxrss) and the first line of the message.

    python benchmarks/config_bomb.py
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VIPER = [sys.executable, "-m", "controller.cli.main"]


def bomb(levels: int = 9, width: int = 9) -> str:
    lol = "lol" * 40                      # 120 characters: the file is ~1.6 KB, as in the issue
    lines = ["name: bomb", f"a0: &a0 [{', '.join([lol] * width)}]"]
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * width)}]")
    return "\n".join(lines) + "\n"


def run_case(name: str, path: Path) -> None:
    t0 = time.perf_counter()
    with tempfile.TemporaryFile("w+") as out:
        proc = subprocess.Popen(VIPER + ["check", str(path)], stdout=out, stderr=subprocess.STDOUT, cwd=ROOT)
        _, status, usage = os.wait4(proc.pid, 0)         # this child's own peak RSS
        proc.returncode = os.waitstatus_to_exitcode(status)
        dt = time.perf_counter() - t0
        out.seek(0)
        text = out.read().strip()
    msg = text.splitlines()[0][:110] if text else ""
    print(f"{name:<14} {path.stat().st_size:>7} B  exit {proc.returncode}  {dt:6.2f} s  peak RSS "
          f"{usage.ru_maxrss / 1024:7.1f} MiB\n               {msg}")


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "config" / "recipes"
        cfg.mkdir(parents=True)
        cases = {"alias bomb": bomb(), "duplicate key": "name: a\nname: b\n"}
        paths = []
        for i, (name, text) in enumerate(cases.items()):
            p = cfg / f"case{i}.yaml"
            p.write_text(text)
            paths.append((name, p))
        u16 = cfg / "utf16.yaml"
        u16.write_bytes((ROOT / "config" / "recipes" / "stepped_block.yaml").read_text().encode("utf-16"))
        paths.append(("UTF-16", u16))
        paths.append(("stepped_block", ROOT / "config" / "recipes" / "stepped_block.yaml"))
        os.environ.setdefault("PYTHONPATH", str(ROOT))
        for name, p in paths:
            run_case(name, p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
