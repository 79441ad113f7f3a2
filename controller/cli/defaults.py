"""The defaults every command shares: the cell a command uses when none is given."""
from __future__ import annotations

from pathlib import Path

DEFAULT_CELL = "config/cells/sim.yaml"       # the in-process simulated cell
_ROOT = Path(__file__).resolve().parents[2]   # the checkout (controller/cli/defaults.py)


def cell_path(given: str | None) -> str:
    """The cell config a command uses: ``given``, else config/cells/sim.yaml of the working
    folder if there is one, else the checkout's."""
    if given:
        return given
    here = Path(DEFAULT_CELL)
    return str(here) if here.is_file() else str(_ROOT / DEFAULT_CELL)
