"""The install is pinned: every requirement in requirements.lock is an exact version with a
hash, pyproject's core dependencies are all in it, and the README states the lock's hash."""
from __future__ import annotations

import hashlib
import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LOCK = ROOT / "requirements.lock"


def _pins() -> dict[str, str]:
    text = LOCK.read_text()
    pins = {}
    for block in re.split(r"\n(?=\S)", text):
        line = block.strip()
        if not line or line.startswith("#"):
            continue
        m = re.match(r"([A-Za-z0-9_.\-]+)(\[[^\]]*\])?==([^\s\\;]+)", line)
        assert m, f"requirements.lock: not an exact pin: {line.splitlines()[0]!r}"
        assert "--hash=sha256:" in block, f"requirements.lock: {m.group(1)} has no hash"
        pins[re.sub(r"[-_.]+", "-", m.group(1).lower())] = m.group(3)
    return pins


def test_every_locked_requirement_is_exact_and_hashed_and_covers_the_core():
    pins = _pins()
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    for d in deps:
        name = re.sub(r"[-_.]+", "-", re.match(r"[A-Za-z0-9_.\-]+", d).group(0).lower())
        assert name in pins, f"{d}: in pyproject.toml but not in requirements.lock"


def test_readme_states_the_lock_hash():
    digest = hashlib.sha256(LOCK.read_bytes()).hexdigest()
    assert digest in (ROOT / "README.md").read_text(), \
        "README.md: the install section's lock hash is stale (sha256sum requirements.lock)"
