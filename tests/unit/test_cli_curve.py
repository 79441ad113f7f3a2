"""`viper curve` as a grid of panels: one per entity, titled with its name, the x axis the
error bound on the part in mm, reaching past the planner's bound (k x tolerance)."""
from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np

from controller.cli.curve import curve_figure, panel_grid
from controller.cli.main import main
from controller.cli.poses import cam_T_part_from_args
from controller.recipe import load_recipe

ROOT = Path(__file__).resolve().parents[2]
RECIPE = str(ROOT / "config" / "recipes" / "stepped_block.yaml")


def test_panel_grid_is_at_most_three_a_row():
    assert [panel_grid(k) for k in (1, 2, 3, 4, 7, 9)] == [(1, 1), (1, 2), (1, 3), (2, 3), (3, 3), (3, 3)]


def test_each_entity_has_its_panel_in_part_mm_scaled_to_the_tolerance(tmp_path):
    recipe = load_recipe(RECIPE)
    args = SimpleNamespace(pose=None, look_from="200,150,900", convention="seed", cell=None)
    T = cam_T_part_from_args(args, recipe)
    fig = curve_figure(recipe, T, 4000)
    panels = [ax for ax in fig.axes if ax.get_visible() and ax.get_title()]
    assert [ax.get_title().split(" (")[0] for ax in panels] == [e.name for e in recipe.entities]
    A, B = recipe.endpoints
    bound = (1 - recipe.accuracy_for()) * np.linalg.norm(B - A, axis=1)
    for ax, e, b in zip(panels, recipe.entities, bound):
        assert f"+-{e.tolerance_mm:g} mm" in ax.get_title()
        if not ax.lines:                                  # not measurable from this pose: said so
            continue
        assert ax.get_xlabel() == "error bound dL on the part (mm)"
        lo, hi = ax.get_xlim()
        assert lo == 0 and hi >= 2 * b * 0.999 and hi < 50 * e.tolerance_mm   # part mm, not sensor um
        ys = [ln.get_ydata() for ln in ax.lines if len(ln.get_ydata()) > 2]
        assert any(np.min(y) < 0.95 for y in ys)       # the rise of P is in view, not a step at 0
    out = tmp_path / "c.png"
    assert main(["curve", RECIPE, "--look-from", "200,150,900", "-o", str(out), "--samples", "4000"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_command_line_does_not_import_matplotlib_until_a_curve_is_drawn():
    """Every viper command imports controller.cli.main; matplotlib (about 0.3 s quiet, 2 s
    under load) comes only with the commands that draw."""
    import subprocess
    import sys

    probe = "import sys, controller.cli.main; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "False", out.stdout + out.stderr
