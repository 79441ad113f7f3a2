"""Whether a folder the CLI will write into can be made and written, checked before anything is
done and leaving nothing behind (the folder is made later, by whoever writes into it)."""
from __future__ import annotations

import tempfile
from pathlib import Path


def unwritable_folder(folder: Path) -> str | None:
    """Why ``folder`` cannot be made (if missing) and written, or None. Tests the nearest existing
    ancestor with a temporary file (a permission bit is not the answer for root, nor for an
    immutable or read-only-mounted folder) and removes it again."""
    probe = Path(folder)
    while not probe.exists():
        if probe.parent == probe:
            return "no existing folder above it"
        probe = probe.parent
    if not probe.is_dir():
        return "it is a file, not a folder" if probe == Path(folder) else f"{probe} is a file, not a folder"
    try:
        with tempfile.NamedTemporaryFile(dir=probe, prefix=".viper-write-check-"):
            pass
    except OSError as e:
        return e.strerror or str(e)
    return None
