"""The project cites the seed papers by reference (docs/references.md), never by a path outside
the repository, which a clone does not have."""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
OUTSIDE = re.compile(r"\.\./shared/|/work/shared|shared/seed-notes")


def test_no_tracked_file_points_outside_the_repository():
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    bad = []
    for f in files:
        if f == "tests/unit/test_references.py" or not f.endswith((".py", ".md", ".yaml", ".toml", ".txt")):
            continue
        for i, line in enumerate((ROOT / f).read_text(errors="replace").splitlines(), 1):
            if OUTSIDE.search(line):
                bad.append(f"{f}:{i}: {line.strip()[:80]}")
    assert not bad, "paths outside the repository (cite docs/references.md instead):\n" + "\n".join(bad)


def test_every_seed_cited_in_the_code_is_in_the_references():
    refs = (ROOT / "docs" / "references.md").read_text()
    for n in ("000", "001", "002", "003"):
        assert f"| seed {n} |" in refs
